"""Atomic output: write to a temporary file beside the target, then rename.

A crash, an error or Ctrl-C never leaves a half-written output behind, and a
Makefile never sees a truncated target with a fresh timestamp.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import IO, Callable, Iterator, TypeVar

from .._signals import held
from ..errors import IbvsplanError, InputError

__all__ = ["atomic_write", "write_bytes_atomic", "write_text_atomic", "is_stdio", "ensure_dir", "remove_stale_temps",
           "temp_prefix", "OutputSet"]

T = TypeVar("T")


def is_stdio(path: "str | os.PathLike[str]") -> bool:
    """True for ``-``, the conventional name for stdin/stdout."""
    return str(path) == "-"


_STALE_AFTER_S = 3600.0  # a temp file without a pid in its name (older versions) is stale after an hour


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's process: not ours to judge
    return True


def temp_prefix(target: Path) -> str:
    """Prefix of the temporary siblings of ``target``: ``.NAME.PID.`` (the pid lets a later run see that
    the writer is dead and remove its leftover)."""
    return f".{target.name}.{os.getpid()}."


def remove_stale_temps(target: "str | os.PathLike[str]") -> list[Path]:
    """Remove leftovers ``.NAME.PID.XXXX.tmp`` (files or folders) of ``target`` whose writer is dead
    (killed with SIGKILL or by the OOM killer before it could clean up).  Returns what was removed."""
    import re
    import shutil
    import time

    t = Path(target)
    parent = t.parent if str(t.parent) else Path(".")
    pat = re.compile(r"(?:(\d+)\.)?[a-z0-9_]{8}")
    removed: list[Path] = []
    try:
        cands = [c for c in parent.iterdir() if c.name.startswith(f".{t.name}.") and c.name.endswith(".tmp")]
    except OSError:
        return removed
    for c in cands:
        m = pat.fullmatch(c.name[len(t.name) + 2 : -4])
        if m is None:
            continue
        try:
            if m.group(1) is not None:
                stale = int(m.group(1)) != os.getpid() and not _pid_alive(int(m.group(1)))
            else:
                stale = time.time() - c.lstat().st_mtime > _STALE_AFTER_S
            if stale:
                if c.is_dir() and not c.is_symlink():
                    shutil.rmtree(c)
                else:
                    c.unlink()
                removed.append(c)
        except OSError:
            pass
    return removed


def _stdout_error(exc: OSError) -> InputError:
    return InputError(f"cannot write to stdout ({exc.strerror or exc})", where="-",
                      hint="check the free space and the file size limit (ulimit -f) where stdout goes, or give -o FILE")


def _write_stdout(out: IO, data: "str | bytes") -> None:
    """Write ``data`` to stdout and flush, checking every byte went out.

    Through the file descriptor when there is one: Python's buffered writer can drop the tail of a
    write that ``ulimit -f`` cut short without raising (exit 0, truncated file).  Errors are
    InputError (exit 3), except BrokenPipeError (``| head``), which cli._common.run handles.
    """
    try:
        try:
            fd = out.fileno()
        except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
            fd = None
        if fd is None:  # an in-memory stdout (click's test runner)
            target = getattr(out, "buffer", None) if isinstance(data, bytes) else out
            if target is None:
                raise InputError("stdout takes no binary data", where="-", hint="give -o FILE")
            target.write(data)
            target.flush()
            return
        out.flush()
        b = data if isinstance(data, bytes) else data.encode(getattr(out, "encoding", None) or "utf-8")
        view = memoryview(b)
        while view:
            n = os.write(fd, view[: 1 << 20])
            if n <= 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            view = view[n:]
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise _stdout_error(exc) from None


@contextlib.contextmanager
def _checked_stream(stream: "IO | None", where: str) -> Iterator[IO]:
    """Yield ``stream``; every write and the final flush are checked: a full disk, ``ulimit -f`` or a closed
    descriptor is an InputError (exit 3), never a silently truncated output with exit 0."""
    if stream is None or getattr(stream, "closed", False):
        raise InputError("stdout is closed" if where == "-" else "output is closed", where=where,
                         hint="give -o FILE, or redirect stdout to a file or a pipe")
    try:
        yield stream
        stream.flush()
    except BrokenPipeError:
        raise  # `... -o - | head`: the reader went away (cli._common.run exits 0)
    except OSError as exc:
        if where == "-":
            raise _stdout_error(exc) from None
        raise InputError(f"cannot write output ({exc.strerror or exc})", where=where,
                         hint="check free space and permissions") from None


@contextlib.contextmanager
def atomic_write(path: "str | os.PathLike[str]", mode: str = "w", *, encoding: str | None = "utf-8", newline: str | None = "\n") -> Iterator[IO]:
    """Context manager yielding a file object; the file appears at ``path`` only on success.

    ``path == "-"`` yields stdout (text) or stdout's buffer (binary) instead; an existing target that
    is not a regular file (``/dev/null``, ``/dev/full``, a FIFO) is written directly.  Either way
    every write is checked (InputError, exit 3, on a full disk).  A symlink is written through (the
    file it points to is replaced, the link kept).  The parent directory must exist (InputError
    otherwise).  Leftover temporary files of the same target from a killed writer are removed.
    """
    binary = "b" in mode
    if is_stdio(path):
        out = sys.stdout
        if out is None or getattr(out, "closed", False):
            raise InputError("stdout is closed", where="-", hint="give -o FILE, or redirect stdout to a file or a pipe")
        buf: IO = io.BytesIO() if binary else io.StringIO()
        yield buf
        _write_stdout(out, buf.getvalue())
        return
    target = Path(path)
    if target.is_symlink():
        target = Path(os.path.realpath(target))
    if target.exists() and not target.is_file() and not target.is_dir():
        try:  # a device or a FIFO: no temp file beside it (and never a rename over /dev/...)
            f = open(target, mode, **({} if binary else {"encoding": encoding, "newline": newline}))
        except OSError as exc:
            raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(target),
                             hint="check the path and permissions") from None
        with f, _checked_stream(f, str(target)) as g:
            yield g
        return
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output directory {str(parent)!r} does not exist", where=str(target), hint="create it first")
    if target.is_dir():
        raise InputError("output path is a directory", where=str(target), hint="give a file name")
    remove_stale_temps(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(target), suffix=".tmp", dir=parent)
    except OSError as exc:
        raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(target),
                         hint="check the directory exists and is writable") from None
    try:
        if binary:
            f = os.fdopen(fd, mode)
        else:
            f = os.fdopen(fd, mode, encoding=encoding, newline=newline)
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, (BrokenPipeError, InputError)):
            # disk full, permission lost, target replaced by a directory, ...
            raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(target),
                             hint="check free space and permissions") from None
        raise


def write_bytes_atomic(path: "str | os.PathLike[str]", data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (``-`` = stdout)."""
    with atomic_write(path, "wb", encoding=None, newline=None) as f:
        f.write(data)


def write_text_atomic(path: "str | os.PathLike[str]", text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically (``-`` = stdout)."""
    with atomic_write(path, "w") as f:
        f.write(text)


def ensure_dir(path: "str | os.PathLike[str]") -> Path:
    """Create directory ``path`` (and parents) if needed; InputError (exit 3) when that is impossible."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output directory ({exc.strerror or exc})", where=str(p),
                         hint="give a writable --out directory") from None
    try:  # fail before any work, not at the first output (e.g. a read-only mount)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise InputError(f"output directory is not writable ({exc.strerror or exc})", where=str(p),
                         hint="give a writable --out directory") from None
    return p


# ---------------------------------------------------------------------------------------------
# several outputs of one command: all new or all old


class OutputSet:
    """The outputs of one command, checked before the work and renamed into place together after it.

    >>> outs = OutputSet()                                      # doctest: +SKIP
    >>> outs.add("plan.csv", "-o"); outs.add("plan.bag", "--write-bag", tree=True, guard=vet)   # before the work
    >>> with outs:                                              # an error in the block removes every temporary
    ...     outs.put_text("plan.csv", text)                     # kept in memory until the commit
    ...     outs.put_written("plan.bag", lambda tmp: write_bag(tmp))  # a writer makes a file or a folder at tmp now
    ...     outs.commit()                                       # every target replaced, in the order added

    :meth:`add` checks a target without touching it: the parent folder exists and is writable, no two targets
    name one file, a file target is not a folder, and a *tree* target (a bag: a file or a folder a writer makes)
    that exists already is refused unless its ``guard`` accepts it (``guard(path)`` raises to refuse; no guard:
    an existing tree is always refused; the current or a parent folder, ``.`` or ``..``, is always refused).
    An existing regular file at a file target is replaced (as ``cp`` and every ``-o`` do); a symbolic link is
    written through.  ``-`` (stdout) and a target that is a device or a FIFO (``/dev/null``) are written
    directly, at the commit.

    :meth:`commit`: the file targets' temporaries (beside their targets, ``.NAME.PID.XXXXXXXX.tmp``) written and
    synced, then stdout and the devices; then, with SIGTERM and Ctrl-C held until it ends
    (``ibvsplan._signals.held`` in the CLI process, SIGTERM blocked in a batch worker), the guards once more and
    one ``os.replace`` per target in the order the targets were added (a folder replaced by a folder: the old
    one is moved aside to a hidden temporary first, removed after).  What "together" guarantees: nothing is
    replaced unless every output was written completely; an error or a signal before the renames changes none
    of the targets (stdout excepted: what it received is gone); each rename is atomic; a crash during the
    renames themselves (SIGKILL, power loss: microseconds per target) can leave the targets renamed so far new
    and the others old, and hidden temporaries that the next write of the same target removes
    (:func:`remove_stale_temps`).
    """

    def __init__(self) -> None:
        self._targets: dict[str, _Target] = {}

    # -- before the work --------------------------------------------------------------------------------------
    def add(self, path: "str | os.PathLike[str]", option: str = "-o", *, tree: bool = False,
            guard: "Callable[[Path], None] | None" = None) -> None:
        """Check ``path`` as an output named by ``option`` (``-o``, ``--camera-path``, ...; in the messages) and
        remember it.  InputError (exit 3) when it cannot be written or must not be replaced (class doc)."""
        t = _Target.of(path, option, tree, guard)
        for other in self._targets.values():
            if t.same_as(other):
                raise InputError(f"{option} names the same file as another output", where=str(path),
                                 hint="give each output its own name")
        t.check()
        self._targets[t.key] = t

    # -- the work's results -----------------------------------------------------------------------------------
    def put_text(self, path: "str | os.PathLike[str]", text: str) -> None:
        """Stage ``text`` (UTF-8, ``\\n`` line ends) for target ``path``."""
        self.put_bytes(path, text.encode("utf-8"))

    def put_bytes(self, path: "str | os.PathLike[str]", data: bytes) -> None:
        """Stage ``data`` for the file target ``path`` (kept in memory: written to its temporary at the commit, so that
        a process killed before the commit leaves no temporary behind)."""
        self._target(path).data = bytes(data)

    def put_written(self, path: "str | os.PathLike[str]", write: "Callable[[Path], T]") -> T:
        """Stage what ``write(tmp)`` makes at ``tmp`` now (named like the target, in a hidden temporary folder beside
        it) for target ``path``: a bag (a file or a folder) for a tree target, a file that a writer of its own
        writes (a video encoder) for a file target.  Returns what ``write`` returns."""
        t = self._target(path)
        if t.stream:
            raise InputError("output is not a file or a folder", where=str(t.path), hint="give a path in a folder")
        remove_stale_temps(t.path)
        try:
            holder = Path(tempfile.mkdtemp(prefix=temp_prefix(t.path), suffix=".tmp", dir=t.parent))
        except OSError as exc:
            raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(t.path),
                             hint="check the directory exists and is writable") from None
        t.holder, t.tmp = holder, holder / t.path.name
        try:
            return write(t.tmp)
        except IbvsplanError as exc:  # the writer names its temporary: the message names the target
            exc.what, exc.where = (None if s is None else s.replace(str(t.tmp), t.given).replace(str(holder), t.given)
                                   for s in (exc.what, exc.where))
            exc.args = (exc.one_line(),)
            raise

    # -- the end ----------------------------------------------------------------------------------------------
    def commit(self) -> None:
        """Replace every target with what was staged for it (class doc).  Every target must have been staged.

        First the file targets' temporaries are written and synced and stdout and the devices written (a SIGTERM or
        an error here leaves every target as it was, but for what stdout received); then, with SIGTERM and Ctrl-C
        held (short: no writes, no waits), the guards once more and the renames."""
        import signal

        missing = [str(t.path) for t in self._targets.values() if not t.staged]
        if missing:
            raise RuntimeError(f"outputs not staged: {', '.join(missing)}")
        try:
            for t in self._targets.values():
                if not t.stream and t.data is not None:
                    t.write_temp()
            broken = None
            for t in self._targets.values():
                if t.stream:
                    try:
                        t.write_stream()
                    except BrokenPipeError as exc:  # `-o - | head`: the reader went away, not a failure
                        broken = exc
            mask = getattr(signal, "pthread_sigmask", None)
            with held():  # in a batch worker (no handler raises there) SIGTERM is blocked instead
                old = mask(signal.SIG_BLOCK, {signal.SIGTERM}) if mask else None
                try:
                    for t in self._targets.values():
                        t.recheck()
                    for t in self._targets.values():
                        if not t.stream:
                            t.rename()
                finally:
                    if mask:
                        mask(signal.SIG_SETMASK, old)
            if broken is not None:
                raise broken
        finally:
            self.discard()

    def discard(self) -> None:
        """Remove every temporary (the targets are left as they are)."""
        for t in self._targets.values():
            t.clean()

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:  # noqa: ANN001
        self.discard()

    def __len__(self) -> int:
        return len(self._targets)

    def _target(self, path: "str | os.PathLike[str]") -> "_Target":
        key = _Target.key_of(path)
        if key not in self._targets:
            raise KeyError(f"{path} is not an output of this set (add it first)")
        return self._targets[key]


class _Target:
    """One output of an :class:`OutputSet`: where it goes and what is staged for it."""

    def __init__(self, path: Path, option: str, tree: bool, guard: "Callable[[Path], None] | None", given: str):
        self.path, self.option, self.tree, self.guard, self.given = path, option, tree, guard, given
        self.parent = path.parent if str(path.parent) else Path(".")
        self.stream = not tree and (is_stdio(given) or (path.exists() and not path.is_file() and not path.is_dir()))
        self.key = self.key_of(given)
        self.tmp: "Path | None" = None
        self.holder: "Path | None" = None
        self.data: "bytes | None" = None

    @staticmethod
    def key_of(path: "str | os.PathLike[str]") -> str:
        return "-" if is_stdio(path) else os.path.abspath(os.path.realpath(str(path)))

    @classmethod
    def of(cls, path: "str | os.PathLike[str]", option: str, tree: bool, guard: "Callable[[Path], None] | None") -> "_Target":
        given = str(path)
        p = Path(given)
        if not is_stdio(given) and p.is_symlink() and not tree:
            p = Path(os.path.realpath(p))  # written through: the file it points to is replaced, the link kept
        return cls(p, option, tree, guard, given)

    @property
    def staged(self) -> bool:
        return self.data is not None or (self.tmp is not None and os.path.lexists(self.tmp))

    def write_temp(self) -> None:
        """The staged data into a synced temporary beside the target."""
        remove_stale_temps(self.path)
        try:
            fd, tmp = tempfile.mkstemp(prefix=temp_prefix(self.path), suffix=".tmp", dir=self.parent)
        except OSError as exc:
            raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(self.path),
                             hint="check the directory exists and is writable") from None
        self.tmp = Path(tmp)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(self.data)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(tmp, 0o644)
        except OSError as exc:
            raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(self.path),
                             hint="check free space and permissions") from None

    def same_as(self, other: "_Target") -> bool:
        if self.key == other.key:
            return True
        try:
            return not self.stream and os.path.samefile(self.path, other.path)
        except OSError:
            return False

    def _named(self, msg: str) -> str:
        return msg if self.option == "-o" else f"{self.option}: {msg}"

    def check(self) -> None:
        """The checks of :meth:`OutputSet.add` (nothing is touched)."""
        if self.stream:
            return
        if not self.parent.is_dir():
            raise InputError(self._named(f"output directory {str(self.parent)!r} does not exist"), where=self.given,
                             hint="create it first")
        if not os.access(self.parent, os.W_OK | os.X_OK):
            raise InputError(self._named(f"output directory {str(self.parent)!r} is not writable"), where=self.given,
                             hint="check its permissions, or write the output elsewhere")
        if self.tree:
            self.recheck()
        elif self.path.is_dir():
            raise InputError(self._named("output path is a directory"), where=self.given, hint="give a file name")

    def recheck(self) -> None:
        """An existing tree target: refused unless its guard accepts it (again at the commit: it may have changed)."""
        if not self.tree or not os.path.lexists(self.path):
            return
        if self.path.name in ("", ".", ".."):  # the current or a parent folder: never a bag to replace
            raise InputError(self._named(f"output names an existing folder ({self.given!r}), not a new one"),
                             where=self.given, hint="give the bag a new name, e.g. plan.bag or plan_bag")
        if self.guard is None or self.path.is_symlink():
            raise InputError(self._named("output exists already"), where=self.given,
                             hint="remove it or choose another name")
        self.guard(self.path)

    def write_stream(self) -> None:
        assert self.data is not None
        if is_stdio(self.given):
            out = sys.stdout
            if out is None or getattr(out, "closed", False):
                raise InputError("stdout is closed", where="-", hint="give -o FILE, or redirect stdout to a file or a pipe")
            _write_stdout(out, self.data)
            return
        try:
            f = open(self.path, "wb")
        except OSError as exc:
            raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(self.path),
                             hint="check the path and permissions") from None
        with f, _checked_stream(f, str(self.path)) as g:
            g.write(self.data)

    def rename(self) -> None:
        assert self.tmp is not None
        try:
            if self.tree and self.path.is_dir() and not self.path.is_symlink():
                aside = Path(tempfile.mkdtemp(prefix=temp_prefix(self.path), suffix=".tmp", dir=self.parent))
                os.replace(self.path, aside / self.path.name)  # a folder cannot be renamed over a folder
                os.replace(self.tmp, self.path)
                shutil.rmtree(aside, ignore_errors=True)
            else:
                os.replace(self.tmp, self.path)
        except OSError as exc:
            raise InputError(f"cannot replace the output ({exc.strerror or exc})", where=str(self.path),
                             hint="check the permissions of its folder") from None
        self.tmp = None

    def clean(self) -> None:
        with contextlib.suppress(OSError):
            if self.holder is not None:
                shutil.rmtree(self.holder, ignore_errors=True)
            elif self.tmp is not None and os.path.lexists(self.tmp):
                os.unlink(self.tmp)
        self.tmp = self.holder = None
