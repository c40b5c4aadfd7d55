"""Writing ROS bags with rosbags (no ROS installation): sample bags and plans.

Two jobs:

* :class:`BagWriter` writes images (``sensor_msgs/Image`` in any supported
  encoding, ``sensor_msgs/CompressedImage``) and ``sensor_msgs/CameraInfo`` into
  a ROS1 ``.bag``, a ROS2 sqlite3 bag or a ROS2 mcap bag.  ``datasets/`` and the
  tests use it to make the project's own sample bags.
* :func:`write_plan_bag` / :func:`copy_bag_with_plan` put a plan in a bag so a
  ROS controller can replay it: a new bag holding only the plan, or a copy of
  the input bag (same format, every message byte-identical) with the plan added.
  Each plan is written twice: as the standard ``trajectory_msgs/msg/JointTrajectory``
  on ``/ibvsplan/trajectory`` (stock ROS 1/2 tools read and replay it, no extra
  package) and as the custom ``ImagePointPlan`` below.

JointTrajectory layout: joint names ``<id>/u``, ``<id>/v``, ``<id>/Z`` for each point
(input order), one ``JointTrajectoryPoint`` per plan sample with ``positions``
(px, px, depth up to zeta), ``velocities`` and ``accelerations`` (exact derivatives
along the plan's clock, of the written pixels) and ``time_from_start`` = t (s) with a
duration, else tau read as seconds (a 1 s traversal, uniform in tau: give
``--duration`` for a real time law); ``effort`` is empty.

Plan message type: ``ibvsplan_msgs/msg/ImagePointPlan`` (definition in
:data:`PLAN_MSG`, embedded in the bag by rosbags, so readers need no
registration; ROS1 gets its md5sum, ROS2 its RIHS01 hash).  The ROS package
``ros/ibvsplan_msgs`` in the repository holds the same definition (a test
checks that they agree) for ROS nodes that want the type compiled.  One message holds
the whole plan; flat arrays are row-major ``[sample][point]``.  It is written
on ``/ibvsplan/plan`` by default, stamped with the goal frame's bag time when
known.  :func:`read_plan_bag` reads it back into numpy arrays.

rosbags cannot append to a bag and refuses an existing output path, so every
output is written to a temporary sibling and renamed into place (atomic, like
:mod:`ibvsplan.io.atomic`).  Cross-family copies (ROS1 -> ROS2) are refused:
use ``rosbags-convert`` first.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, TypeVar

import numpy as np

from ..errors import BagError, InputError

if TYPE_CHECKING:  # pragma: no cover
    from ..types import Plan

_T = TypeVar("_T")

__all__ = [
    "BAG_KINDS",
    "PLAN_MSGTYPE",
    "PLAN_MSG",
    "PLAN_TOPIC",
    "TRAJECTORY_MSGTYPE",
    "TRAJECTORY_TOPIC",
    "BagWriter",
    "bag_kind",
    "make_typestore",
    "write_plan_bag",
    "copy_bag_with_plan",
    "read_plan_bag",
    "read_trajectory_bag",
    "not_written_by_ibvsplan",
    "trajectory_msg",
    "joint_names",
]

BAG_KINDS = ("ros1", "sqlite3", "mcap")
PLAN_MSGTYPE = "ibvsplan_msgs/msg/ImagePointPlan"
PLAN_TOPIC = "/ibvsplan/plan"
TRAJECTORY_MSGTYPE = "trajectory_msgs/msg/JointTrajectory"
TRAJECTORY_TOPIC = "/ibvsplan/trajectory"

PLAN_MSG = """\
# A planned image-point path for image-based visual servoing (ibvsplan).
# One message holds the whole plan: T samples of tau, m points.
# Flat arrays u, v, z_rel have T*m entries, row-major: index = k*m + i (sample k, point i).
# Pixels follow OpenCV: (0, 0) is the centre of the top-left pixel, u right, v down.
std_msgs/Header header
string algorithm
string[] point_ids
uint32 num_samples
uint32 num_points
float64[] tau
float64[] time_from_start
float64[] u
float64[] v
float64[] z_rel
uint32 image_width
uint32 image_height
float64[4] fov
bool visible
float64 min_clearance_px
float64 endpoint_residual_px
string[] warnings
"""
# Field notes: tau in [0, 1]; time_from_start in seconds (empty when the plan has no
# duration); z_rel = depth up to the geometry's unknown scale zeta; fov = u_min, u_max,
# v_min, v_max (px) the plan was constrained to (after margins).


def bag_kind(path: "str | os.PathLike[str]") -> str:
    """``ros1`` for ``*.bag``, ``mcap`` for an mcap file or folder, else ``sqlite3``."""
    p = Path(path)
    if p.suffix == ".bag":
        return "ros1"
    if p.suffix == ".mcap" or (p.is_dir() and any(p.glob("*.mcap"))):
        return "mcap"
    return "sqlite3"


def make_typestore(ros1: bool):
    """Default typestore (Noetic for ROS1, Humble for ROS2) with the plan type registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg(PLAN_MSG, PLAN_MSGTYPE))
    return ts


def _open_writer(path: Path, kind: str):
    if kind == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        return Writer1(path)
    from rosbags.rosbag2 import StoragePlugin, Writer as Writer2

    return Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3)


@contextlib.contextmanager
def _atomic_bag_path(dst: Path, kind: str, overwrite: bool) -> Iterator[Path]:
    """Yield a temporary path beside ``dst``; rename it to ``dst`` on success.  What the bag libraries raise
    while writing (a full disk, ``ulimit -f``: OSError, sqlite's "disk I/O error") is InputError (exit 3) on
    ``dst``; the temporary is removed."""
    dst = Path(dst)
    parent = dst.parent if str(dst.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output directory {str(parent)!r} does not exist", where=str(dst), hint="create it first")
    if dst.exists() and not overwrite:
        raise InputError("output bag exists already", where=str(dst), hint="remove it or choose another name")
    from .atomic import remove_stale_temps, temp_prefix

    remove_stale_temps(dst)  # leftovers of a writer killed with SIGKILL
    tmpdir = Path(tempfile.mkdtemp(prefix=temp_prefix(dst), suffix=".tmp", dir=parent))
    # ROS1 writes a file, ROS2 a folder named like the bag (its .db3/.mcap takes that name);
    # a ROS2 destination ending in .db3/.mcap is a lone storage file (no metadata.yaml).
    lone = kind != "ros1" and dst.suffix in (".db3", ".mcap")
    tmp = tmpdir / (dst.stem if lone else dst.name)
    try:
        yield tmp
        if lone:
            files = sorted(tmp.glob(f"*{dst.suffix}"))
            if len(files) != 1:
                raise BagError(f"expected one {dst.suffix} file in the written bag, found {len(files)}", where=str(dst))
            tmp = files[0]
        if dst.exists():
            if dst.is_dir() and not dst.is_symlink():
                shutil.rmtree(dst)
            else:
                dst.unlink()
        os.replace(tmp, dst)
    except Exception as exc:  # noqa: BLE001 - re-raised unless it is a write failure of the bag libraries
        err = _write_error(exc, dst)
        if err is None:
            raise
        raise err from None
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def _write_error(exc: BaseException, dst: Path) -> "InputError | None":
    """The InputError for a failed write of bag ``dst`` (OSError, or an error of rosbags / sqlite3), else None."""
    from ..errors import IbvsplanError, is_out_of_memory

    if isinstance(exc, IbvsplanError) or is_out_of_memory(exc):
        return None
    if isinstance(exc, OSError):
        why = exc.strerror or str(exc)
    elif exc.__class__.__module__.split(".")[0] in ("rosbags", "sqlite3", "apsw"):
        why = " ".join(str(exc).split())[:160] or exc.__class__.__name__
    else:
        return None
    return InputError(f"cannot write the bag ({why})", where=str(dst),
                      hint="check the free space, the file size limit (ulimit -f) and the permissions")


class BagWriter:
    """Write images, compressed images, camera infos and plans into a new bag.

    >>> with BagWriter("out.bag") as w:                      # doctest: +SKIP
    ...     w.image("/cam/image_raw", t_ns, gray, "mono8")
    ...     w.camera_info("/cam/camera_info", t_ns, K, (640, 480))

    ``kind`` is ``ros1``, ``sqlite3`` or ``mcap`` (default from the path:
    ``*.bag`` -> ros1, ``*.mcap`` -> mcap, else sqlite3).  The bag appears at
    ``path`` only when the ``with`` block succeeds.
    """

    def __init__(self, path: "str | os.PathLike[str]", kind: str | None = None, *, overwrite: bool = False):
        self.path = Path(path)
        self.kind = kind or bag_kind(self.path)
        if self.kind not in BAG_KINDS:
            raise InputError(f"unknown bag kind {self.kind!r}", hint=f"use one of {', '.join(BAG_KINDS)}")
        self.ros1 = self.kind == "ros1"
        self.ts = make_typestore(self.ros1)
        self.overwrite = overwrite
        self._conns: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._ctx: Any = None
        self._writer: Any = None

    # -- context ---------------------------------------------------------------------------
    def __enter__(self) -> "BagWriter":
        self._ctx = _atomic_bag_path(self.path, self.kind, self.overwrite)
        tmp = self._ctx.__enter__()
        try:
            self._writer = _open_writer(tmp, self.kind)
            self._writer.open()
        except BaseException as exc:  # the temporary goes; a write failure becomes InputError on the bag
            self._ctx.__exit__(type(exc), exc, exc.__traceback__)
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self._writer.close()  # rosbags writes its index (ROS1), summary (mcap) or commits (sqlite3) here
        except BaseException as close_exc:
            if exc is None:  # a bag that could not be closed is not renamed into place
                exc_type, exc, tb = type(close_exc), close_exc, close_exc.__traceback__
                self._ctx.__exit__(exc_type, exc, tb)
                raise
        self._ctx.__exit__(exc_type, exc, tb)

    # -- low level -------------------------------------------------------------------------
    def connection(self, topic: str, msgtype: str, **kw: Any):
        """The writer connection for ``topic`` (created on first use)."""
        if topic not in self._conns:
            if "msgdef" not in kw:
                kw["typestore"] = self.ts
            self._conns[topic] = self._writer.add_connection(topic, msgtype, **kw)
        return self._conns[topic]

    def write_raw(self, conn: Any, t_ns: int, raw: "bytes | memoryview | np.ndarray") -> None:
        self._writer.write(conn, int(t_ns), raw)

    def serialize(self, msg: Any) -> Any:
        if self.ros1:
            return self.ts.serialize_ros1(msg, msg.__msgtype__)
        return self.ts.serialize_cdr(msg, msg.__msgtype__)

    def write_msg(self, topic: str, t_ns: int, msg: Any) -> None:
        self.write_raw(self.connection(topic, msg.__msgtype__), t_ns, self.serialize(msg))

    def header(self, topic: str, t_ns: int, frame_id: str = "camera"):
        T = self.ts.types
        st = T["builtin_interfaces/msg/Time"](sec=int(t_ns) // 10**9, nanosec=int(t_ns) % 10**9)
        if self.ros1:  # the ROS1 Header has seq, the ROS2 one does not
            seq = self._seq.get(topic, 0)
            self._seq[topic] = seq + 1
            return T["std_msgs/msg/Header"](seq=seq, stamp=st, frame_id=frame_id)
        return T["std_msgs/msg/Header"](stamp=st, frame_id=frame_id)

    # -- messages --------------------------------------------------------------------------
    def image(
        self,
        topic: str,
        t_ns: int,
        arr: np.ndarray,
        encoding: str,
        *,
        bigendian: bool = False,
        pad: int = 0,
        frame_id: str = "camera",
    ) -> None:
        """``sensor_msgs/Image``; ``arr`` is already in ``encoding``'s channel order and dtype.

        ``pad`` adds that many bytes at the end of every row (``step`` > width * bytes per pixel);
        ``bigendian`` stores multi-byte pixels big-endian (``is_bigendian = 1``).
        """
        a = np.ascontiguousarray(arr)
        if bigendian:
            a = a.astype(a.dtype.newbyteorder(">"))
        h, w = a.shape[:2]
        rows = a.reshape(h, -1).view(np.uint8)
        if pad:
            rows = np.hstack([rows, np.zeros((h, pad), np.uint8)])
        msg = self.ts.types["sensor_msgs/msg/Image"](
            header=self.header(topic, t_ns, frame_id),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=int(bigendian),
            step=rows.shape[1],
            data=np.ascontiguousarray(rows).ravel(),
        )
        self.write_msg(topic, t_ns, msg)

    def compressed(self, topic: str, t_ns: int, data: "bytes | np.ndarray", fmt: str, *, frame_id: str = "camera") -> None:
        """``sensor_msgs/CompressedImage`` with the given bytes and ``format`` string."""
        buf = np.frombuffer(bytes(data), np.uint8) if not isinstance(data, np.ndarray) else data.astype(np.uint8).ravel()
        msg = self.ts.types["sensor_msgs/msg/CompressedImage"](
            header=self.header(topic, t_ns, frame_id), format=fmt, data=np.ascontiguousarray(buf)
        )
        self.write_msg(topic, t_ns, msg)

    def camera_info(
        self,
        topic: str,
        t_ns: int,
        K: "np.ndarray | None",
        image_size: tuple[int, int],
        D: "np.ndarray | None" = None,
        *,
        distortion_model: str = "plumb_bob",
        frame_id: str = "camera",
    ) -> None:
        """``sensor_msgs/CameraInfo`` (ROS1 fields K/D/R/P, ROS2 k/d/r/p); ``K=None`` = uncalibrated (zeros)."""
        T = self.ts.types
        Km = np.zeros((3, 3)) if K is None else np.asarray(K, np.float64)
        roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        arr = {
            "D": np.asarray(np.zeros(5) if D is None else D, np.float64).ravel(),
            "K": Km.ravel().copy(),
            "R": np.eye(3).ravel(),
            "P": np.hstack([Km, np.zeros((3, 1))]).ravel(),
        }
        if not self.ros1:
            arr = {k.lower(): v for k, v in arr.items()}
        w, h = (int(v) for v in image_size)
        msg = T["sensor_msgs/msg/CameraInfo"](
            header=self.header(topic, t_ns, frame_id), height=h, width=w, distortion_model=distortion_model,
            binning_x=0, binning_y=0, roi=roi, **arr,
        )
        self.write_msg(topic, t_ns, msg)

    def plan(self, topic: str, t_ns: int, plan: "Plan", *, frame_id: str = "camera") -> None:
        """The whole plan as one ``ibvsplan_msgs/msg/ImagePointPlan`` message."""
        self.write_msg(topic, t_ns, plan_msg(self.ts, self.header(topic, t_ns, frame_id), plan))

    def trajectory(self, topic: str, t_ns: int, plan: "Plan", *, frame_id: str = "camera") -> None:
        """The whole plan as one standard ``trajectory_msgs/msg/JointTrajectory`` message (module doc)."""
        self.write_msg(topic, t_ns, trajectory_msg(self.ts, self.header(topic, t_ns, frame_id), plan))


def joint_names(plan: "Plan") -> list[str]:
    """``<id>/u``, ``<id>/v``, ``<id>/Z`` for every point, in input order."""
    return [f"{i}/{c}" for i in plan.ids for c in ("u", "v", "Z")]


def _duration(ts: Any, seconds: float) -> Any:
    ns = int(round(float(seconds) * 1e9))
    return ts.types["builtin_interfaces/msg/Duration"](sec=ns // 10**9, nanosec=ns % 10**9)


def trajectory_msg(ts: Any, header: Any, plan: "Plan") -> Any:
    """Build the JointTrajectory message for ``plan`` (module doc)."""
    T, m = plan.T, plan.m

    def joints(p: "np.ndarray | None", Z: "np.ndarray | None") -> np.ndarray | None:
        if p is None or Z is None:
            return None
        a = np.empty((T, m, 3))
        a[..., :2] = p
        a[..., 2] = Z
        return a.reshape(T, 3 * m)

    pos = joints(plan.p_px, plan.Z_rel)
    vel = joints(plan.p_dot_px, plan.Z_dot_rel)
    acc = joints(plan.p_ddot_px, plan.Z_ddot_rel)
    clock = plan.t_s if plan.t_s is not None else plan.tau
    Point = ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    empty = np.zeros(0)
    points = [
        Point(positions=np.ascontiguousarray(pos[k]),
              velocities=empty if vel is None else np.ascontiguousarray(vel[k]),
              accelerations=empty if acc is None else np.ascontiguousarray(acc[k]),
              effort=empty, time_from_start=_duration(ts, clock[k] - clock[0]))
        for k in range(T)
    ]
    return ts.types[TRAJECTORY_MSGTYPE](header=header, joint_names=joint_names(plan), points=points)


def plan_msg(ts: Any, header: Any, plan: "Plan") -> Any:
    """Build the ImagePointPlan message for ``plan``."""
    T, m = plan.T, plan.m
    f64 = lambda a: np.ascontiguousarray(np.asarray(a, np.float64).ravel())  # noqa: E731
    return ts.types[PLAN_MSGTYPE](
        header=header,
        algorithm=str(plan.algorithm),
        point_ids=[str(i) for i in plan.ids],
        num_samples=T,
        num_points=m,
        tau=f64(plan.tau),
        time_from_start=f64(plan.t_s if plan.t_s is not None else np.zeros(0)),
        u=f64(plan.p_px[..., 0]),
        v=f64(plan.p_px[..., 1]),
        z_rel=f64(plan.Z_rel),
        image_width=int(plan.image_size[0]),
        image_height=int(plan.image_size[1]),
        fov=f64(plan.fov.as_tuple()),
        visible=bool(plan.visible),
        min_clearance_px=float(plan.min_clearance_px),
        endpoint_residual_px=float(plan.endpoint_residual_px),
        warnings=[str(w) for w in plan.warnings],
    )


def write_plan_bag(
    plan: "Plan",
    out: "str | os.PathLike[str]",
    *,
    kind: str | None = None,
    topic: str = PLAN_TOPIC,
    stamp_ns: int | None = None,
    overwrite: bool = False,
    trajectory_topic: str | None = TRAJECTORY_TOPIC,
) -> Path:
    """A new bag holding only ``plan``: ImagePointPlan on ``topic`` and JointTrajectory on ``trajectory_topic``
    (None: none) (kind from the suffix unless given)."""
    t = int(stamp_ns) if stamp_ns is not None else 0
    with BagWriter(out, kind, overwrite=overwrite) as w:
        if trajectory_topic:
            w.trajectory(trajectory_topic, t, plan)
        w.plan(topic, t, plan)
    return Path(out)


def copy_bag_with_plan(
    src: "str | os.PathLike[str]",
    dst: "str | os.PathLike[str]",
    plan: "Plan",
    *,
    topic: str = PLAN_TOPIC,
    stamp_ns: int | None = None,
    overwrite: bool = False,
    trajectory_topic: str | None = TRAJECTORY_TOPIC,
) -> Path:
    """A copy of bag ``src`` (same format, raw bytes copied) plus ``plan`` on ``topic`` (ImagePointPlan) and
    ``trajectory_topic`` (JointTrajectory; None: none).

    The plan messages are stamped ``stamp_ns`` (default: the bag's last message time).
    """
    from .bags import open_bag

    src_kind = bag_kind(src)
    suffix = Path(dst).suffix
    dst_kind = {".bag": "ros1", ".mcap": "mcap", ".db3": "sqlite3"}.get(suffix, "ros1" if src_kind == "ros1" and not suffix else src_kind)
    if suffix not in (".bag", ".mcap", ".db3") and src_kind == "ros1":
        dst_kind = "sqlite3"  # a folder name: a ROS2 bag
    if (src_kind == "ros1") != (dst_kind == "ros1"):
        raise BagError(
            f"cannot copy a {src_kind} bag into a {dst_kind} bag",
            where=str(dst),
            hint="name the output like the input (.bag for ROS1, a folder for ROS2), or convert with rosbags-convert first",
        )
    with open_bag(src) as r:
        for tp in (topic, trajectory_topic):
            if tp and any(c.topic == tp for c in r.connections):
                raise BagError(f"the input bag already has a topic {tp}", where=str(src), hint="choose another plan topic")
        last = r.end_time - 1 if r.message_count else 0
        with BagWriter(dst, dst_kind, overwrite=overwrite) as w:
            new = {}
            for c in r.connections:
                if w.ros1:
                    kw = dict(msgdef=c.msgdef.data, md5sum=c.digest)
                    ext = getattr(c, "ext", None)
                    if ext is not None and getattr(ext, "callerid", None):
                        kw["callerid"] = ext.callerid
                    if ext is not None and getattr(ext, "latching", None) is not None:
                        kw["latching"] = ext.latching
                    new[c.id] = w._writer.add_connection(c.topic, c.msgtype, **kw)
                else:
                    ext = c.ext
                    kw = dict(serialization_format=ext.serialization_format, offered_qos_profiles=ext.offered_qos_profiles)
                    if c.msgdef.data:
                        kw.update(msgdef=c.msgdef.data, rihs01=c.digest)
                    else:
                        kw.update(typestore=w.ts)
                    new[c.id] = w._writer.add_connection(c.topic, c.msgtype, **kw)
            for c, t, raw in r.messages():
                w.write_raw(new[c.id], t, raw)
            t_plan = int(stamp_ns) if stamp_ns is not None else last
            if trajectory_topic:
                w.trajectory(trajectory_topic, t_plan, plan)
            w.plan(topic, t_plan, plan)
    return Path(dst)


def not_written_by_ibvsplan(path: "str | os.PathLike[str]") -> str | None:
    """Why the existing ``path`` is not a bag that ibvsplan wrote (which a new plan bag may replace), or None.

    The rule: a bag written by ibvsplan holds a connection of type :data:`PLAN_MSGTYPE` (only ibvsplan writes
    that type: the plan bags of ``plan --write-bag`` and the copies of ``batch --write-bag`` have it); a ROS2
    bag folder is judged by its ``metadata.yaml`` and must hold nothing but that file and the storage files it
    lists (a folder with anything else in it is never removed); a bag file (``.bag``, ``.db3``, ``.mcap``) by
    the connections a bag reader finds in it.
    """
    p = Path(path)
    if p.is_symlink():
        return "it is a symbolic link"
    if p.is_dir():
        return _folder_problem(p)
    if not p.is_file():
        return "it is not a regular file or a folder"
    from ..errors import IbvsplanError
    from .bags import open_bag

    try:
        with open_bag(p) as r:
            types = {c.msgtype for c in r.connections}
    except IbvsplanError as exc:
        return f"it cannot be read as a bag: {exc.what}"
    return None if PLAN_MSGTYPE in types else f"it has no {PLAN_MSGTYPE} topic"


def _folder_problem(p: Path) -> str | None:
    """:func:`not_written_by_ibvsplan` for a folder."""
    from ..errors import IbvsplanError
    from .yamlio import parse_yaml, read_text_file

    meta = p / "metadata.yaml"
    if not meta.is_file():
        return "a folder without metadata.yaml"
    try:
        info = parse_yaml(read_text_file(meta, "bag metadata"), str(meta), "bag metadata", allow_aliases=False)
        info = info["rosbag2_bagfile_information"]
        files = {str(f) for f in info.get("relative_file_paths") or ()}
        types = {t["topic_metadata"]["type"] for t in info.get("topics_with_message_count") or ()}
    except (IbvsplanError, KeyError, TypeError) as exc:
        return f"its metadata.yaml is not a ROS2 bag's ({exc.__class__.__name__})"
    if PLAN_MSGTYPE not in types:
        return f"it has no {PLAN_MSGTYPE} topic"
    others = sorted(c.name for c in p.iterdir() if c.name != "metadata.yaml" and (c.name not in files or not c.is_file()))
    if others:
        return "it holds other files: " + ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
    return None


def read_plan_bag(path: "str | os.PathLike[str]", topic: str = PLAN_TOPIC) -> dict[str, Any]:
    """Read the first ImagePointPlan on ``topic`` back: ``tau (T,)``, ``p_px (T, m, 2)``, ``Z_rel (T, m)``, ...

    Returns a dict with keys ``algorithm, ids, tau, t_s (or None), p_px, Z_rel, image_size,
    fov, visible, min_clearance_px, endpoint_residual_px, warnings, stamp_ns``.
    """

    def convert(m: Any, msgtype: str, t: int) -> dict[str, Any]:
        T, n = int(m.num_samples), int(m.num_points)
        p = np.stack([np.asarray(m.u, float).reshape(T, n), np.asarray(m.v, float).reshape(T, n)], axis=-1)
        return {
            "algorithm": m.algorithm,
            "ids": tuple(m.point_ids),
            "tau": np.asarray(m.tau, float),
            "t_s": np.asarray(m.time_from_start, float) if len(m.time_from_start) else None,
            "p_px": p,
            "Z_rel": np.asarray(m.z_rel, float).reshape(T, n),
            "image_size": (int(m.image_width), int(m.image_height)),
            "fov": tuple(float(x) for x in m.fov),
            "visible": bool(m.visible),
            "min_clearance_px": float(m.min_clearance_px),
            "endpoint_residual_px": float(m.endpoint_residual_px),
            "warnings": tuple(m.warnings),
            "stamp_ns": t,
        }

    return _read_first(path, topic, "plan", convert)


def read_trajectory_bag(path: "str | os.PathLike[str]", topic: str = TRAJECTORY_TOPIC) -> dict[str, Any]:
    """Read the first JointTrajectory on ``topic`` back: ``joint_names``, ``t`` (T,) time_from_start in s,
    ``positions`` / ``velocities`` / ``accelerations`` (T, J) (None when empty), ``stamp_ns``, ``msgtype``."""

    def convert(msg: Any, msgtype: str, t: int) -> dict[str, Any]:
        def stack(name: str) -> np.ndarray | None:
            rows = [np.asarray(getattr(pt, name), float) for pt in msg.points]
            return np.stack(rows) if rows and all(x.size for x in rows) else None

        return {
            "msgtype": msgtype,
            "joint_names": list(msg.joint_names),
            "t": np.array([pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec for pt in msg.points]),
            "positions": stack("positions"),
            "velocities": stack("velocities"),
            "accelerations": stack("accelerations"),
            "stamp_ns": t,
        }

    return _read_first(path, topic, "trajectory", convert)


def _read_first(path: "str | os.PathLike[str]", topic: str, what: str, convert: Callable[[Any, str, int], _T]) -> _T:
    """``convert(message, msgtype, stamp_ns)`` of the first message on ``topic`` (inside the open bag); BagError
    naming ``what`` when the topic is missing or has no message."""
    from .bags import open_bag

    with open_bag(path) as r:
        conns = [c for c in r.connections if c.topic == topic]
        if not conns:
            raise BagError(f"no {what} topic {topic} in the bag", where=str(path))
        for c, t, raw in r.messages(connections=conns):
            return convert(r.deserialize(raw, c.msgtype), c.msgtype, int(t))
    raise BagError(f"{what} topic {topic} has no messages", where=str(path))
