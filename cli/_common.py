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

from ibvsplan._signals import Terminated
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
    except Terminated:
        click.echo("error: terminated (SIGTERM); outputs written so far are complete, nothing is half-written", err=True)
        sys.exit(143)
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


def check_with(target: str) -> Callable:
    """A click callback validating an option with the library's parser ``"module:function"``.

    The parser is imported only when the option is given.  Its IbvsplanError becomes a click
    BadParameter, i.e. a usage error (exit 2) naming the option; the value itself is passed on unchanged.
    """

    def callback(ctx: click.Context, param: click.Parameter, value):  # noqa: ANN001, ANN202
        if value is None or value == () or value == "":
            return value
        if ctx.get_parameter_source(param.name) == click.core.ParameterSource.DEFAULT:
            return value  # defaults are valid; and `plan --geometry` must not import the estimation stack
        import importlib

        module, _, fn = target.partition(":")
        parse = importlib.import_module(module)
        for name in fn.split("."):
            parse = getattr(parse, name)
        for v in value if isinstance(value, tuple) else (value,):
            try:
                parse(v)
            except IbvsplanError as exc:
                msg = exc.what + (f"; {exc.hint}" if exc.hint else "")
                raise click.BadParameter(msg, ctx=ctx, param=param) from None
        return value

    return callback
