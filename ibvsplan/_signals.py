"""SIGTERM handling for a tool that cluster schedulers (Slurm, Kubernetes) cancel.

pycolmap installs glog's failure-signal handler when it is imported, which turns a plain
SIGTERM into a multi-line "*** Aborted at ... stack trace" dump and kills the process on the spot
(a batch's workers orphaned, no summary).  The kernel hands a process-directed SIGTERM to any thread
that does not block it, and the libraries start threads of their own (OpenBLAS's, OpenCV's, a process
pool's), so no handler of ours can be sure to run first.  The CLI therefore blocks SIGTERM before any
library is loaded (:func:`install`: every thread started later inherits the mask) and one small thread
takes it with ``sigwait`` and forwards it to the main thread as SIGUSR2, which glog does not handle;
our SIGUSR2 handler does what a SIGTERM handler would.  Without the forwarder (not the main thread,
no ``pthread_sigmask``) the SIGTERM handler is used directly, and :func:`reassert` puts it back after
pycolmap has been imported.

Our handlers raise in the main thread at whatever bytecode it is running.  Two places must not be
interrupted like that (:func:`held`): the short clean-up that reports a cancelled batch (its summary
and the killing of its workers), and pycolmap's import (pybind11 turns any exception raised inside it
into ImportError, and pycolmap then stays unimportable for the rest of the process).  A signal that a
library swallowed anyway (turned into its own error) is raised again by :func:`reraise_swallowed`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Callable, Iterator

__all__ = ["Terminated", "install", "reassert", "quiet_exit_on_sigterm", "import_pycolmap", "received", "delivered",
           "held", "reraise_swallowed"]

_handler: "Callable | None" = None
_received: "int | None" = None  # the last SIGINT/SIGTERM delivered to the CLI process (see received())
_count = 0  # SIGINT/SIGTERM delivered to our handlers so far (reraise_swallowed() compares it)
_held: "list[int] | None" = None  # inside held(): the signals delivered, raised when the block ends


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM (a BaseException: ``except Exception`` must not swallow it)."""


def _raise_for(signum: int) -> None:
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _raise_terminated(signum, frame):  # noqa: ANN001
    global _received, _count
    _received, _count = signum, _count + 1
    if _held is not None:
        _held.append(signum)
        return
    raise Terminated()


def _raise_interrupt(signum, frame):  # noqa: ANN001
    global _received, _count
    _received, _count = signum, _count + 1
    if _held is not None:
        _held.append(signum)
        return
    raise KeyboardInterrupt()


@contextlib.contextmanager
def held() -> Iterator[None]:
    """SIGTERM and Ctrl-C raise nothing inside the block; the last one delivered is raised when it ends.

    For short clean-up that must run to its end (a cancelled batch's summary, killing its workers) and
    for an import that an exception would break (pycolmap's).  Keep the block short and free of waits
    that may not end: a held SIGTERM cannot stop it.  Nested blocks are one block; outside the main
    thread (where handlers never run) it does nothing.
    """
    global _held
    if _held is not None or threading.current_thread() is not threading.main_thread():
        yield
        return
    _held = []
    try:
        yield
    finally:
        pending, _held = _held, None
        if pending:  # also when the block raised: the signal is what ends the program
            _raise_for(pending[-1])


@contextlib.contextmanager
def reraise_swallowed() -> Iterator[None]:
    """Raise at the end of the block the SIGTERM / Ctrl-C delivered inside it that did not come out of it.

    A library may turn the exception our handler raised into its own error (pybind11 modules' import:
    ImportError "initialization failed", pycolmap's "Cannot import the C++ backend"; Python 3.11 wraps an
    exception raised in ``__set_name__`` in RuntimeError), which a batch's ``except Exception`` then
    reports as a failed bag while the batch goes on: this keeps the cancellation.
    """
    before = _count
    yield
    if _count != before and _received is not None and _held is None:
        _raise_for(_received)


def delivered() -> int:
    """How many SIGINT/SIGTERM our handlers have taken so far (compare two readings: was one delivered in
    between, whatever became of the exception it raised?)."""
    return _count


def received() -> "int | None":
    """SIGINT or SIGTERM if one was delivered to this process (after :func:`install`), else None.

    A library may turn the KeyboardInterrupt raised inside its import or its C++ code into another
    exception (pycolmap: "Cannot import the C++ backend pycolmap._core"); the CLI asks this to still
    report an interruption (130) rather than an internal error (70).
    """
    return _received


def _exit_quietly(signum, frame):  # noqa: ANN001
    os._exit(128 + signum)


def _set(handler: Callable) -> None:
    global _handler
    _handler = handler
    reassert()


_forwarder: "threading.Thread | None" = None
_sent = 0  # SIGTERMs the forwarder took so far
_acked = 0  # of those, the last one our handler ran for in the main thread


def _forwarded(signum, frame):  # noqa: ANN001
    global _acked
    if _acked == _sent:  # a repeat (below) of a SIGTERM already handled
        return
    _acked = _sent
    _raise_terminated(signal.SIGTERM, frame)


def _forward(main_ident: int) -> None:
    """The forwarder thread: SIGTERM (taken with sigwait) -> SIGUSR2 to the main thread, repeated until the
    main thread has run the handler.  Python runs a handler between bytecodes: a signal that lands just
    before a blocking call (a sleep, a wait without timeout) would otherwise be seen only when the call
    returns; a repeat interrupts the call."""
    import time

    global _sent
    while True:
        signal.sigwait({signal.SIGTERM})
        _sent += 1
        for _ in range(200):  # 10 s; the handler runs within microseconds of a repeat
            signal.pthread_kill(main_ident, _FORWARD_AS)
            time.sleep(0.05)
            if _acked == _sent:
                break


_FORWARD_AS = getattr(signal, "SIGUSR2", None)


def install() -> None:
    """Main CLI process: SIGTERM raises :class:`Terminated` (outputs are atomic, so nothing is half-written);
    SIGINT raises KeyboardInterrupt as usual, and both are remembered (:func:`received`).

    Call it before numpy, OpenCV or pycolmap are imported: SIGTERM is then blocked in every thread and
    forwarded to the main thread (module doc), so glog's handler never sees it.  Child processes inherit
    the blocked mask; ``ibvsplan.batch`` workers unblock it first thing.
    """
    global _forwarder
    main = threading.current_thread() is threading.main_thread()
    if main and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _raise_interrupt)
    _set(_raise_terminated)
    if main and _forwarder is None and _FORWARD_AS is not None and hasattr(signal, "pthread_sigmask"):
        signal.signal(_FORWARD_AS, _forwarded)
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})  # before the thread starts: it inherits it
        _forwarder = threading.Thread(target=_forward, args=(threading.main_thread().ident,),
                                      name="ibvsplan-sigterm", daemon=True)
        _forwarder.start()


def quiet_exit_on_sigterm() -> None:
    """Worker processes: SIGTERM ends the process at once and silently (the parent reports)."""
    _set(_exit_quietly)


def reassert() -> None:
    """Re-install the chosen handler (call after importing a library that installs its own)."""
    if _handler is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _handler)


def import_pycolmap():
    """``import pycolmap`` with SIGTERM and Ctrl-C held back until it is imported and our handler is back.

    pycolmap's import installs glog's handler; a SIGTERM arriving between that and
    :func:`reassert` would print glog's stack dump.  Blocking the signal over the import (main
    thread only) keeps the kernel from handing it to the main thread.  Another thread of the process
    (OpenBLAS's, OpenCV's) may still take it: before glog's handler is installed, ours then runs in the
    main thread inside the import, so it is also held (:func:`held`); raised inside, pybind11 would turn
    it into ImportError and pycolmap ("Cannot import the C++ backend") would stay broken.  A pending
    signal is raised once pycolmap is imported.
    """
    main = threading.current_thread() is threading.main_thread() and _handler is not None
    with held():
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM}) if main else None
        try:
            import pycolmap
        finally:
            if main:
                reassert()
                if signal.SIGTERM not in old:  # blocked for good when install() forwards it
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    return pycolmap
