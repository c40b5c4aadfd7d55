"""Views of one camera for ``ibvsplan calibrate``: image files, folders of images, or one bag's image topic.

``load_views(inputs, topic, max_views, max_pixels)`` returns [(name, gray uint8 (H, W))]: image files as given,
a folder's images in name order (``IMAGE_SUFFIXES``, not recursive), or ``max_views`` frames of a bag's image topic
spread evenly over it (read through the public names of ``ibvsplan.io.bags``: ``is_bag``, ``open_bag``,
``reading``, ``select_topic``, ``count_frames``, ``iter_frames``).  InputError (exit 3) for a missing or unreadable
file or a folder without images; UsageError (exit 2) for a bag mixed with other inputs or ``--topic`` without a
bag; BagError (exit 6) from the bag reader.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import InputError, UsageError
from ..options import DEFAULT_MAX_VIEWS

__all__ = ["load_views", "IMAGE_SUFFIXES", "DEFAULT_MAX_VIEWS"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pnm", ".webp")


def _folder_images(folder: Path) -> list[Path]:
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError("the folder holds no image files", where=str(folder),
                         hint="give image files (" + ", ".join(IMAGE_SUFFIXES) + "), a folder of them, or a bag")
    return files


def _bag_views(path: str, topic: str | None, max_views: int, max_pixels: int | None) -> list[tuple[str, np.ndarray]]:
    from . import bags

    with bags.open_bag(path) as reader, bags.reading(path):
        topic = bags.select_topic(reader, topic, str(path))
        n = bags.count_frames(reader, topic)
    step = max(1, -(-n // max(1, max_views)))
    return [(f"{path}:{topic}#{fr.index}", fr.image) for fr in bags.iter_frames(path, topic, step=step, max_pixels=max_pixels)]


def load_views(inputs: Sequence[str], topic: str | None = None, max_views: int = DEFAULT_MAX_VIEWS,
               max_pixels: int | None = None) -> list[tuple[str, np.ndarray]]:
    """The views named by ``inputs`` (module doc), in order."""
    from . import bags
    from .images import read_gray

    inputs = [str(i) for i in inputs]
    is_bag = [bags.is_bag(i) for i in inputs]
    if any(is_bag):
        if len(inputs) > 1:
            raise UsageError("a bag is calibrated alone (its image topic holds the views)",
                             hint="give one bag, or image files and folders without a bag")
        return _bag_views(inputs[0], topic, max_views, max_pixels)
    if topic is not None:
        raise UsageError("--topic picks a bag's image topic, and the inputs are images", hint="drop --topic")
    files: list[Path] = []
    for i in inputs:
        p = Path(i)
        if p.is_dir():
            files += _folder_images(p)
        elif not p.exists():
            raise InputError("view not found", where=i, hint="check the path")
        else:
            files.append(p)
    return [(os.fspath(f), read_gray(f, "view", max_pixels)) for f in files]
