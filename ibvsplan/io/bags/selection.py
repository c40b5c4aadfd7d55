"""Frame selection: which topic, and which messages on it, a request names -- read without decoding.

Topic: the one given (checked), else the bag's only image stream (``X`` and ``X/compressed`` count as
one stream: the raw ``X`` is used).  Frames by index (0-based, negative from the end; inside
``frames = (start, stop)`` when a range is given) or by time in seconds after the topic's first message
(an absolute stamp >= 1e9 s is also accepted); the nearest message wins (ties: the earlier one).  Times
are bag (receive) times, not header stamps.  A :class:`FrameSelection` carries one request, validated once.

Memory and speed: ROS1 bags keep the time of every message in their index, so the frames are chosen
from those times and only the selected messages are read (:func:`select_seek`, seeking by time).  For
ROS2 bags one lazy pass over the topic (:func:`select_stream`) keeps only the raw bytes of the selected
messages and stops after the last one needed.  Either way memory does not grow with the bag; negative
indices use the message counts of the bag's metadata (no extra pass).
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ...errors import BagError
from .decoding import IMAGE_MSGTYPES

__all__ = [
    "ABSOLUTE_TIME_S",
    "FrameSelection",
    "image_topics",
    "stream_base",
    "select_topic",
    "count_frames",
    "topic_conns",
    "frames_text",
    "parse_frame_range",
    "index_times",
    "frame_targets",
    "select_seek",
    "select_stream",
    "Chosen",
]

ABSOLUTE_TIME_S = 1e9  # a time >= this (s) is an absolute stamp, not an offset from the first message


@dataclass(frozen=True)
class FrameSelection:
    """Which frames of a bag to read (see the module doc for the conventions).

    ``topic`` None = the bag's only image stream.  ``initial_index`` / ``goal_index`` (None: 0 and -1)
    are 0-based, negative from the end, counted inside ``frames`` when it is given; ``frames`` is
    ``"START:STOP"`` or a ``(start, stop)`` tuple (slice semantics), stored as the tuple.
    ``initial_time`` / ``goal_time`` (s after the topic's first message, or an absolute stamp >= 1e9 s)
    override the indices.  ``probe_index`` / ``probe_time`` ask for a third frame, the translation probe
    (same conventions); both None = no probe.  A malformed ``frames`` raises BagError.
    """

    topic: str | None = None
    initial_index: int | None = 0
    goal_index: int | None = -1
    initial_time: float | None = None
    goal_time: float | None = None
    frames: "str | tuple[int | None, int | None] | None" = None
    probe_index: int | None = None
    probe_time: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "initial_index", 0 if self.initial_index is None else int(self.initial_index))
        set_(self, "goal_index", -1 if self.goal_index is None else int(self.goal_index))
        if self.frames is not None:
            set_(self, "frames", parse_frame_range(self.frames))

    @property
    def wants_probe(self) -> bool:
        return self.probe_index is not None or self.probe_time is not None

    @property
    def wants_time(self) -> bool:
        """True when a frame is chosen by time (the topic's first time is then needed)."""
        return self.initial_time is not None or self.goal_time is not None or self.probe_time is not None


class Chosen(NamedTuple):
    """One selected message, not yet deserialized: its index on the topic, bag time (ns), connection, raw bytes."""

    index: int
    stamp_ns: int
    conn: Any
    raw: Any


# ---------------------------------------------------------------------------------------------
# topics


def image_topics(reader: Any) -> dict[str, str]:
    """``{topic: msgtype}`` of every Image/CompressedImage topic, sorted by topic."""
    out = {}
    for c in reader.connections:
        if c.msgtype in IMAGE_MSGTYPES:
            out[c.topic] = c.msgtype
    return dict(sorted(out.items()))


def stream_base(topic: str) -> str:
    """``/ns/image_raw/compressed`` -> ``/ns/image_raw`` (image_transport sub-topics)."""
    for suffix in ("/compressed", "/compressedDepth", "/theora", "/qoi", "/zstd"):
        if topic.endswith(suffix):
            return topic[: -len(suffix)]
    return topic


def select_topic(reader: Any, topic: str | None, where: str) -> str:
    """The image topic to read: ``topic`` if given (checked), else the bag's only image stream."""
    imgs = image_topics(reader)
    if topic is not None:
        if topic in imgs:
            return topic
        types = {c.topic: c.msgtype for c in reader.connections}
        listing = ", ".join(imgs) if imgs else "none"
        if topic in types:
            raise BagError(
                f"topic {topic} is not an image topic (it is {types[topic]})",
                where=where,
                hint=f"image topics in this bag: {listing}",
            )
        raise BagError(f"topic {topic} not found in the bag", where=where, hint=f"image topics in this bag: {listing}")
    if not imgs:
        if not reader.connections:
            raise BagError("bag is empty (no topics)", where=where, hint="record a sensor_msgs/Image topic")
        others = ", ".join(sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections}))
        raise BagError(
            "bag has no sensor_msgs/Image or CompressedImage topic",
            where=where,
            hint=f"topics in this bag: {others}",
        )
    if len(imgs) == 1:
        return next(iter(imgs))
    streams: dict[str, list[str]] = {}
    for t in imgs:
        streams.setdefault(stream_base(t), []).append(t)
    if len(streams) == 1:
        base, members = next(iter(streams.items()))
        return base if base in imgs else sorted(members)[0]
    raise BagError(
        f"bag has {len(imgs)} image topics; choose one with --topic",
        where=where,
        hint=f"image topics: {', '.join(imgs)}",
    )

# ---------------------------------------------------------------------------------------------
# frames


def count_frames(reader: Any, topic: str) -> int:
    """Messages on ``topic`` according to the bag's index (no pass over the data)."""
    return int(sum(c.msgcount for c in reader.connections if c.topic == topic))


def topic_conns(reader: Any, topic: str) -> list[Any]:
    """The reader's connections of ``topic`` (ROS1 bags may have several per topic)."""
    return [c for c in reader.connections if c.topic == topic]


def frames_text(a: int | None, z: int | None) -> str:
    """``(100, None)`` -> ``"100:"``: a frame range as the user writes it."""
    return f"{'' if a is None else a}:{'' if z is None else z}"


def parse_frame_range(spec: "str | tuple[int | None, int | None]") -> tuple[int | None, int | None]:
    """``"START:STOP"`` (either may be empty, negative from the end) -> (start, stop); BagError when malformed."""
    if isinstance(spec, tuple):
        return spec
    m = re.fullmatch(r"\s*(-?\d+)?\s*:\s*(-?\d+)?\s*", str(spec))
    if m is None:
        raise BagError(f"frame range {spec!r} is not START:STOP", hint="e.g. --frames 100:400, --frames 10:, --frames :-5")
    return tuple(None if g is None else int(g) for g in m.groups())  # type: ignore[return-value]


def resolve_index(i: int, n: int, name: str, where: str, of: str = "the topic") -> int:
    """Index ``i`` (negative from the end) into ``range(n)``; BagError when out of range."""
    j = i + n if i < 0 else i
    if not 0 <= j < n:
        raise BagError(
            f"{name} {i} is out of range: {of} has {n} frames",
            where=where,
            hint=f"use 0..{n - 1}, or -1..-{n} from the end",
        )
    return j


def time_target(s: float, t_first: int, name: str, where: str) -> int:
    """Bag time (ns) of ``s`` seconds after ``t_first`` (ns), or of the absolute stamp ``s`` >= 1e9 s."""
    s = float(s)
    if not np.isfinite(s):
        raise BagError(f"{name} {s} is not a finite number of seconds", where=where)
    if s >= ABSOLUTE_TIME_S:
        return int(round(s * 1e9))
    if s < 0:
        raise BagError(f"{name} {s:g} s is negative", where=where, hint="give seconds after the topic's first message")
    return t_first + int(round(s * 1e9))


def index_times(conns: list[Any]) -> list[int] | None:
    """Bag times of all messages of ``conns`` without reading them (ROS1 keeps its index in memory), or None."""
    try:
        if not all(isinstance(getattr(c.owner, "indexes", None), dict) for c in conns):
            return None
        times = [e.time for c in conns for e in c.owner.indexes[c.id]]
    except (AttributeError, KeyError, TypeError):
        return None
    times.sort()
    return times if len(times) == sum(c.msgcount for c in conns) else None


def time_range_error(name: str, target: int, t_first: int, t_last: int, loc: str) -> BagError:
    """The error for a target time (ns) more than 1 s outside ``t_first .. t_last``."""
    return BagError(
        f"{name} time {(target - t_first) / 1e9:.3f} s is outside the topic's {(t_last - t_first) / 1e9:.3f} s "
        "(more than 1 s from any frame)",
        where=loc,
        hint="give seconds after the topic's first message, 0 .. duration, or an absolute stamp",
    )


def select_seek(r: Any, conns: list[Any], times: list[int], want_idx: dict[str, int], want_t: dict[str, int],
                loc: str) -> dict[str, Chosen]:
    """Choose frames from the sorted message ``times`` (ns), then read only those messages (seeking by time).

    ``want_idx``: name -> index on the topic; ``want_t``: name -> target bag time (ns, the nearest wins).
    """
    idx = dict(want_idx)
    for name, target in want_t.items():
        if target < times[0] - 10**9 or target > times[-1] + 10**9:
            raise time_range_error(name, target, times[0], times[-1], loc)
        k = bisect.bisect_left(times, target)
        cands = [j for j in (k - 1, k) if 0 <= j < len(times)]
        j = min(cands, key=lambda j: (abs(times[j] - target), j))
        idx[name] = bisect.bisect_left(times, times[j])  # the first of messages sharing that stamp
    chosen = {}
    for name, j in idx.items():
        t = times[j]
        skip = j - bisect.bisect_left(times, t)  # messages with the same stamp before j
        for c, tt, raw in r.messages(connections=conns, start=t, stop=t + 1):
            if skip == 0:
                chosen[name] = Chosen(j, tt, c, raw)
                break
            skip -= 1
        else:
            raise BagError(f"{name} frame {j} could not be read", where=loc, hint="the bag may be truncated")
    return chosen


def select_stream(r: Any, conns: list[Any], n: int, t_first: int | None, want_idx: dict[str, int],
                  want_t: dict[str, int], loc: str) -> dict[str, Chosen]:
    """One lazy pass over the topic keeping only the raw bytes of the chosen messages (arguments as
    :func:`select_seek`; ``n`` the index's message count, ``t_first`` the topic's first time)."""
    chosen: dict[str, Chosen] = {}
    best: dict[str, tuple[int, int, int, Any, Any]] = {}  # name -> (|dt|, index, t, conn, raw)
    last_idx_needed = max(want_idx.values(), default=-1)
    i = -1
    last_t = None
    for c, t, raw in r.messages(connections=conns):
        i += 1
        last_t = t
        for name, j in want_idx.items():
            if j == i:
                chosen[name] = Chosen(i, t, c, raw)
        for name, target in want_t.items():
            d = abs(t - target)
            if name not in best or d < best[name][0]:
                best[name] = (d, i, t, c, raw)
        if i >= last_idx_needed and all(t > tg for tg in want_t.values()):
            break
    n_seen = i + 1
    for name, j in want_idx.items():
        if name not in chosen:
            raise BagError(
                f"{name} index {j} not found: the topic has {n_seen} readable frames (index says {n})",
                where=loc,
                hint="the bag may be truncated",
            )
    for name, target in want_t.items():
        if name not in best or t_first is None or last_t is None:
            raise BagError(f"{name} time: the topic has no readable frames (index says {n})", where=loc,
                           hint="the bag may be truncated")
        _d, j, t, c, raw = best[name]
        if target < t_first - 10**9 or target > last_t + 10**9:
            raise time_range_error(name, target, t_first, last_t, loc)
        chosen[name] = Chosen(j, t, c, raw)
    return chosen


def frame_targets(sel: FrameSelection, n: int, t_first: int | None, loc: str) -> tuple[dict[str, int], dict[str, int]]:
    """``(want_idx, want_t)`` of :func:`select_seek` for ``sel`` on a topic of ``n`` messages whose first bag
    time is ``t_first`` (ns; needed only when a frame is chosen by time): indices resolved inside the range."""
    sub = range(n)
    of = "the topic"
    if sel.frames is not None:
        a, z = sel.frames
        sub = range(n)[slice(a, z)]
        if len(sub) < 2:
            raise BagError(f"frame range {frames_text(a, z)} selects {len(sub)} of the topic's {n} frames",
                           where=loc, hint="a plan needs at least two frames in the range")
        of = f"the frame range {frames_text(a, z)}"
    wanted = [("initial", sel.initial_index, sel.initial_time), ("goal", sel.goal_index, sel.goal_time)]
    if sel.wants_probe:
        wanted.append(("probe", 0 if sel.probe_index is None else int(sel.probe_index), sel.probe_time))
    want_idx: dict[str, int] = {}
    want_t: dict[str, int] = {}
    for name, idx, tm in wanted:
        if tm is None:
            want_idx[name] = sub[resolve_index(idx, len(sub), f"{name} index", loc, of)]
        elif t_first is None:
            raise BagError(f"{name} time: the topic has no readable frames", where=loc, hint="the bag may be truncated")
        else:
            want_t[name] = time_target(tm, t_first, f"{name} time", loc)
    return want_idx, want_t
