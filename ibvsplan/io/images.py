"""Read an image file as a gray uint8 array (H, W), with clear errors."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["read_gray", "read_mask"]


def read_gray(path: "str | os.PathLike[str]", what: str = "image") -> np.ndarray:
    """Gray uint8 (H, W) from any format cv2 reads (colour is converted, 16-bit is scaled)."""
    import cv2

    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} not found", where=str(p), hint="check the path")
    if p.is_dir():
        raise InputError(f"{what} is a directory, not an image file", where=str(p),
                         hint="give two image files, or one bag (file or ROS2 bag directory) alone")
    try:
        data = np.fromfile(str(p), dtype=np.uint8)
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror or exc}", where=str(p)) from None
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise InputError(f"{what} is not a readable image (empty, truncated or unknown format)", where=str(p),
                         hint="use PNG, JPEG, BMP, TIFF or PGM files")
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = cv2.normalize(np.nan_to_num(img.astype(np.float32)), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if img.ndim == 3:
        img = cv2.cvtColor(img, {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}.get(img.shape[2], cv2.COLOR_BGR2GRAY)) \
            if img.shape[2] in (3, 4) else img[..., 0]
    return np.ascontiguousarray(img)


def read_mask(path: "str | os.PathLike[str]") -> np.ndarray:
    """A detection mask image: non-zero pixels are used."""
    return read_gray(path, "mask image")
