"""Shared CLI plumbing: error mapping, stderr messages.

Layering (as in rosbags): library functions raise ``IbvsplanError``; a command
function wraps its work in :func:`run`, which prints one line on stderr and
exits with the error's documented code.  No traceback reaches the user
unless IBVSPLAN_DEBUG=1 is set.
"""

from __future__ import annotations

import os
import sys
from typing import Callable, NoReturn, TypeVar

import click

from ibvsplan.errors import EXIT_INTERNAL, IbvsplanError

T = TypeVar("T")


def info(msg: str) -> None:
    """A log line on stderr (never stdout: stdout is for data)."""
    click.echo(msg, err=True)


def warn(msg: str) -> None:
    click.echo(f"warning: {msg}", err=True)


def fail(exc: IbvsplanError) -> NoReturn:
    click.echo(f"error: {exc.one_line()}", err=True)
    sys.exit(exc.exit_code)


def run(fn: Callable[[], T]) -> T:
    """Run ``fn``; map IbvsplanError (and unexpected errors) to one stderr line + exit code."""
    try:
        return fn()
    except IbvsplanError as exc:
        if os.environ.get("IBVSPLAN_DEBUG"):
            raise
        fail(exc)
    except KeyboardInterrupt:
        click.echo("error: interrupted", err=True)
        sys.exit(130)
    except (click.exceptions.Exit, click.ClickException, SystemExit):
        raise
    except BrokenPipeError:
        # `ibvsplan plan ... -o - | head`: the reader went away; not an error of ours.
        try:
            sys.stdout = None  # type: ignore[assignment]
        finally:
            os._exit(0)
    except Exception as exc:  # noqa: BLE001 - last line of defence: one line, documented code
        if os.environ.get("IBVSPLAN_DEBUG"):
            raise
        click.echo(
            f"error: internal error {exc.__class__.__name__}: {exc}; please report it (IBVSPLAN_DEBUG=1 shows the traceback)",
            err=True,
        )
        sys.exit(EXIT_INTERNAL)
