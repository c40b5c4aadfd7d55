"""The camera on the input side: :class:`CameraModel` is :class:`ibvsplan.types.Camera` (K, distortion, image
size, source; lens methods in numpy, :mod:`ibvsplan.core.lens`) whose construction errors are InputError.

A calibration passed between the stages (camera files, a bag's CameraInfo, ``--focal`` /
``--principal-point``, self-calibration, the coarse guess) is an *input*: a bad one is exit 3 with the
source named, where a bad camera inside a geometry is a GeometryError (exit 4).  Anything that takes a
camera takes either (``isinstance(cam, Camera)``).  Pixels follow the OpenCV convention (centre of the
top-left pixel = (0, 0)).
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError, InputError
from ..types import Camera

__all__ = ["CameraModel", "Camera", "coarse_camera"]


class CameraModel(Camera):
    """:class:`ibvsplan.types.Camera` raising InputError (``where`` = its source) instead of GeometryError.

    ``CameraModel(K, dist=None, image_size=None, source="unknown")``; ``with_K`` / ``scaled_to`` keep the type."""

    def __post_init__(self) -> None:
        try:
            super().__post_init__()
        except GeometryError as exc:
            raise InputError(exc.what, where=str(self.source), hint=exc.hint) from None


def coarse_camera(image_size: tuple[int, int], focal_px: float | None = None, principal_point: tuple[float, float] | None = None,
                  source: str = "coarse-guess") -> CameraModel:
    """A pinhole camera from the image size: f = 1.2 max(W, H) (a ~45 deg horizontal FOV for 4:3) unless
    given, principal point at the image centre ((W-1)/2, (H-1)/2 in OpenCV pixels) unless given."""
    w, h = image_size
    f = 1.2 * max(w, h) if focal_px is None else float(focal_px)
    cx, cy = ((w - 1) / 2.0, (h - 1) / 2.0) if principal_point is None else (float(principal_point[0]), float(principal_point[1]))
    return CameraModel(K=np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]]), dist=None, image_size=(w, h), source=source)
