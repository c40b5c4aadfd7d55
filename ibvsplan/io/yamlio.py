"""Deterministic YAML helpers (same data -> same bytes) and safe loading with clear errors."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["to_plain", "dump_yaml", "load_yaml_file"]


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


def load_yaml_file(path: "str | os.PathLike[str]", what: str = "YAML file") -> Any:
    """Parse ``path`` (``-`` = stdin) as YAML; InputError (exit 3) if missing or malformed."""
    import sys

    import yaml

    try:
        if str(path) == "-":
            text = sys.stdin.read()
        else:
            text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{what} not found", where=str(path), hint="check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what}: {exc.__class__.__name__}: {exc}", where=str(path)) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        loc = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise InputError(f"{what} is not valid YAML ({getattr(exc, 'problem', None) or exc})", where=loc) from None
