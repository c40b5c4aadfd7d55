"""Camera intrinsics from views of a target (``ibvsplan calibrate``): gray images in, K and distortion out.

Target: a chessboard (any size, found as ``--features auto`` does: ``chessboard_size``; or ``chessboard:COLSxROWS``)
or a ChArUco board (layout inferred from the markers of every view, or ``charuco:COLSxROWS:DICT``).  Markers alone
do not calibrate (their placement on the sheet is unknown).  With ``auto`` the target is the one most views show:
the chessboard size found most often, or a ChArUco board when the markers of one dictionary fit a layout.

Calibration: ``cv2.calibrateCameraExtended`` on the target's corners (object points in squares: a square size
``square_m`` would scale the board's poses, not K, so it is recorded and not used), model ``plumb_bob`` with k1, k2 (p1 = p2 = k3 = 0:
with a few views the tangential terms trade against the principal point, 20 px on the ViSP 2022 set, and k3
over-fits) or ``rational_polynomial`` (k1..k6, p1, p2 free).  Views whose own reprojection rms exceeds
``DROP_FACTOR`` x the median (and ``DROP_MIN_PX``) are dropped once and the calibration is redone.  Refused
(EstimationError, exit 5) with fewer than ``MIN_VIEWS`` usable views, an rms above ``MAX_RMS_PX``, or a focal the
views do not determine (standard deviation above ``MAX_FOCAL_STD`` of f: views that barely tilt the board); the
message lists the views dropped and why.
"""

from __future__ import annotations

import shlex
from collections import Counter
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import EstimationError, InputError

__all__ = ["ViewOutcome", "IntrinsicCalibration", "calibrate_views", "calibrate_hint", "with_calibrate_hint",
           "check_calibration_target",
           "MIN_VIEWS", "MAX_RMS_PX",
           "MAX_FOCAL_STD", "DISTORTION_MODELS"]

MIN_VIEWS = 4
MAX_RMS_PX = 1.0
MAX_FOCAL_STD = 0.03
DROP_FACTOR = 3.0
DROP_MIN_PX = 0.5
#: a ChArUco view needs this many corners (a pose of a plane: 4, and a few more for the distortion)
MIN_CHARUCO_CORNERS = 6
DISTORTION_MODELS = ("plumb_bob", "rational_polynomial")


@dataclass(frozen=True)
class ViewOutcome:
    """One input view: its ``name``, whether it was ``used``, ``reason`` (why not, or ""), ``corners`` found,
    ``rms_px`` (its reprojection rms in the final calibration, None if not used)."""

    name: str
    used: bool
    reason: str = ""
    corners: int = 0
    rms_px: float | None = None


@dataclass(frozen=True)
class IntrinsicCalibration:
    """``K`` (3, 3), ``dist`` (5,) plumb_bob or (8,) rational_polynomial (OpenCV order), ``image_size`` (w, h) px,
    ``model``, ``rms_px`` over the used views, ``focal_std_px`` (fx, fy standard deviations), ``target`` (spelling of
    the target used), ``square_m`` (None: squares as the unit), ``views`` (every input view's outcome)."""

    K: np.ndarray
    dist: np.ndarray
    image_size: tuple[int, int]
    model: str
    rms_px: float
    focal_std_px: tuple[float, float]
    target: str
    square_m: float | None = None
    views: tuple = field(default_factory=tuple)

    @property
    def used(self) -> list[ViewOutcome]:
        return [v for v in self.views if v.used]

    @property
    def dropped(self) -> list[ViewOutcome]:
        return [v for v in self.views if not v.used]


def calibrate_hint(inputs: Sequence[str] | None = None, topic: str | None = None) -> str:
    """The hint of a refusal for want of K: the ``ibvsplan calibrate`` command for the user's ``inputs`` (two images:
    more views of the target are needed; one bag: its frames), then ``--camera``."""
    out = "camera.yaml"
    if not inputs:
        cmd = f"ibvsplan calibrate VIEWS... -o {out}"
    elif len(inputs) == 1:
        cmd = f"ibvsplan calibrate {shlex.quote(str(inputs[0]))}" + (f" --topic {shlex.quote(topic)}" if topic else "") + f" -o {out}"
    else:
        cmd = "ibvsplan calibrate " + " ".join(shlex.quote(str(i)) for i in inputs) + f" MORE_VIEWS... -o {out}"
    return (f"calibrate the camera from {MIN_VIEWS} or more views of the target ({cmd}) and give --camera {out}; "
            "or --focal PX, or a calibration-free route (--probe PROBE; --infinity-roi X,Y,W,H)")


def with_calibrate_hint(exc: EstimationError, inputs: Sequence[str], topic: str | None = None) -> EstimationError:
    """``exc`` with its generic :func:`calibrate_hint` replaced by the one for the user's ``inputs`` (other errors
    unchanged)."""
    if exc.hint != calibrate_hint():
        return exc
    return EstimationError(exc.what, where=exc.where, hint=calibrate_hint(inputs, topic))


# ----------------------------------------------------------------------------------------- target detection
def check_calibration_target(spec: str) -> str:
    """Validate ``calibrate --features``: ``auto``, ``chessboard:COLSxROWS`` or ``charuco:COLSxROWS:DICT``
    (InputError otherwise; the CLI makes it a usage error)."""
    _target_kind(str(spec).strip())
    return str(spec).strip()


def _target_kind(spec: str):
    from .targets import parse_target

    if spec.lower() == "auto":
        return "auto", None
    kind, arg = parse_target(spec)
    if kind not in ("chessboard", "charuco"):
        raise InputError(f"{spec}: markers alone do not calibrate a camera (their placement on the sheet is unknown)",
                         hint="use a chessboard (--features chessboard:COLSxROWS or auto) or a ChArUco board "
                              "(--features charuco:COLSxROWS:DICT)")
    return kind, arg


def _chessboard_views(images, size) -> list:
    """Per image (name, img): (object points (n, 3), image points (n, 2)) or the reason it has none."""
    from .targets import detect_chessboard

    cols, rows = size
    k = np.arange(cols * rows)
    obj = np.stack([k % cols, k // cols, np.zeros(k.size)], axis=1).astype(np.float64)
    out = []
    for _, img in images:
        c = detect_chessboard(img, (cols, rows))
        out.append((obj, c) if c is not None else f"no complete {cols}x{rows} chessboard found")
    return out


def _charuco_views(images, layout) -> list:
    from .charuco import charuco_corners, corner_xyz
    from .targets import detect_markers

    out = []
    for _, img in images:
        q = charuco_corners(img, layout, detect_markers(img, layout.dict_id))
        if len(q) < MIN_CHARUCO_CORNERS:
            out.append(f"only {len(q)} ChArUco corners found (at least {MIN_CHARUCO_CORNERS})")
            continue
        ids = sorted(q)
        out.append((corner_xyz(layout, ids), np.array([q[i] for i in ids])))
    return out


def _auto_target(images) -> tuple[str, object]:
    """(spelling, detail) of the target most views show: a ChArUco board or a chessboard of the most common size."""
    import cv2

    from .charuco import infer_layout
    from .chessboard_size import chessboard_size
    from .target_search import AUTO_DICTIONARIES, detect_all_markers

    sizes = Counter(s for s in (chessboard_size(img) for _, img in images) if s is not None)
    markers = [detect_all_markers(img) for _, img in images]
    best_dict = max(range(len(AUTO_DICTIONARIES)), key=lambda d: sum(len(m[d]) >= 4 for m in markers))
    views = [m[best_dict] for m in markers if len(m[best_dict]) >= 4]
    if len(views) >= max(len(images) // 2, 1) and (not sizes or len(views) >= sizes.most_common(1)[0][1]):
        dict_id = getattr(cv2.aruco, AUTO_DICTIONARIES[best_dict][2])
        layout = _consistent_layout(dict_id, views, infer_layout)
        if layout is not None:
            from .target_search import _dictionary_size_name

            dname = _dictionary_size_name(AUTO_DICTIONARIES[best_dict][1], max(max(v) for v in views)).split(":", 1)[1]
            return f"charuco:{layout.cols}x{layout.rows}:{dname}", layout
    if sizes:
        (c, r), _ = sizes.most_common(1)[0]
        return f"chessboard:{c}x{r}", (c, r)
    raise EstimationError(f"no chessboard or ChArUco board found in any of the {len(images)} views",
                          hint="show the whole board in each view, or name it: --features chessboard:COLSxROWS "
                               "(inner corners) or charuco:COLSxROWS:DICT")


def _consistent_layout(dict_id, views, infer_layout):
    """A ChArUco layout that the markers of most views fit: inferred on the views with the most markers, checked
    on all (views that do not fit are dropped later, when their corners are read)."""
    order = sorted(range(len(views)), key=lambda i: -len(views[i]))
    for i in order[:3]:
        layout = infer_layout(dict_id, [views[i]])
        if layout is not None and infer_layout(dict_id, views, (layout.cols, layout.rows)) is not None:
            return infer_layout(dict_id, views, (layout.cols, layout.rows))
    return None


def _detect(images, spec: str):
    """(spelling of the target, per view (obj, img points) or a reason)."""
    kind, arg = _target_kind(spec)
    if kind == "auto":
        spec, arg = _auto_target(images)
        kind = spec.split(":", 1)[0]
    if kind == "chessboard":
        return spec, _chessboard_views(images, (arg[0], arg[1]))
    if not hasattr(arg, "ratio"):  # an explicit charuco:CxR:DICT: the layout's ratio and pattern from the markers
        from .charuco import infer_layout
        from .targets import detect_markers

        cols, rows, dict_id = arg
        views = [detect_markers(img, dict_id) for _, img in images]
        arg = infer_layout(dict_id, [v for v in views if len(v) >= 4], (cols, rows))
        if arg is None:
            raise EstimationError(f"the markers of no view fit a {cols}x{rows}-square ChArUco board ({spec})",
                                  hint="check the board size in squares and the dictionary")
    return spec, _charuco_views(images, arg)


# ----------------------------------------------------------------------------------------- calibration
def _run_calibration(obj, img, size, rational: bool):
    import cv2

    flags = cv2.CALIB_RATIONAL_MODEL if rational else cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    o = [np.ascontiguousarray(a, np.float32).reshape(-1, 1, 3) for a in obj]
    i = [np.ascontiguousarray(a, np.float32).reshape(-1, 1, 2) for a in img]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-9)
    rms, K, dist, _, _, std_in, _, per_view = cv2.calibrateCameraExtended(o, i, size, None, None, flags=flags, criteria=crit)
    nd = 8 if rational else 5
    return float(rms), np.asarray(K, np.float64), np.asarray(dist, np.float64).ravel()[:nd], \
        np.asarray(std_in, np.float64).ravel(), np.asarray(per_view, np.float64).ravel()


def _refuse(what: str, views: list[ViewOutcome]) -> EstimationError:
    dropped = [v for v in views if not v.used]
    why = "; ".join(f"{v.name}: {v.reason}" for v in dropped[:12]) + (f"; ... {len(dropped) - 12} more" if len(dropped) > 12 else "")
    return EstimationError(what + (f" (views dropped: {why})" if dropped else ""),
                           hint="give more views of the whole target, tilted in different directions (20-45 deg), "
                                "sharp and covering the image corners")


def calibrate_views(images: Sequence[tuple[str, np.ndarray]], target: str = "auto", square_m: float | None = None,
                    rational: bool = False) -> IntrinsicCalibration:
    """Calibrate from ``images`` [(name, gray uint8 (H, W))] of one camera (module doc).  ``target``: ``auto``,
    ``chessboard:COLSxROWS`` or ``charuco:COLSxROWS:DICT``; ``square_m``: the square side in metres (or None);
    ``rational``: the 8-coefficient model.  InputError for images of different sizes or a marker target;
    EstimationError for too few usable views, an rms above ``MAX_RMS_PX`` or an undetermined focal."""
    if not images:
        raise InputError("no views given", hint="give images, a folder of images, or a bag")
    h, w = images[0][1].shape[:2]
    for name, img in images:
        if img.shape[:2] != (h, w):
            raise InputError(f"view {name} is {img.shape[1]}x{img.shape[0]}, the first is {w}x{h}",
                             hint="calibrate views of one camera at one resolution")
    spec, found = _detect(images, str(target).strip())
    views = [ViewOutcome(n, False, f, 0) if isinstance(f, str) else ViewOutcome(n, True, "", int(len(f[1])))
             for (n, _), f in zip(images, found)]
    for attempt in range(2):
        use = [k for k, v in enumerate(views) if v.used]
        if len(use) < MIN_VIEWS:
            raise _refuse(f"only {len(use)} of {len(images)} views show the target {spec} usably (at least {MIN_VIEWS})", views)
        # in squares whatever ``square_m`` says: the square size scales the board's poses only, so K and the
        # distortion are the same (to the last digit, the same bytes in the file)
        rms, K, dist, std, per = _run_calibration([found[k][0] for k in use], [found[k][1] for k in use], (w, h), rational)
        views = [v if k not in use else ViewOutcome(v.name, True, "", v.corners, round(float(per[use.index(k)]), 4))
                 for k, v in enumerate(views)]
        if attempt == 1:
            break
        limit = max(DROP_MIN_PX, DROP_FACTOR * float(np.median(per)))
        bad = [k for k, e in zip(use, per) if e > limit]
        if not bad:
            break
        views = [ViewOutcome(v.name, False, f"reprojection rms {v.rms_px:.2f} px (over {limit:.2f} px: blur or a bad detection)",
                             v.corners) if k in bad else v for k, v in enumerate(views)]
    if rms > MAX_RMS_PX:
        raise _refuse(f"the calibration's reprojection rms is {rms:.2f} px over {len(use)} views (at most {MAX_RMS_PX:g} px)", views)
    fstd = (float(std[0]), float(std[1]))
    if max(fstd[0] / K[0, 0], fstd[1] / K[1, 1]) > MAX_FOCAL_STD:
        raise _refuse(f"the views do not determine the focal: f {K[0, 0]:.1f} +- {fstd[0]:.1f} px (more than "
                      f"{100 * MAX_FOCAL_STD:g} %): the board barely tilts between the views", views)
    return IntrinsicCalibration(K, dist, (w, h), DISTORTION_MODELS[1] if rational else DISTORTION_MODELS[0], round(rms, 4),
                                fstd, spec, square_m, tuple(views))
