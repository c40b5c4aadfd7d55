"""SIGTERM handling for a tool that cluster schedulers (Slurm, Kubernetes) cancel.

pycolmap installs glog's failure-signal handler when it is imported, which turns a plain
SIGTERM into a multi-line "*** Aborted at ... stack trace" dump.  The CLI installs its own
handler instead, and :func:`reassert` puts it back after pycolmap has been imported.
"""

from __future__ import annotations

import os
import signal
import threading
from typing import Callable

__all__ = ["Terminated", "install", "reassert", "quiet_exit_on_sigterm", "import_pycolmap"]

_handler: "Callable | None" = None


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM (a BaseException: ``except Exception`` must not swallow it)."""


def _raise_terminated(signum, frame):  # noqa: ANN001
    raise Terminated()


def _exit_quietly(signum, frame):  # noqa: ANN001
    os._exit(128 + signum)


def _set(handler: Callable) -> None:
    global _handler
    _handler = handler
    reassert()


def install() -> None:
    """Main CLI process: SIGTERM raises :class:`Terminated` (outputs are atomic, so nothing is half-written)."""
    _set(_raise_terminated)


def quiet_exit_on_sigterm() -> None:
    """Worker processes: SIGTERM ends the process at once and silently (the parent reports)."""
    _set(_exit_quietly)


def reassert() -> None:
    """Re-install the chosen handler (call after importing a library that installs its own)."""
    if _handler is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _handler)


def import_pycolmap():
    """``import pycolmap`` with SIGTERM held back until our handler is back in place.

    pycolmap's import installs glog's handler; a SIGTERM arriving between that and
    :func:`reassert` would print glog's stack dump.  Blocking the signal over the import (main
    thread only) closes that window: a pending SIGTERM is delivered to our handler afterwards.
    """
    main = threading.current_thread() is threading.main_thread() and _handler is not None
    if main:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    try:
        import pycolmap
    finally:
        if main:
            reassert()
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    return pycolmap
