"""Atomic output: write to a temporary file beside the target, then rename.

A crash, an error or Ctrl-C never leaves a half-written output behind, and a
Makefile never sees a truncated target with a fresh timestamp.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path
from typing import IO, Iterator

from ..errors import InputError

__all__ = ["atomic_write", "write_bytes_atomic", "write_text_atomic", "is_stdio", "ensure_dir"]


def is_stdio(path: "str | os.PathLike[str]") -> bool:
    """True for ``-``, the conventional name for stdin/stdout."""
    return str(path) == "-"


@contextlib.contextmanager
def atomic_write(path: "str | os.PathLike[str]", mode: str = "w", *, encoding: str | None = "utf-8", newline: str | None = "\n") -> Iterator[IO]:
    """Context manager yielding a file object; the file appears at ``path`` only on success.

    ``path == "-"`` yields stdout (text) or stdout's buffer (binary) instead.
    The parent directory must exist (InputError otherwise).
    """
    binary = "b" in mode
    if is_stdio(path):
        stream = sys.stdout.buffer if binary else sys.stdout
        yield stream
        stream.flush()
        return
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output directory {str(parent)!r} does not exist", where=str(target), hint="create it first")
    if target.is_dir():
        raise InputError("output path is a directory", where=str(target), hint="give a file name")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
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
