"""What an input holds, before planning: ``ibvsplan info`` (as ``rosbag info`` / ``ros2 bag info``).

:func:`describe` returns a plain dict (no printing) for one input: a ROS bag (ROS1 ``.bag``, ROS2 bag
folder, lone ``.db3``/``.mcap``), an image file, a camera calibration file (the ``--camera`` formats), or
one of ibvsplan's own files: a YAML plan (``plan -o plan.yaml``) or a geometry file (``estimate``).
:func:`expand` turns command-line inputs into the list to describe (a folder that is not a bag stands for
the bags inside it, as ``batch`` expands it).  :func:`format_text` renders the human listing.

Bags reuse the reader of :mod:`ibvsplan.io.bags`: the topic ``plan`` picks by default is
:func:`~ibvsplan.io.bags.select_topic`'s answer, the calibration it would take is
:func:`~ibvsplan.io.bags.read_camera_info`'s, and "decodable" is :func:`~ibvsplan.io.bags.decode_image` run
on the first message of each image topic.  Encodings and sizes come from the first and last message of the
topic (their headers; a CompressedImage's size from its PNG/JPEG header).  Per-topic rates and time ranges
use the bag (receive) times of every message of the image and CameraInfo topics: a ROS1 bag has them in its
index (nothing else is read); a ROS2 bag needs one pass over those topics' messages (their bytes are read,
nothing is decoded but the first frame).  Other topics are listed from the bag's index only.

Keys of a bag's dict (stable, documented in docs/bags-and-batch.md): ``path``, ``kind`` (``bag``),
``storage`` (``ros1``, ``sqlite3``, ``mcap``), ``size_bytes``, ``messages``, ``start_ns``, ``end_ns``,
``duration_s``, ``default_topic`` (None when ``plan`` would refuse: ``default_topic_note`` says why),
``image_topics``, ``camera_info_topics``, ``other_topics`` (lists of dicts, sorted by topic).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..errors import BagError, InputError

__all__ = ["describe", "expand", "format_text", "INFO_FORMAT_VERSION", "IMAGE_SUFFIXES", "CAMERA_SUFFIXES"]

#: ``ibvsplan_info`` in the YAML/JSON document; raised when a key changes meaning or disappears
INFO_FORMAT_VERSION = 1
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".jpe", ".bmp", ".dib", ".tif", ".tiff", ".pgm", ".ppm", ".pnm", ".pbm",
                  ".pam", ".pfm", ".webp", ".exr", ".hdr", ".pic", ".jp2", ".gif", ".sr", ".ras", ".avif")
CAMERA_SUFFIXES = (".yaml", ".yml", ".json", ".xml")
_BAG_SUFFIXES = (".bag", ".db3", ".mcap")


def expand(inputs: Iterable["str | os.PathLike[str]"]) -> list[str]:
    """The inputs to describe, in command-line order: a folder that is not itself a bag stands for the
    bags directly inside it (``ibvsplan.batch.expand_inputs``, sorted); anything else is kept as given."""
    from ..batch import expand_inputs
    from .bags import is_bag

    out: list[str] = []
    for x in inputs:
        p = Path(x)
        items = expand_inputs([x]) if (p.is_dir() and not is_bag(p)) else [str(x)]
        out.extend(i for i in items if i not in out)
    return out


def describe(path: "str | os.PathLike[str]", max_pixels: "int | None" = None) -> dict[str, Any]:
    """The listing of one input as a dict (see the module doc); raises InputError (exit 3) for a missing or
    unknown file, BagError (exit 6) for a corrupt bag."""
    p = Path(path)
    if not p.exists():
        raise InputError("input not found", where=str(p), hint="check the path")
    if p.is_dir():
        from .bags import is_bag

        if not is_bag(p):
            raise InputError("folder is not a ROS2 bag (no metadata.yaml) and holds no bags", where=str(p),
                             hint="give bag files (.bag, .db3, .mcap), ROS2 bag folders, or folders of them")
        return describe_bag(p, max_pixels)
    suffix = p.suffix.lower()
    if suffix in _BAG_SUFFIXES:
        return describe_bag(p, max_pixels)
    if suffix in (".yaml", ".yml"):  # ibvsplan's own files first: a plan or a geometry also has a K
        from .plan_file import read_plan_metadata

        meta = read_plan_metadata(p)
        if meta is not None:
            return describe_plan(p, meta)
        if _is_geometry_file(p):
            return describe_geometry(p)
    if suffix in CAMERA_SUFFIXES:
        return describe_camera(p)
    return describe_image(p, max_pixels)


# ---------------------------------------------------------------------------------------------
# image and camera files


def describe_image(path: Path, max_pixels: "int | None" = None) -> dict[str, Any]:
    """``kind: image``: ``width``, ``height``, ``channels``, ``bit_depth``, ``dtype``, ``format``."""
    from ..errors import on_out_of_memory
    from .images import decode_bytes, read_image_file

    with on_out_of_memory("reading the image", str(path)):
        try:
            data = read_image_file(path, "image", max_pixels)  # None: not an image, and not read whole
        except OSError as exc:
            raise InputError(f"cannot read input ({exc.strerror or exc})", where=str(path),
                             hint="check the permissions") from None
        img = decode_bytes(data, str(path), max_pixels=max_pixels) if data is not None else None
    if img is None:
        raise InputError("not a bag, an image or a camera file", where=str(path),
                         hint="give a ROS bag (.bag, .db3, .mcap, ROS2 folder), an image (PNG, JPEG, ...) or a "
                              "calibration file (.yaml, .json, .xml)")
    h, w = img.shape[:2]
    return {
        "path": str(path), "kind": "image", "size_bytes": int(data.size), "format": _image_format(bytes(data[:16])),
        "width": int(w), "height": int(h), "channels": int(img.shape[2]) if img.ndim == 3 else 1,
        "bit_depth": int(img.dtype.itemsize * 8), "dtype": str(img.dtype),
    }


def _image_format(b: bytes) -> str:
    for magic, name in ((b"\x89PNG", "png"), (b"\xff\xd8", "jpeg"), (b"BM", "bmp"), (b"GIF8", "gif"), (b"II*\x00", "tiff"),
                        (b"MM\x00*", "tiff"), (b"qoif", "qoi"), (b"\x76\x2f\x31\x01", "exr"), (b"#?", "hdr")):
        if b.startswith(magic):
            return name
    if b[:4] == b"RIFF" and b[8:12] == b"WEBP":
        return "webp"
    if b[:1] == b"P" and b[1:2] in b"1234567fF":
        return "pnm"
    return "other"


def _distortion_model(dist: "np.ndarray | None") -> str:
    """OpenCV's coefficient count -> the ROS name (4/5: plumb_bob, 8: rational_polynomial)."""
    if dist is None:
        return "none"
    return {4: "plumb_bob", 5: "plumb_bob", 8: "rational_polynomial"}.get(int(dist.size), f"opencv_{dist.size}")


def _camera_dict(cam: Any) -> dict[str, Any]:
    K = np.asarray(cam.K, float)
    return {
        "fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2]),
        "K": [float(v) for v in K.ravel()],
        "distortion_model": _distortion_model(cam.dist),
        "D": [] if cam.dist is None else [float(v) for v in cam.dist],
        "width": None if cam.image_size is None else int(cam.image_size[0]),
        "height": None if cam.image_size is None else int(cam.image_size[1]),
    }


def describe_camera(path: Path) -> dict[str, Any]:
    """``kind: camera``: K (and fx, fy, cx, cy), distortion model and coefficients, image size (None when the
    file has none), read with :func:`ibvsplan.io.camera_file.load_camera` (what ``--camera`` would use)."""
    from .camera_file import load_camera

    cam = load_camera(path)
    return {"path": str(path), "kind": "camera", **_camera_dict(cam)}


# ---------------------------------------------------------------------------------------------
# plan and geometry files (ibvsplan's own)


def _is_geometry_file(path: Path) -> bool:
    """A YAML mapping with a geometry's keys p0, p1, G, g (an OpenCV FileStorage camera file is no YAML 1.1)."""
    from ..errors import IbvsplanError
    from .yamlio import load_yaml_file

    try:
        d = load_yaml_file(path, "YAML file", allow_aliases=False)
    except IbvsplanError:
        return False
    return isinstance(d, dict) and {"p0", "p1", "G", "g"} <= set(d)


def _num(x: Any) -> "float | None":
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None


def describe_plan(path: Path, meta: dict[str, Any]) -> dict[str, Any]:
    """``kind: plan`` (a YAML plan written by ``ibvsplan plan``, from its metadata only: the data columns are
    not read): ``algorithm``, ``samples``, ``points``, ``width``, ``height``, ``visible``,
    ``min_clearance_px``, ``max_image_step_px``, ``endpoint_residual_px``, ``margins``, ``theta_deg``,
    ``duration_s``, ``has_K`` (render can draw its camera path)."""
    size = meta.get("image_size") if isinstance(meta.get("image_size"), list) else [None, None]
    margins = meta.get("margins") if isinstance(meta.get("margins"), dict) else None
    return {
        "path": str(path), "kind": "plan", "format_version": meta.get("format_version"),
        "algorithm": meta.get("algorithm"), "samples": meta.get("samples"), "points": meta.get("points"),
        "width": size[0] if len(size) == 2 else None, "height": size[1] if len(size) == 2 else None,
        "visible": meta.get("visible"), "min_clearance_px": _num(meta.get("min_clearance_px")),
        "max_image_step_px": _num(meta.get("max_image_step_px")),
        "endpoint_residual_px": _num(meta.get("endpoint_residual_px")),
        "margins": None if margins is None else {k: _num(v) for k, v in margins.items()},
        "theta_deg": _num(meta.get("theta_deg")), "duration_s": _num(meta.get("duration_s")),
        "has_K": meta.get("K") is not None,
    }


def describe_geometry(path: Path) -> dict[str, Any]:
    """``kind: geometry`` (read and checked as ``plan --geometry`` would): ``points``, ``width``, ``height``,
    ``theta_deg`` (G's rotation angle), ``route`` and ``method`` of the estimation that wrote it (null for a
    geometry written otherwise), ``calibration`` (where K came from: ``focal_source`` of the estimation,
    ``given`` for a K without an estimation report, null without K), ``K`` (fx, fy, cx, cy with it),
    ``features``, ``matches``, ``inliers`` and ``pixels`` (``raw``/``undistorted``)."""
    from ..core.interpolation import interpolate_G
    from ..errors import GeometryError
    from .geometry_file import load_geometry

    geom = load_geometry(path)
    est = geom.meta.get("estimation") if isinstance(geom.meta.get("estimation"), dict) else {}
    try:
        theta = interpolate_G(geom.G_0_from_1).theta_deg
    except GeometryError:
        theta = _num(est.get("theta_deg"))
    d: dict[str, Any] = {
        "path": str(path), "kind": "geometry", "points": int(geom.p0_px.shape[0]),
        "width": int(geom.image_size[0]), "height": int(geom.image_size[1]), "theta_deg": theta,
        "route": est.get("route"), "method": est.get("method"),
        "calibration": None if geom.K is None else (est.get("focal_source") or "given"),
        "features": est.get("features"), "matches": est.get("matches"), "inliers": est.get("inliers"),
        "pixels": geom.meta.get("pixels", est.get("pixels")),
    }
    K = None if geom.K is None else np.asarray(geom.K, float)
    d.update({"K": None if K is None else [float(v) for v in K.ravel()],
              **({k: None for k in ("fx", "fy", "cx", "cy")} if K is None else
                 {"fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2])})})
    return d


def _plan_lines(d: dict[str, Any]) -> list[str]:
    vis = {True: "yes", False: "NO"}.get(d["visible"], "?")
    m = d["margins"]
    margins = "" if not m else " (margins " + ",".join(f"{v:g}" for v in m.values() if v is not None) + " px)"
    timed = f", {d['duration_s']:g} s" if d["duration_s"] else ", untimed (tau)"

    def px(v: "float | None", digits: int) -> str:
        return "?" if v is None else f"{v:.{digits}f} px"

    return [f"kind:       plan (algorithm {d['algorithm']})",
            f"samples:    {d['samples']} x {d['points']} points, image {_size(d['width'], d['height'])}{timed}",
            f"visible:    {vis}, min FOV clearance {px(d['min_clearance_px'], 2)}{margins}",
            f"steps:      max image step {px(d['max_image_step_px'], 2)}, endpoint residual "
            f"{px(d['endpoint_residual_px'], 3)}",
            "rotation:   " + ("?" if d["theta_deg"] is None else f"theta {d['theta_deg']:.2f} deg"),
            "camera:     " + ("K given (render draws the camera path)" if d["has_K"] else "no K")]


def _geometry_lines(d: dict[str, Any]) -> list[str]:
    est = ", ".join(x for x in (d["features"], d["matches"] is not None and f"{d['matches']} matches",
                                d["inliers"] is not None and f"{d['inliers']} inliers") if x) or "-"
    cal = "none (K not given)" if d["K"] is None else (
        f"{d['calibration']}: fx {d['fx']:.6g}  fy {d['fy']:.6g}  cx {d['cx']:.6g}  cy {d['cy']:.6g}")
    route = d["route"] or "-"
    return [f"kind:       geometry ({d['points']} points, image {_size(d['width'], d['height'])}, "
            f"{d['pixels'] or 'raw'} pixels)",
            "rotation:   " + ("?" if d["theta_deg"] is None else f"theta {d['theta_deg']:.2f} deg"),
            f"route:      {route}" + (f" ({d['method']})" if d["method"] else ""),
            f"calibration: {cal}",
            f"estimation: {est}"]


# ---------------------------------------------------------------------------------------------
# bags


def describe_bag(path: Path, max_pixels: "int | None" = None) -> dict[str, Any]:
    """``kind: bag`` (keys in the module doc)."""
    from . import bags
    from .bag_writer import bag_kind

    where = str(path)
    with bags.open_bag(path) as r, bags.reading(path):
        conns = list(r.connections)
        n_msgs = int(r.message_count)
        empty = n_msgs == 0
        by_topic: dict[str, list[Any]] = {}
        for c in conns:
            by_topic.setdefault(c.topic, []).append(c)
        img_topics = bags.image_topics(r)
        info_topics = sorted(t for t, cs in by_topic.items() if cs[0].msgtype == bags.CAMERA_INFO_MSGTYPE)
        scanned = _scan(r, {t: by_topic[t] for t in list(img_topics) + info_topics})
        try:
            default, note = bags.select_topic(r, None, where), None
        except BagError as exc:
            default = None
            note = "ambiguous: give --topic" if len(img_topics) > 1 else exc.what
        images = []
        for t, msgtype in img_topics.items():
            images.append(_image_topic(r, t, msgtype, scanned[t], max_pixels, where, default))
        for t in images:
            if t["default"] and t["count"] < 2:
                note = f"{t['count']} frame{'' if t['count'] == 1 else 's'} only: a plan needs an initial and a goal frame"
            elif t["default"] and not t["decodable"]:
                note = f"not decodable: {t['decode_error']}"
        infos = []
        pairs = {t: bags.camera_info_topic(r, t) for t in img_topics}
        for t in info_topics:
            infos.append(_info_topic(r, t, scanned[t], sorted(i for i, c in pairs.items() if c == t)))
        others = [{"topic": t, "type": _short(cs[0].msgtype), "count": int(sum(c.msgcount for c in cs))}
                  for t, cs in sorted(by_topic.items()) if t not in img_topics and t not in info_topics]
        start = None if empty else int(r.start_time)
        end = None if empty else int(r.end_time) - 1  # rosbags: 1 ns after the last message
    size = sum(f.stat().st_size for f in path.iterdir() if f.is_file()) if path.is_dir() else path.stat().st_size
    return {
        "path": where, "kind": "bag", "storage": bag_kind(path), "size_bytes": int(size), "messages": n_msgs,
        "start_ns": start, "end_ns": end, "duration_s": None if empty else round((end - start) / 1e9, 9),
        "default_topic": default, "default_topic_note": note,
        "image_topics": images, "camera_info_topics": infos, "other_topics": others,
    }


def _short(msgtype: str) -> str:
    """``sensor_msgs/msg/Image`` as ROS names it in both versions: kept whole (the bag's own spelling)."""
    return str(msgtype)


class _Scan:
    """Bag times of one topic's messages and the raw first/last message (connection, raw bytes)."""

    def __init__(self) -> None:
        self.times: list[int] = []
        self.first: Any = None
        self.last: Any = None


def _scan(r: Any, topics: dict[str, list[Any]]) -> dict[str, _Scan]:
    """Times and first/last raw message per topic: from a ROS1 index (seeking to the two messages),
    else in one pass over the topics' messages (ROS2)."""
    from . import bags

    out = {t: _Scan() for t in topics}
    lazy = {}
    for t, conns in topics.items():
        times = bags.index_times(conns)
        if times is None:
            lazy[t] = conns
            continue
        s = out[t]
        s.times = times
        if times:
            chosen = bags.select_seek(r, conns, times, {"first": 0, "last": len(times) - 1}, {}, t)
            s.first, s.last = (chosen["first"][2], chosen["first"][3]), (chosen["last"][2], chosen["last"][3])
    if lazy:
        topic_of = {id(c): t for t, cs in lazy.items() for c in cs}
        for c, t_ns, raw in r.messages(connections=[c for cs in lazy.values() for c in cs]):
            s = out[topic_of[id(c)]]
            s.times.append(int(t_ns))
            if s.first is None:
                s.first = (c, raw)
            s.last = (c, raw)
        for t in lazy:
            out[t].times.sort()
    return out


def _frames(times: list[int]) -> dict[str, Any]:
    n = len(times)
    span = (times[-1] - times[0]) / 1e9 if n else 0.0
    return {
        "count": n,
        "first_stamp_ns": times[0] if n else None,
        "last_stamp_ns": times[-1] if n else None,
        "span_s": round(span, 9),
        "rate_hz": round((n - 1) / span, 6) if n >= 2 and span > 0 else None,
    }


def _msg_facts(msg: Any, msgtype: str) -> dict[str, Any]:
    """Encoding and size from one message's fields (an Image's header; a CompressedImage's payload header)."""
    from . import bags
    from .images import header_size

    if msgtype == bags.IMAGE_MSGTYPE:
        enc = str(msg.encoding)
        dts, ch = bags.ENCODINGS.get(enc, (None, None))
        return {"encoding": enc, "width": int(msg.width), "height": int(msg.height), "step": int(msg.step),
                "channels": ch, "bit_depth": None if dts is None else np.dtype(dts).itemsize * 8,
                "bigendian": bool(msg.is_bigendian)}
    data = msg.data if isinstance(msg.data, np.ndarray) else np.frombuffer(msg.data, np.uint8)
    size = header_size(data.view(np.uint8)) if data.size else None
    return {"encoding": str(msg.format), "width": None if size is None else int(size[0]),
            "height": None if size is None else int(size[1]),
            "codec": _image_format(bytes(data.view(np.uint8)[:16]))}


def _image_topic(r: Any, topic: str, msgtype: str, s: _Scan, max_pixels: "int | None", where: str,
                 default: "str | None") -> dict[str, Any]:
    from . import bags

    fr = _frames(s.times)
    d: dict[str, Any] = {"topic": topic, "type": _short(msgtype), **{k: fr[k] for k in ("count", "rate_hz")},
                         "encodings": [], "width": None, "height": None}
    facts = []
    for item in (s.first, s.last):
        if item is not None:
            facts.append(_msg_facts(r.deserialize(item[1], item[0].msgtype), item[0].msgtype))
    if facts:
        d["encodings"] = sorted({f["encoding"] for f in facts}, key=[f["encoding"] for f in facts].index)
        d["width"], d["height"] = facts[0]["width"], facts[0]["height"]
        extra = ("step", "channels", "bit_depth", "bigendian") if msgtype == bags.IMAGE_MSGTYPE else ("codec",)
        d.update({k: facts[0][k] for k in extra})
        if len({(f["width"], f["height"]) for f in facts}) > 1:
            d["size_changes"] = True
    decodable, reason = None, "no messages"
    if s.first is not None:
        c, raw = s.first
        try:
            bags.decode_image(r.deserialize(raw, c.msgtype), c.msgtype, f"{where}:{topic} frame 0", max_pixels)
            decodable, reason = True, None
        except BagError as exc:
            decodable, reason = False, exc.what
    d["decodable"] = decodable
    d["decode_error"] = reason
    d["default"] = topic == default
    n = fr["count"]
    d["frames"] = {
        "first_stamp_ns": fr["first_stamp_ns"], "last_stamp_ns": fr["last_stamp_ns"],
        "index_range": [0, n - 1] if n else None,
        "time_range_s": [0.0, fr["span_s"]] if n else None,
    }
    d["camera_info"] = bags.camera_info_topic(r, topic)
    size = (d["width"], d["height"]) if d["width"] and d["height"] else None
    cam, notes = bags.read_camera_info(r, topic, size, where)
    d["calibration"] = None if cam is None else cam.source
    d["notes"] = list(notes)
    if n == 1:
        d["notes"].append("one frame only: a plan needs an initial and a goal frame")
    return d


def _info_topic(r: Any, topic: str, s: _Scan, image_topics: list[str]) -> dict[str, Any]:
    fr = _frames(s.times)
    d: dict[str, Any] = {"topic": topic, "count": fr["count"], "rate_hz": fr["rate_hz"], "calibrated": None,
                         "distortion_model": None, "width": None, "height": None, "K": None, "D": None,
                         "image_topics": image_topics}
    if s.first is None:
        return d
    c, raw = s.first
    msg = r.deserialize(raw, c.msgtype)
    get = lambda n: np.asarray(getattr(msg, n) if hasattr(msg, n) else getattr(msg, n.upper()), np.float64)  # noqa: E731
    K, D = get("k").ravel(), get("d").ravel()
    d.update(calibrated=bool(K.size == 9 and K[0] != 0 and np.all(np.isfinite(K))),
             distortion_model=str(getattr(msg, "distortion_model", "") or ""), width=int(msg.width),
             height=int(msg.height), K=[float(v) for v in K], D=[float(v) for v in D])
    return d


# ---------------------------------------------------------------------------------------------
# text


def _stamp(ns: "int | None") -> str:
    import datetime

    if ns is None:
        return "-"
    dt = datetime.datetime.fromtimestamp(ns // 10**9, datetime.timezone.utc)
    return f"{ns // 10**9}.{ns % 10**9:09d} ({dt:%Y-%m-%d %H:%M:%S} UTC)"


def _bytes(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} B" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024  # type: ignore[assignment]
    return f"{n} B"  # pragma: no cover


def _size(w: Any, h: Any) -> str:
    return f"{w}x{h}" if w and h else "size ?"


def format_text(d: dict[str, Any]) -> str:
    """The human listing of one :func:`describe` dict (lines end with ``\\n``)."""
    kind = d["kind"]
    lines = [f"path:       {d['path']}"]
    if kind == "image":
        lines += [f"kind:       image ({d['format']}, {_bytes(d['size_bytes'])})",
                  f"size:       {d['width']}x{d['height']}, {d['channels']} channel{'s' if d['channels'] > 1 else ''}, "
                  f"{d['bit_depth']} bit ({d['dtype']})"]
    elif kind == "plan":
        lines += _plan_lines(d)
    elif kind == "geometry":
        lines += _geometry_lines(d)
    elif kind == "camera":
        lines += ["kind:       camera file",
                  f"K:          fx {d['fx']:g}  fy {d['fy']:g}  cx {d['cx']:g}  cy {d['cy']:g}",
                  f"distortion: {d['distortion_model']}" + (f" {d['D']}" if d["D"] else ""),
                  f"image size: {_size(d['width'], d['height']) if d['width'] else 'not given'}"]
    else:
        lines += [f"kind:       bag ({d['storage']}, {_bytes(d['size_bytes'])})",
                  f"duration:   {'-' if d['duration_s'] is None else format(d['duration_s'], '.3f') + ' s'}",
                  f"start:      {_stamp(d['start_ns'])}",
                  f"end:        {_stamp(d['end_ns'])}",
                  f"messages:   {d['messages']}"]
        pick = d["default_topic"] or d["default_topic_note"]
        if d["default_topic"] and d["default_topic_note"]:
            pick += f" (plan will refuse it: {d['default_topic_note']})"
        lines.append(f"plan picks: {pick}")
        lines.append("image topics:" + ("" if d["image_topics"] else " none"))
        for t in d["image_topics"]:
            rate = "-" if t["rate_hz"] is None else f"{t['rate_hz']:.2f} Hz"
            enc = ", ".join(t["encodings"]) or "-"
            ok = "decodable" if t["decodable"] else f"NOT decodable ({t['decode_error']})"
            mark = "  (default)" if t["default"] else ""
            lines.append(f"  {t['topic']}  {t['type']}  {t['count']} msgs  {rate}  {enc}  "
                         f"{_size(t['width'], t['height'])}  {ok}{mark}")
            f = t["frames"]
            if f["index_range"] is not None:
                n = t["count"]
                lines.append(f"    frames: --initial-index/--goal-index 0..{n - 1} (or -{n}..-1); "
                             f"--initial-time/--goal-time 0..{f['time_range_s'][1]:.3f} s "
                             f"(or stamps {f['first_stamp_ns'] / 1e9:.3f}..{f['last_stamp_ns'] / 1e9:.3f})")
            cal = t["calibration"] or "none (the estimation self-calibrates)"
            lines.append(f"    camera_info: {t['camera_info'] or '-'}; calibration: {cal}")
            lines += [f"    note: {n}" for n in t["notes"]]
        lines.append("camera_info topics:" + ("" if d["camera_info_topics"] else " none"))
        for c in d["camera_info_topics"]:
            if c["calibrated"] is None:
                state = "no messages"
            elif c["calibrated"]:
                K = c["K"]
                state = (f"calibrated, {c['distortion_model'] or 'no distortion model'}, {_size(c['width'], c['height'])}, "
                         f"fx {K[0]:g} fy {K[4]:g} cx {K[2]:g} cy {K[5]:g}")
            else:
                state = f"uncalibrated (K[0] = 0), {_size(c['width'], c['height'])}"
            pairs = ", ".join(c["image_topics"]) or "no image topic"
            lines.append(f"  {c['topic']}  {c['count']} msgs  {state}  -> {pairs}")
        lines.append("other topics:" + ("" if d["other_topics"] else " none"))
        lines += [f"  {o['topic']}  {o['type']}  {o['count']} msgs" for o in d["other_topics"]]
    return "\n".join(lines) + "\n"
