"""Reading frames: the initial/goal (and probe) frames of a bag as an :class:`ImagePair`, or a range lazily.

The composition of the other modules: open (:mod:`.opening`), choose the topic and the messages
(:mod:`.selection`), decode them (:mod:`.decoding`), attach the calibration (:mod:`.calibration`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from ...errors import BagError
from .calibration import read_camera_info
from .decoding import decode_image, encoding_of, header_ns
from .opening import open_bag, reading
from .selection import (
    Chosen,
    FrameSelection,
    count_frames,
    frame_targets,
    index_times,
    select_seek,
    select_stream,
    select_topic,
    topic_conns,
)

__all__ = ["ImagePair", "Frame", "read_image_pair", "iter_frames"]


@dataclass(frozen=True)
class Frame:
    """One decoded frame: index on the topic, bag time, header stamp, gray uint8 image."""

    index: int
    stamp_ns: int
    header_stamp_ns: int
    image: np.ndarray


@dataclass(frozen=True)
class ImagePair:
    """Two frames of one image topic, gray uint8, plus the bag's calibration (if any).

    ``camera`` is an ``ibvsplan.estimation.camera.CameraModel`` or None (no CameraInfo,
    or an uncalibrated one).  ``stamps_ns`` are the bag (receive) times of the two
    frames, ``indices`` their 0-based positions on ``topic``.  ``warnings`` are
    human-readable notes for the CLI (e.g. "CameraInfo is uncalibrated").
    """

    image0: np.ndarray
    image1: np.ndarray
    camera: Any
    stamps_ns: tuple[int, int]
    topic: str
    indices: tuple[int, int]
    n_frames: int = 0
    encoding: str = ""
    path: str = ""
    header_stamps_ns: tuple[int, int] = (0, 0)
    warnings: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)
    #: the probe frame (translation probe, issue 9) when ``probe_index``/``probe_time`` was given, else None
    probe: "Frame | None" = None


def read_image_pair(
    path: "str | os.PathLike[str]",
    selection: FrameSelection | None = None,
    *,
    max_pixels: int | None = None,
    **fields: Any,
) -> ImagePair:
    """The initial and goal frames of one image topic of a bag, as gray uint8, plus the calibration.

    ``selection`` (a :class:`FrameSelection`) names the topic and the frames; its fields may be given as
    keywords instead (``read_image_pair(p, topic="/cam", goal_index=5)``), not both:

    * ``frames`` (``"START:STOP"`` or a tuple, Python slice semantics, negative from the end)
      restricts the topic to a range of frames: the indices then count inside that range
      (``--frames 100:400`` with the default indices plans from frame 100 to frame 399).
    * ``initial_time``/``goal_time`` (seconds after the topic's first message, or an absolute
      stamp >= 1e9 s) override the indices; the nearest message is used.  ``None`` indices
      mean the defaults 0 and -1.
    * ``probe_index`` / ``probe_time`` (same conventions as the initial ones) also read a third frame,
      the translation probe, into ``ImagePair.probe`` (a :class:`Frame`); it must differ from the
      initial and the goal frames.

    Raises BagError (exit 6) for corrupt, truncated or empty bags, a missing or non-image topic, a
    topic with fewer than two frames, equal initial and goal frames, unsupported or undecodable
    encodings and images above ``max_pixels`` (None = 100 megapixels, checked before decoding);
    InputError (exit 3) when the path does not exist or cannot be read.
    """
    if selection is None:
        selection = FrameSelection(**fields)
    elif fields:
        raise TypeError(f"read_image_pair: give a FrameSelection or its fields, not both ({', '.join(fields)})")
    where = str(path)
    with open_bag(path) as r, reading(path):
        topic = select_topic(r, selection.topic, where)
        loc = f"{where}:{topic}"
        conns = topic_conns(r, topic)
        n = count_frames(r, topic)
        _check_two_frames(n, topic, where)
        times = index_times(conns)  # ROS1: bag time of every message, from the index already in memory
        t_first = times[0] if times else (_first_time(r, conns) if selection.wants_time else None)
        want_idx, want_t = frame_targets(selection, n, t_first, loc)
        if times is not None:
            chosen = select_seek(r, conns, times, want_idx, want_t, loc)
        else:
            chosen = select_stream(r, conns, n, t_first, want_idx, want_t, loc)
        return _decode_pair(r, chosen, n, topic, where, max_pixels)


def _check_two_frames(n: int, topic: str, where: str) -> None:
    if n == 0:
        raise BagError(f"topic {topic} has no messages", where=where, hint="record some frames")
    if n == 1:
        raise BagError(
            f"topic {topic} has one frame only; a plan needs an initial and a goal frame",
            where=where,
            hint="record at least two frames (or give two images)",
        )


def _first_time(r: Any, conns: list[Any]) -> int | None:
    """Bag time (ns) of the topic's first message (one message read), None for a topic without readable ones."""
    for _c, t, _raw in r.messages(connections=conns):
        return int(t)
    return None


def _decode_pair(r: Any, chosen: dict[str, Chosen], n: int, topic: str, where: str,
                 max_pixels: int | None) -> ImagePair:
    """Deserialize and decode the chosen initial, goal (and probe) messages; check they are distinct frames
    of one size; attach the topic's calibration."""
    loc = f"{where}:{topic}"
    first, last = chosen["initial"], chosen["goal"]
    if first.index == last.index:
        raise BagError(
            f"initial and goal are the same frame (index {first.index} of {n})",
            where=loc,
            hint="choose two different frames",
        )
    probe = _decode_probe(r, chosen, n, loc, max_pixels)
    m0 = r.deserialize(first.raw, first.conn.msgtype)
    m1 = r.deserialize(last.raw, last.conn.msgtype)
    img0 = decode_image(m0, first.conn.msgtype, f"{loc} frame {first.index}", max_pixels)
    img1 = decode_image(m1, last.conn.msgtype, f"{loc} frame {last.index}", max_pixels)
    if img0.shape != img1.shape:
        raise BagError(
            f"frames {first.index} and {last.index} have different sizes "
            f"({img0.shape[1]}x{img0.shape[0]} vs {img1.shape[1]}x{img1.shape[0]})",
            where=loc,
        )
    if probe is not None and probe.image.shape != img0.shape:
        raise BagError(f"the probe frame {probe.index} is {probe.image.shape[1]}x{probe.image.shape[0]}, the initial frame "
                       f"{img0.shape[1]}x{img0.shape[0]}", where=loc)
    camera, warnings = read_camera_info(r, topic, (int(img0.shape[1]), int(img0.shape[0])), where)
    msgtype = topic_conns(r, topic)[0].msgtype
    return ImagePair(
        image0=img0,
        image1=img1,
        camera=camera,
        stamps_ns=(int(first.stamp_ns), int(last.stamp_ns)),
        topic=topic,
        indices=(int(first.index), int(last.index)),
        n_frames=n,
        encoding=encoding_of(m0, msgtype),
        path=where,
        header_stamps_ns=(header_ns(m0), header_ns(m1)),
        warnings=tuple(warnings),
        meta={"msgtype": msgtype},
        probe=probe,
    )


def _decode_probe(r: Any, chosen: dict[str, Chosen], n: int, loc: str, max_pixels: int | None) -> Frame | None:
    """The probe frame when one was chosen (it must be a third frame), else None."""
    if "probe" not in chosen:
        return None
    p = chosen["probe"]
    if p.index in (chosen["initial"].index, chosen["goal"].index):
        which = "initial" if p.index == chosen["initial"].index else "goal"
        raise BagError(
            f"the probe is the same frame as the {which} frame (index {p.index} of {n})",
            where=loc,
            hint="the probe is a third frame: the camera translated from the initial pose (--probe-index / --probe-time)",
        )
    msg = r.deserialize(p.raw, p.conn.msgtype)
    return Frame(int(p.index), int(p.stamp_ns), header_ns(msg), decode_image(msg, p.conn.msgtype, f"{loc} frame {p.index}",
                                                                             max_pixels))


def iter_frames(
    path: "str | os.PathLike[str]",
    topic: str | None = None,
    start: int = 0,
    stop: int | None = None,
    step: int = 1,
    max_pixels: int | None = None,
) -> Iterator[Frame]:
    """Decode frames ``start:stop:step`` (Python slice semantics, negatives from the end) of one topic, lazily.

    Only the selected messages are deserialized and decoded; one frame is held at a time.
    """
    if step <= 0:
        raise BagError(f"frame step {step} must be positive", where=str(path))
    with open_bag(path) as r, reading(path):
        topic = select_topic(r, topic, str(path))
        conns = topic_conns(r, topic)
        n = count_frames(r, topic)
        idx = range(n)[slice(start, stop, step)]
        if len(idx) == 0:
            return
        wanted_lo, wanted_hi = idx.start, idx[-1]
        for i, (c, t, raw) in enumerate(r.messages(connections=conns)):
            if i > wanted_hi:
                break
            if i < wanted_lo or (i - wanted_lo) % step:
                continue
            msg = r.deserialize(raw, c.msgtype)
            yield Frame(i, int(t), header_ns(msg), decode_image(msg, c.msgtype, f"{path}:{topic} frame {i}", max_pixels))
