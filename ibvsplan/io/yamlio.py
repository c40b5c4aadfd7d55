"""Deterministic YAML helpers (same data -> same bytes) and safe loading with clear errors."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["to_plain", "dump_yaml", "load_yaml_file", "parse_yaml", "read_text_file", "max_file_bytes", "has_aliases",
           "alias_expansion", "DEFAULT_MAX_FILE_MB", "MAX_ALIAS_NODES"]


def to_plain(x: Any) -> Any:
    """Convert numpy scalars/arrays, tuples and mappings into plain YAML-safe Python objects."""
    if isinstance(x, np.ndarray):
        return to_plain(x.tolist())
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, dict):
        return {str(k): to_plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_plain(v) for v in x]
    if isinstance(x, Path):
        return str(x)
    return x


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order and numeric leaf lists in flow style."""
    import yaml

    return yaml.safe_dump(to_plain(data), sort_keys=False, default_flow_style=None, width=100, allow_unicode=True)


#: files read whole into memory (geometry, calibration, matches; plans not in ibvsplan's own layout)
#: are refused above this size; the environment variable IBVSPLAN_MAX_FILE_MB overrides it.
DEFAULT_MAX_FILE_MB = 16.0
MAX_FILE_ENV = "IBVSPLAN_MAX_FILE_MB"


def max_file_bytes() -> int:
    """The size cap in bytes (``IBVSPLAN_MAX_FILE_MB`` or :data:`DEFAULT_MAX_FILE_MB`)."""
    raw = os.environ.get(MAX_FILE_ENV, "").strip()
    if not raw:
        return int(DEFAULT_MAX_FILE_MB * 1e6)
    try:
        mb = float(raw)
        if not mb > 0 or mb == float("inf"):
            raise ValueError
    except ValueError:
        raise InputError(f"{MAX_FILE_ENV}={raw!r} is not a positive number of megabytes", where=MAX_FILE_ENV) from None
    return int(mb * 1e6)


def _too_big(what: str, where: str, size: "int | None", cap: int) -> InputError:
    got = f"{size / 1e6:.1f} MB" if size is not None else f"more than {cap / 1e6:g} MB"
    return InputError(f"{what} is too big ({got}; the limit is {cap / 1e6:g} MB)", where=where,
                      hint=f"check it is the right file, or raise the limit with {MAX_FILE_ENV}=N (megabytes)")


def read_text_file(path: "str | os.PathLike[str]", what: str, *, cap: "int | None" = None, encoding: str = "utf-8",
                   errors: str = "strict") -> str:
    """The text of ``path`` (``-`` = stdin), refusing files above the size cap before reading them.

    InputError (exit 3): not found, a directory, unreadable, not UTF-8, too big.
    """
    import sys

    cap = max_file_bytes() if cap is None else cap
    s = str(path)
    try:
        if s == "-":
            stream = getattr(sys.stdin, "buffer", None)
            if stream is None:
                raise InputError("stdin is closed", where="-", hint=f"give the {what} as a file")
            data = stream.read(cap + 1)
            if len(data) > cap:
                raise _too_big(what, "-", None, cap)
            return data.decode(encoding, errors=errors)
        p = Path(s)
        if p.is_dir():
            raise InputError(f"{what} is a directory, not a file", where=s, hint="give the path of the file")
        size = p.stat().st_size
        if size > cap:
            raise _too_big(what, s, size, cap)
        with open(p, "rb") as f:
            data = f.read(cap + 1)
        if len(data) > cap:  # grew, or a device/FIFO without a size
            raise _too_big(what, s, None, cap)
        return data.decode(encoding, errors=errors)
    except FileNotFoundError:
        raise InputError(f"{what} not found", where=s, hint="check the path") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} is not UTF-8 text (byte {exc.start})", where=s, hint="give the text file") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} ({exc.strerror or exc})", where=s, hint="check the path and permissions") from None


def _loader():
    import yaml

    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: ~10x faster, and it caps the nesting depth


def has_aliases(text: str) -> bool:
    """True when the YAML ``text`` uses an alias (``*name``); parsed to events only when ``*`` occurs at all."""
    if "*" not in text:
        return False
    import yaml

    return any(isinstance(ev, yaml.AliasEvent) for ev in yaml.parse(text, Loader=_loader()))


#: nodes that aliases may add to a document of ibvsplan's formats (an alias adds the nodes of what it names,
#: nested aliases included).  ``yaml.safe_dump`` writes a list or mapping used twice as ``&id001`` /
#: ``*id001``: such a file adds a few nodes per alias; a "billion laughs" of 300 bytes would add 3.5e9.
MAX_ALIAS_NODES = 1_000_000


def alias_expansion(text: str, where: str = "<yaml>", what: str = "YAML file", limit: int = MAX_ALIAS_NODES) -> int:
    """Nodes the aliases of YAML ``text`` add when expanded (0 without aliases), counted on the parser's events
    (nothing is built); InputError (exit 3) as soon as the count passes ``limit``, or for an alias inside the
    node it names (a recursive structure, infinite when expanded).  Malformed YAML raises yaml.YAMLError."""
    if "*" not in text:
        return 0
    import yaml

    added = 0
    sizes: dict[str, int] = {}  # anchor -> nodes of the node it names (aliases in it expanded)
    stack: list[list] = []  # open collections: [anchor, nodes so far]
    for ev in yaml.parse(text, Loader=_loader()):
        n = 0
        if isinstance(ev, yaml.CollectionStartEvent):
            stack.append([ev.anchor, 1])
            continue
        if isinstance(ev, yaml.CollectionEndEvent):
            anchor, n = stack.pop()
            if anchor is not None:
                sizes[anchor] = n
        elif isinstance(ev, yaml.ScalarEvent):
            n = 1
            if ev.anchor is not None:
                sizes[ev.anchor] = 1
        elif isinstance(ev, yaml.AliasEvent):
            if any(a == ev.anchor for a, _ in stack):
                raise InputError(f"{what} uses a recursive YAML alias (*{ev.anchor} inside &{ev.anchor})",
                                 where=_line(where, ev), hint="write the values out")
            n = sizes.get(ev.anchor, 1)  # an undefined alias: the loader reports it
            added += n - 1
            if added > limit:
                raise InputError(f"{what} uses YAML aliases that expand to more than {limit:,} nodes",
                                 where=_line(where, ev),
                                 hint="write the values out (a file written by ibvsplan has no aliases)")
        if stack:
            stack[-1][1] += n
    return added


def _line(where: str, ev) -> str:  # noqa: ANN001 - a yaml event
    mark = getattr(ev, "start_mark", None)
    return f"{where}:{mark.line + 1}" if mark is not None else str(where)


def parse_yaml(text: str, where: str, what: str = "YAML file", *, allow_aliases: bool = True) -> Any:
    """Parse YAML ``text`` safely (libyaml's safe loader); InputError (exit 3) with the line when malformed.

    ``allow_aliases=False`` (ibvsplan's formats, files from anywhere): aliases are accepted (``yaml.safe_dump``
    writes them for shared lists) as long as they add at most :data:`MAX_ALIAS_NODES` nodes, counted before
    anything is built (:func:`alias_expansion`): a "billion laughs" document of a few hundred bytes, which
    would expand to gigabytes, is refused at once.  ``allow_aliases=True``: no bound (trusted text).
    """
    import yaml

    try:
        if not allow_aliases:
            alias_expansion(text, where, what)
        return yaml.load(text, Loader=_loader())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        loc = f"{where}:{mark.line + 1}" if mark is not None else str(where)
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())
        raise InputError(f"{what} is not valid YAML ({problem})", where=loc) from None
    except RecursionError:
        raise InputError(f"{what} is nested too deeply", where=where, hint="check it is the right file") from None


def load_yaml_file(path: "str | os.PathLike[str]", what: str = "YAML file", *, allow_aliases: bool = True) -> Any:
    """Parse ``path`` (``-`` = stdin) as YAML; InputError (exit 3) if missing, too big (see
    :func:`max_file_bytes`) or malformed; with ``allow_aliases=False`` aliases are bounded (:func:`parse_yaml`)."""
    return parse_yaml(read_text_file(path, what), str(path), what, allow_aliases=allow_aliases)
