"""Console-script entry point (``ibvsplan``, ``python -m ibvsplan``) that imports nothing heavy first.

A Ctrl-C while the CLI (click, then a command's libraries) is being imported ends with one line and
exit 130, not a KeyboardInterrupt traceback; from then on ``ibvsplan.cli.main.main`` handles signals.

When the command is over (its exit code known), SIGINT and SIGTERM are ignored before this function
returns: the interpreter's shutdown puts the default handlers back, and a Ctrl-C there, or in the console
script's frame after ours, killed the process by the signal (-2) instead of exiting 130.  One that lands
between the end of the command and that point still makes the exit 130 / 143.
"""

from __future__ import annotations

import signal
import sys

_early: list = []  # SIGINT/SIGTERM delivered between this module's import and main()


def _record(signum, frame):  # noqa: ANN001
    _early.append(signum)


# From the console script's import of this module on, a Ctrl-C is recorded, not raised: raised in the
# script's own frame (before main's handling), it killed the process by the signal (-2).
if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    signal.signal(signal.SIGINT, _record)


def _run_cli() -> "int | str | None":
    """Run the CLI; its exit code (what it passed to sys.exit)."""
    try:
        from ibvsplan.cli.main import main as cli_main

        cli_main()
    except SystemExit as exc:
        return exc.code
    return 0


def _ignore_signals() -> None:
    for name in ("SIGINT", "SIGTERM", "SIGUSR2"):  # SIGUSR2: _signals' forwarded SIGTERM
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)


def _is_terminated(exc: BaseException) -> bool:
    """``ibvsplan._signals.Terminated`` (SIGTERM), without importing that module here."""
    return type(exc).__name__ == "Terminated" and type(exc).__module__ == "ibvsplan._signals"


def main() -> None:
    code: "int | str | None" = None  # the command's exit code, once it is known
    late = None  # 130 / 143: a signal the command did not handle (before its handling started, or after it)
    while True:  # an except clause can itself be interrupted by a second signal: start over, never escape
        try:
            if signal.getsignal(signal.SIGINT) is _record:  # Python's own handler back, for _signals.install()
                signal.signal(signal.SIGINT, signal.default_int_handler)
            if _early:
                raise KeyboardInterrupt
            if code is None and late is None:
                code = _run_cli()
            _ignore_signals()
            break
        except KeyboardInterrupt:
            late = late or 130
        except BaseException as exc:  # noqa: BLE001 - SIGTERM's Terminated; anything else goes on up
            if not _is_terminated(exc):
                raise
            late = late or 143
    if late is None or code in (130, 143):  # the command ran to its end (it printed its own line)
        sys.exit(code)
    try:
        sys.stderr.write("error: interrupted\n" if late == 130 else "error: terminated (SIGTERM)\n")
    except (OSError, ValueError, AttributeError):
        pass
    sys.exit(late)
