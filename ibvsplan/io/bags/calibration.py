"""Calibration from a bag: the ``sensor_msgs/CameraInfo`` of an image topic as a ``CameraModel``.

The CameraInfo topic of ``/ns/image_raw`` is ``/ns/camera_info`` (else the only CameraInfo topic of
the namespace, else the bag's only CameraInfo topic); its first message is used.  ROS1 ``K``/``D`` and
ROS2 ``k``/``d`` both work; ``K[0] == 0`` means uncalibrated and gives ``camera=None`` (the estimation
then self-calibrates).  No CameraInfo is not an error: the reasons there is no calibration are warnings.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import InputError
from .selection import stream_base

__all__ = ["CAMERA_INFO_MSGTYPE", "camera_info_topic", "read_camera_info"]

CAMERA_INFO_MSGTYPE = "sensor_msgs/msg/CameraInfo"


def camera_info_topic(reader: Any, image_topic: str) -> str | None:
    """The CameraInfo topic that calibrates ``image_topic`` (rule in the module doc), or None."""
    infos = sorted({c.topic for c in reader.connections if c.msgtype == CAMERA_INFO_MSGTYPE})
    if not infos:
        return None
    ns = stream_base(image_topic).rsplit("/", 1)[0]
    want = f"{ns}/camera_info"
    if want in infos:
        return want
    same_ns = [t for t in infos if t.rsplit("/", 1)[0] == ns]
    if len(same_ns) == 1:
        return same_ns[0]
    if len(infos) == 1:
        return infos[0]
    return None


def read_camera_info(reader: Any, image_topic: str, image_size: tuple[int, int] | None = None, where: str = ""):
    """The calibration for ``image_topic``: ``(CameraModel or None, warnings)``.

    Uses the first CameraInfo message of the matching topic.  ``K[0] == 0`` (uncalibrated),
    no CameraInfo topic, or an ambiguous choice give None.
    """
    warnings: list[str] = []
    topic = camera_info_topic(reader, image_topic)
    if topic is None:
        if any(c.msgtype == CAMERA_INFO_MSGTYPE for c in reader.connections):
            warnings.append(f"several CameraInfo topics and none matches {image_topic}: no calibration from the bag")
        return None, warnings
    conns = [c for c in reader.connections if c.topic == topic]
    msg = None
    for c, _t, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, c.msgtype)
        break
    if msg is None:
        return None, warnings
    K = _matrix_field(msg, "k").reshape(3, 3)
    if K[0, 0] == 0 or not np.all(np.isfinite(K)):
        warnings.append(f"CameraInfo on {topic} is uncalibrated (K[0] = 0): no calibration from the bag")
        return None, warnings
    D = _matrix_field(msg, "d").ravel()
    dist = D.copy() if D.size else None
    size = (int(msg.width), int(msg.height))
    if size[0] <= 0 or size[1] <= 0:
        size = tuple(image_size) if image_size else size
    elif image_size is not None and tuple(image_size) != size:
        warnings.append(
            f"CameraInfo on {topic} is for {size[0]}x{size[1]} but the images are {image_size[0]}x{image_size[1]}"
        )
    model = str(getattr(msg, "distortion_model", "") or "")
    if dist is not None and model and model not in ("plumb_bob", "rational_polynomial"):
        warnings.append(f"CameraInfo distortion model {model!r} is not OpenCV's pinhole model: distortion ignored")
        dist = None
    from ...estimation.camera import CameraModel

    try:
        cam = CameraModel(K=K, dist=dist, image_size=size, source=f"bag:{topic}")
    except InputError as exc:
        warnings.append(f"CameraInfo on {topic} is unusable ({exc.what}): no calibration from the bag")
        return None, warnings
    return cam, warnings



def _matrix_field(msg: Any, name: str) -> np.ndarray:
    """A CameraInfo array field by its ROS2 name (``k``, ``d``) or its ROS1 name (``K``, ``D``), as float64."""
    return np.asarray(getattr(msg, name) if hasattr(msg, name) else getattr(msg, name.upper()), np.float64)
