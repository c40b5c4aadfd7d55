"""The estimation report: what was matched, which model and calibration were used, how well it fits."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

__all__ = ["EstimationReport", "BagFrames", "assemble_report"]


@dataclass(frozen=True)
class BagFrames:
    """Where the frames of an estimate came from when the input was a bag (``ibvsplan.io.bags.read_image_pair``):
    the image ``topic``, the bag (receive) times ``stamps_ns`` of the initial and goal frames (ns), and the probe
    frame's index and time when one was read (``--probe-index`` / ``--probe-time``)."""

    topic: str | None
    stamps_ns: tuple[int, ...] = ()
    probe_index: int | None = None
    probe_stamp_ns: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamps_ns", tuple(int(s) for s in self.stamps_ns))

    @property
    def goal_stamp_ns(self) -> int | None:
        """The goal frame's time (ns), or None (e.g. stamps unknown)."""
        return self.stamps_ns[1] if len(self.stamps_ns) > 1 else None

    def as_dict(self) -> dict[str, Any]:
        """The ``bag`` record of the report (and of the geometry file's ``estimation``)."""
        d: dict[str, Any] = {"topic": self.topic, "stamps_ns": list(self.stamps_ns)}
        if self.probe_index is not None:
            d.update(probe_index=int(self.probe_index), probe_stamp_ns=int(self.probe_stamp_ns))
        return d

    @classmethod
    def from_meta(cls, meta: "dict | None") -> "BagFrames | None":
        """The record back from a geometry's ``meta`` (a geometry file written by ``estimate`` from a bag), or None."""
        rec = ((meta or {}).get("estimation") or {}).get("bag")
        if not isinstance(rec, dict):
            return None
        return cls(rec.get("topic"), tuple(rec.get("stamps_ns") or ()), rec.get("probe_index"), rec.get("probe_stamp_ns"))


@dataclass
class EstimationReport:
    features: str = "sift"               # the --features spelling; auto: "auto -> what it found"
    keypoints: tuple[int, int] = (0, 0)
    matches: int = 0
    inliers: int = 0
    inliers_essential: int = 0
    inliers_homography: int = 0
    model: str = ""                      # essential | homography | rotation
    points: int = 0                      # points kept for planning
    residual_median_px: float = 0.0
    residual_max_px: float = 0.0         # over the kept points
    theta_deg: float = 0.0
    parallax_deg: float | None = None
    focal_px: float | None = 0.0         # None: no K (a calibration-free route without a calibration)
    focal_source: str = ""               # file:..., bag:..., option, self-calibration, coarse-guess, none
    principal_point: tuple[float, float] | None = (0.0, 0.0)
    distortion: bool = False
    pixels: str = "raw"                  # pixels of p0/p1 in the geometry: raw | undistorted
    output_pixels: str = "raw"           # pixels the plan is written in
    spread: float = 0.0                  # convex-hull area of the kept points / image area (initial image)
    homography_solutions: list = field(default_factory=list)
    homography_choice: int | None = None
    target: dict = field(default_factory=dict)  # target details (chessboard orientation rule, markers)
    self_calibration: str = ""           # outcome of the focal self-calibration attempt
    method: str = ""                     # calibrated | self-calibrated | coarse-guess (issue 9 routes: probe | infinity)
    route: str = "essential"             # the two-view route (ibvsplan.estimation.twoview.TWO_VIEW_ROUTES)
    depths: str = "observable"           # observable | unobservable (g = 0: the paths do not depend on them)
    motion: dict = field(default_factory=dict)       # motion segmentation: mode, decision, sets
    evidence: dict = field(default_factory=dict)     # verification numbers: inliers, ratio, spread, log10 NFA, support
    focal_check: dict = field(default_factory=dict)  # given vs observed focal (when observable)
    focal_sensitivity: dict = field(default_factory=dict)  # coarse guess: the model re-fitted across a focal range
    probe: dict = field(default_factory=dict)        # the probe route's checks (pure translation, coplanarity, G std)
    infinity: dict = field(default_factory=dict)     # the infinity route's far-homography fit and parallax
    warnings: list = field(default_factory=list)
    timings_s: dict = field(default_factory=dict)
    inputs: list = field(default_factory=list)
    bag: BagFrames | None = None         # the input was a bag: its topic and frame times
    probe_image: str | None = None       # the probe image file read (recorded under ``probe``)
    infinity_mask_file: str | None = None  # the far-region mask file read (recorded under ``infinity``)

    def to_dict(self, timings: bool = True) -> dict[str, Any]:
        """The report as plain data (the ``estimation`` record of a geometry file is ``to_dict(timings=False)``:
        same inputs, same bytes)."""
        d = asdict(self)
        d.pop("probe_image")
        d.pop("infinity_mask_file")
        d["keypoints"] = list(self.keypoints)
        # no K at all (a calibration-free route without --camera/--focal/CameraInfo): focal and principal point None
        d["principal_point"] = None if self.principal_point is None else [round(float(v), 4) for v in self.principal_point]
        for k in ("residual_median_px", "residual_max_px", "theta_deg", "focal_px", "spread"):
            d[k] = None if d[k] is None else round(float(d[k]), 4)
        if d["parallax_deg"] is not None:
            d["parallax_deg"] = round(float(d["parallax_deg"]), 4)
        d["timings_s"] = {k: round(float(v), 4) for k, v in self.timings_s.items()}
        if not self.target:
            d.pop("target")
        if not self.focal_check:
            d.pop("focal_check")
        if not self.focal_sensitivity:
            d.pop("focal_sensitivity")
        for k in ("probe", "infinity"):
            if not getattr(self, k):
                d.pop(k)
        # the file a route read, beside its numbers
        if self.probe_image is not None and "probe" in d:
            d["probe"] = {"image": self.probe_image, **d["probe"]}
        if self.infinity_mask_file is not None and "infinity" in d:
            d["infinity"] = {"mask": self.infinity_mask_file, **d["infinity"]}
        if self.bag is None:
            d.pop("bag")
        else:
            d["bag"] = self.bag.as_dict()
        if not timings:
            d.pop("timings_s")
        if not self.homography_solutions:
            d.pop("homography_solutions")
            d.pop("homography_choice")
        return d

    def summary(self) -> str:
        f = "no K" if self.focal_px is None else f"f {self.focal_px:.1f} px ({self.focal_source})"
        s = (f"{self.features}: {self.keypoints[0]}/{self.keypoints[1]} keypoints, {self.matches} matches, "
             f"{self.inliers} inliers ({self.model}), {self.points} points kept; "
             f"theta {self.theta_deg:.1f} deg, residual median {self.residual_median_px:.2f} px "
             f"(max {self.residual_max_px:.2f}); {f}; route {self.route} ({self.method})")
        if self.parallax_deg is not None:
            s += f"; parallax {self.parallax_deg:.1f} deg"
        return s


def assemble_report(features: str, corr, cal, seg, model, ver, P0: np.ndarray, P1: np.ndarray, res: np.ndarray,
                    image_size: tuple[int, int], thr: float, warnings: list) -> EstimationReport:
    """The report of one estimate from the stages' outputs (Correspondences, Calibration, MotionSegmentation,
    TwoViewModel, Verification) and the kept points ``P0``, ``P1`` (m, 2) with residuals ``res`` (m,); adds the
    stages' warnings and the general ones (few inliers, poor spread, ...) to ``warnings`` (in order)."""
    from .geometry import spread_fraction
    from .twoview import FEW_INLIERS

    cam = cal.camera
    rep = EstimationReport(features=features if corr.kind != "matches" else "matches-file")
    auto = corr.stats.get("auto")
    if auto is not None:  # --features auto: what it found (the explicit spelling is in the target record)
        rep.features = f"auto -> {auto}"
    rep.keypoints = (int(corr.stats.get("keypoints0", corr.n)), int(corr.stats.get("keypoints1", corr.n)))
    rep.matches = corr.n
    if "board_orientation_rule" in corr.stats:
        rep.target = {k: corr.stats[k] for k in ("board_orientation_rule", "board_orientation_votes", "board_inplane_rotation_deg")}
    elif "markers_common" in corr.stats:
        rep.target = {"markers_common": corr.stats["markers_common"]}
    elif "charuco" in corr.stats:
        rep.target = dict(corr.stats["charuco"])
    if auto is not None and corr.exact:
        rep.target["features"] = corr.kind
    rep.self_calibration = cal.self_calibration
    rep.focal_px = cam.fx
    rep.focal_source = cam.source
    rep.principal_point = (cam.cx, cam.cy)
    rep.distortion = cam.has_distortion
    rep.method = model.method or cal.method
    rep.route = model.route
    rep.focal_check = cal.focal_check
    rep.motion = seg.as_dict()
    rep.evidence = ver.evidence
    rep.depths = model.depths
    rep.inliers = model.n
    rep.inliers_essential, rep.inliers_homography = model.num_inliers_E, model.num_inliers_H
    rep.model = model.model
    rep.theta_deg = model.theta_deg
    rep.parallax_deg = model.parallax_deg
    rep.homography_solutions = list(model.homography_solutions)
    rep.homography_choice = model.homography_choice
    rep.points = int(P0.shape[0])
    rep.residual_median_px = float(np.median(res))
    rep.residual_max_px = float(np.max(res))
    rep.spread = spread_fraction(P0, image_size)
    static = seg.decision == "static" and model.method is None  # a K-free route fits its own g even then
    if seg.note:
        warnings.append(seg.note)
    if static:
        warnings.append(f"the initial and goal views are (nearly) identical ({seg.chosen.size} of {corr.n} matches move "
                        f"at most {2 * thr:.1f} px): planning the pure rotation G (g = 0); the depths are unobservable")
    else:
        warnings += list(model.warnings)
    warnings += list(ver.warnings)
    if model.theta_deg > 170.0:
        warnings.append(f"rotation angle {model.theta_deg:.1f} deg is near 180 deg: the interpolation of G is ill-conditioned")
    if not corr.exact and rep.inliers < FEW_INLIERS:
        tip = "a --roi, or a target (chessboard:COLSxROWS, aruco:DICT, apriltag:FAMILY)"
        if features not in ("sift", "auto") and corr.kind != "sift":
            tip = "--features sift, " + tip
        warnings.append(f"only {rep.inliers} inliers: the estimate may be unreliable (try {tip})")
    if rep.spread < 0.05:
        warnings.append(f"poor spread: the kept points cover {100 * rep.spread:.1f} % of the initial image")
    if not static and model.depths == "observable" and float(np.abs(P1 - P0).max()) < 0.5:
        warnings.append("the initial and goal views are (nearly) identical: the plan stays where it is")
    if rep.residual_median_px > 2.0:
        warnings.append(f"large residuals (median {rep.residual_median_px:.2f} px)")
    rep.warnings = warnings
    return rep
