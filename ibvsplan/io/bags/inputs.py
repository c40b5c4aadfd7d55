"""What is a bag: the one rule ``plan``, ``estimate``, ``info`` and ``batch`` share.

* A **folder** is a bag when it holds ``metadata.yaml``: a ROS2 bag folder as ``ros2 bag record``
  writes it (its ``.db3``/``.mcap`` storage files are the bag's, not bags of their own).
* Any **other folder is a folder of bags**: it stands for the bags directly inside it
  (:func:`bags_in`; sub-folders of sub-folders are not searched).  ``batch`` and ``info`` take every
  one of them; a command that reads one bag (``plan``, ``estimate``) takes a folder that holds exactly
  one bag as that bag -- e.g. a recording killed before it wrote ``metadata.yaml``, which leaves a lone
  ``.db3`` in its folder.  A folder holding ``a.bag``, ``b.bag`` and ``c.db3`` is three bags, not one.
* Anything else (a file, or a path that does not exist yet) is a bag when its name ends in ``.bag``
  (ROS1), ``.db3`` or ``.mcap`` (a lone ROS2 storage file).  A missing ``x.bag`` is a bag that is not
  found (exit 3), not "not a bag".

No file contents are read here (the opening checks the magic bytes: :mod:`.opening`).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["BAG_SUFFIXES", "is_bag", "bags_in"]

#: name endings of bag files: ROS1 ``.bag``, lone ROS2 storage files ``.db3`` (sqlite3) and ``.mcap``
BAG_SUFFIXES = (".bag", ".db3", ".mcap")


def is_bag(path: "str | os.PathLike[str]") -> bool:
    """True when ``path`` is a bag by the rule of the module doc: a folder with ``metadata.yaml``, or a
    non-folder whose name ends in ``.bag``, ``.db3`` or ``.mcap`` (no file contents are read)."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    return p.suffix in BAG_SUFFIXES


def bags_in(folder: "str | os.PathLike[str]") -> list[Path]:
    """The bags directly inside ``folder`` (files and ROS2 bag folders, hidden names skipped), sorted by name."""
    return [c for c in sorted(Path(folder).iterdir()) if not c.name.startswith(".") and is_bag(c)]
