"""Opening a bag: from a path to an open ``rosbags.highlevel.AnyReader``, and what its failures mean.

Supported containers: ROS1 ``.bag`` and ROS2 bags -- a sqlite3 or mcap bag folder (with
``metadata.yaml``) or a lone ``.db3``/``.mcap`` file; a folder that is not a bag but holds exactly one
bag is read as that bag (the rule is in :mod:`.inputs`).  Bags without embedded message definitions
(older ROS2 sqlite3) are read with the ROS2 Humble default typestore.

Errors: a missing or unreadable path is InputError (exit 3: sqlite3 says "unable to open database
file" for a file it may not read, which must not read as a corrupt bag); whatever the bag libraries
raise on a corrupt or truncated bag, while opening (:func:`open_bag`) or while reading messages
(:func:`reading`), is BagError (exit 6).
"""

from __future__ import annotations

import contextlib
import functools
import os
import struct
from pathlib import Path
from typing import Any, Iterator

from ...errors import BagError, IbvsplanError, InputError, is_out_of_memory, out_of_memory
from .inputs import BAG_SUFFIXES, bags_in, is_bag

__all__ = ["open_bag", "reading", "storage_paths", "check_magic", "corrupt_error"]

_NO_BAG_HINT = "give a ROS1 .bag file, a ROS2 bag folder, or a lone .db3/.mcap file"


def storage_paths(path: Path) -> list[Path]:
    """What ``AnyReader`` opens for ``path``: ``[path]`` for a bag file or a ROS2 bag folder, the one bag
    inside a folder of one bag; InputError for a missing or unreadable path, BagError for anything else."""
    if not path.exists():
        raise InputError("bag not found", where=str(path), hint="check the path")
    if path.is_dir():
        return _folder_paths(path)
    if path.suffix not in BAG_SUFFIXES:
        raise BagError(
            f"unknown bag file type {path.suffix or '(no suffix)'!r}",
            where=str(path),
            hint="ROS1 bags end in .bag, lone ROS2 files in .db3 or .mcap",
        )
    if path.stat().st_size == 0:
        raise BagError("bag file is empty (0 bytes)", where=str(path), hint="the recording was not written; re-record it")
    check_magic(path)
    return [path]


def _folder_paths(path: Path) -> list[Path]:
    if is_bag(path):  # a ROS2 bag folder: metadata.yaml and its storage files
        check_readable(path / "metadata.yaml")
        for f in sorted(path.glob("*.db3")) + sorted(path.glob("*.mcap")):
            check_magic(f)
        return [path]
    inside = bags_in(path)
    if not inside:
        raise BagError("folder is not a ROS2 bag (no metadata.yaml) and holds no bags", where=str(path),
                       hint=_NO_BAG_HINT)
    if len(inside) > 1:
        names = ", ".join(c.name for c in inside[:4]) + (", ..." if len(inside) > 4 else "")
        raise BagError(f"folder is not a ROS2 bag (no metadata.yaml) and holds {len(inside)} bags ({names})",
                       where=str(path), hint="name one of them (or use `ibvsplan batch` for all)")
    return storage_paths(inside[0])


def check_readable(path: Path) -> bytes:
    """The first 16 bytes of a bag file; InputError (exit 3) when it cannot be opened for reading."""
    try:
        with open(path, "rb") as f:
            return f.read(16)
    except OSError as exc:
        raise InputError(f"cannot read bag ({exc.strerror or exc})", where=str(path),
                         hint="check the file's permissions") from None


#: suffix -> (magic bytes a file of that kind starts with, the kind, the magic as people read it)
_MAGIC = {
    ".bag": (b"#ROSBAG V", "a ROS1 bag", "#ROSBAG V2.0"),
    ".db3": (b"SQLite format 3\x00", "a sqlite3 database", "SQLite format 3"),
    ".mcap": (b"\x89MCAP", "an MCAP file", "\\x89MCAP0"),
}


def check_magic(path: Path) -> None:
    """BagError (exit 6) when a bag file does not start with its format's magic bytes (16 bytes are read), so
    that a file of zeros or of another kind is refused before a bag library reads it: rosbags reads a ROS1
    file without a valid start whole (4.2 GB of memory for a 2 GB file of zeros).  A file holding another
    kind of bag is named in the hint."""
    head = check_readable(path)
    magic, kind, shown = _MAGIC[path.suffix]
    if head.startswith(magic):
        return
    other = [(suffix, name) for suffix, (m, name, _s) in _MAGIC.items() if head.startswith(m)]
    starts = f"{len(head)} zero bytes" if not head.strip(b"\0") else repr(head[:len(magic)])
    hint = (f"it is {other[0][1]}: name it *{other[0][0]}" if other
            else "the file is damaged or not a bag; re-record or re-copy it")
    raise BagError(f"cannot read bag: corrupt or truncated (not {kind}: it starts with {starts}, not {shown})",
                   where=str(path), hint=hint)


@functools.lru_cache(maxsize=1)
def _default_typestore():
    """ROS2 Humble types for bags without embedded definitions (built once: ~7 ms; AnyReader only reads it)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


@contextlib.contextmanager
def open_bag(path: "str | os.PathLike[str]") -> Iterator[Any]:
    """An open ``rosbags.highlevel.AnyReader`` on ``path``; corrupt or truncated bags raise BagError."""
    from rosbags.highlevel import AnyReader

    p = Path(path)
    paths = storage_paths(p)
    try:
        reader = AnyReader(paths, default_typestore=_default_typestore())
        reader.open()
    except IbvsplanError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags raises many types for broken files
        if is_out_of_memory(exc):
            raise out_of_memory("opening the bag", str(p)) from None
        raise corrupt_error(p, exc) from None
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def corrupt_error(path: Path, exc: BaseException) -> BagError:
    """The BagError for a bag library's exception ``exc`` on ``path`` (its message shortened to 160 characters)."""
    msg = " ".join(str(exc).split()) or exc.__class__.__name__
    if len(msg) > 160:
        msg = msg[:157] + "..."
    hint = "re-record or re-copy it"
    if Path(path).suffix == ".bag":
        hint += "; a ROS1 bag cut short can often be repaired with `rosbag reindex`"
    return BagError(f"cannot read bag: corrupt or truncated ({exc.__class__.__name__}: {msg})", where=str(path), hint=hint)


@contextlib.contextmanager
def reading(path: "str | os.PathLike[str]") -> Iterator[None]:
    """Map errors raised by rosbags while reading messages to BagError (a permission error to InputError, a
    failed allocation to the out-of-memory UsageError)."""
    try:
        yield
    except IbvsplanError:
        raise
    except Exception as exc:  # noqa: BLE001
        if is_out_of_memory(exc):
            raise out_of_memory("reading the bag", str(path)) from None
        if isinstance(exc, PermissionError):
            raise InputError(f"cannot read bag ({exc.strerror or exc})", where=str(path),
                             hint="check the permissions of the bag's files") from None
        if exc.__class__.__module__.startswith(_READER_MODULES) or _raised_in(exc, _READER_MODULES) or isinstance(
            exc, (OSError, EOFError, ValueError, KeyError, IndexError, UnicodeDecodeError, struct.error)
        ):
            raise corrupt_error(Path(path), exc) from None
        raise


# apsw: rosbags reads sqlite3 bags with it (``apsw.CorruptError: database disk image is malformed``)
_READER_MODULES = ("rosbags", "sqlite3", "apsw", "zstandard", "lz4", "mcap", "heapq", "struct")


def _raised_in(exc: BaseException, modules: tuple[str, ...]) -> bool:
    """True when the innermost Python frame of ``exc``'s traceback is in one of ``modules``: whatever a bag
    reader raises on garbage (OverflowError from a seek to a garbage offset, ...) is a corrupt bag.  Frames
    without a module name (apsw adds ``src/cursor.c`` frames for its C code) are passed over."""
    tb = exc.__traceback__
    name = ""
    while tb is not None:
        name = str(tb.tb_frame.f_globals.get("__name__", "")) or name
        tb = tb.tb_next
    return name.startswith(modules)
