"""Focal-length self-calibration from two views (pycolmap shared-focal two-view geometry).

Both images come from the same camera (IBVS: one eye-in-hand camera), so the
focal length f is shared; COLMAP's 6-point shared-focal solver estimates it when
the motion allows.  The principal point is fixed at the image centre (or the
user's ``--principal-point``), pixels are square.

Guards (api-notes sec. 2): the solver fails (returns no focal) for pure
translation, translation + roll, tiny rotations, isosceles/orbit motions and
planar scenes, and it returns *wrong* values without a flag for forward motion.
We accept an estimate only when

* pycolmap returns a focal and a relative pose with config UNCALIBRATED or CALIBRATED,
* ``F_BOUNDS[0] * max(W, H) <= f <= F_BOUNDS[1] * max(W, H)``,
* the rotation between the views is at least ``MIN_ROTATION_DEG`` (1 deg) and
* the essential-matrix inlier count with that f is at least ``MIN_INLIER_RATIO`` of the
  fundamental-matrix inlier count (a wrong f explains fewer matches), and
* each half of the matches (even / odd rows) reproduces f within ``STABILITY_TOL`` (10 %),

otherwise the caller falls back to a coarse guess ``COARSE_FOCAL_FACTOR * max(W, H)``
with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .twoview import rotation_angle_deg

__all__ = ["FocalEstimate", "self_calibrate_focal", "F_BOUNDS", "COARSE_FOCAL_FACTOR", "Calibration", "calibrate",
           "check_focal_against_G", "coarse_guess",
           "prior_camera", "FOCAL_CHECK_TOL", "CALIBRATION_METHODS", "FocalSensitivity", "focal_sensitivity",
           "focal_range_px", "FOCAL_SENSITIVITY_HFOV_DEG", "FOCAL_SENSITIVITY_MAX_DEG"]

#: Plausible focal lengths, as multiples of max(W, H) (FOV about 19 .. 118 deg across the long side).
F_BOUNDS = (0.3, 3.0)
#: Fallback focal: 1.2 max(W, H), i.e. ~45 deg across the long side (a typical robot camera).
COARSE_FOCAL_FACTOR = 1.2
MIN_ROTATION_DEG = 1.0
MIN_INLIER_RATIO = 0.7
#: Stability check: both halves of the matches must reproduce f within this relative tolerance.
STABILITY_TOL = 0.10
MIN_HALF = 20
#: RANSAC threshold (px) for the two-view geometry.
MAX_ERROR_PX = 1.5


@dataclass
class FocalEstimate:
    f_px: float | None
    reason: str
    config: str = ""
    num_inliers: int = 0


def self_calibrate_focal(p0_px: np.ndarray, p1_px: np.ndarray, image_size: tuple[int, int],
                         principal_point: tuple[float, float] | None = None, max_error_px: float = MAX_ERROR_PX) -> FocalEstimate:
    """Estimate the shared focal length (px) from matched ideal pixels (OpenCV convention)."""
    from .._signals import import_pycolmap

    pycolmap = import_pycolmap()  # not a bare import: pycolmap's glog handler would turn SIGTERM into a stack dump

    w, h = image_size
    n = p0_px.shape[0]
    if n < 8:
        return FocalEstimate(None, f"only {n} matches (need 8 for self-calibration)")
    cx, cy = ((w - 1) / 2.0, (h - 1) / 2.0) if principal_point is None else principal_point
    # COLMAP pixel convention: centre of the top-left pixel at (0.5, 0.5).
    f0 = 1.2 * max(w, h)
    cam = pycolmap.Camera(model="SIMPLE_PINHOLE", width=int(w), height=int(h), params=[f0, cx + 0.5, cy + 0.5])
    cam.has_prior_focal_length = False
    opts = pycolmap.TwoViewGeometryOptions()
    opts.compute_relative_pose = True
    opts.ransac.max_error = float(max_error_px)
    if hasattr(opts.ransac, "random_seed"):
        opts.ransac.random_seed = 0  # deterministic
    a = np.ascontiguousarray(p0_px, dtype=np.float64) + 0.5
    b = np.ascontiguousarray(p1_px, dtype=np.float64) + 0.5
    M = np.stack([np.arange(n), np.arange(n)], axis=1).astype(np.uint32)
    try:
        g = pycolmap.estimate_two_view_geometry(cam, a, cam, b, M, opts)
    except Exception as exc:  # noqa: BLE001 - pycolmap raises RuntimeError variants
        return FocalEstimate(None, f"pycolmap two-view geometry failed ({exc.__class__.__name__})")
    cfg = pycolmap.TwoViewGeometryConfiguration(g.config).name
    ninl = 0 if g.inlier_matches is None else int(len(g.inlier_matches))
    if cfg in ("PLANAR", "PANORAMIC", "PLANAR_OR_PANORAMIC"):
        return FocalEstimate(None, f"the views are related by a homography ({cfg.lower()} scene or pure rotation): focal not identifiable", cfg, ninl)
    if g.camera1 is None or g.cam2_from_cam1 is None:
        return FocalEstimate(None, f"no focal estimate (config {cfg}; motion does not determine f, e.g. pure translation or small rotation)", cfg, ninl)
    f = float(g.camera1.params[0])
    lo, hi = F_BOUNDS[0] * max(w, h), F_BOUNDS[1] * max(w, h)
    if not np.isfinite(f) or not (lo <= f <= hi):
        return FocalEstimate(None, f"focal estimate {f:.0f} px outside the plausible range [{lo:.0f}, {hi:.0f}] px", cfg, ninl)
    R = g.cam2_from_cam1.rotation.matrix()
    ang = rotation_angle_deg(R)
    if ang < MIN_ROTATION_DEG:
        return FocalEstimate(None, f"rotation between the views ({ang:.2f} deg) too small to determine f", cfg, ninl)
    # Consistency: E with this f must explain most of the F inliers (a wrong f does not).
    import cv2

    K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    cv2.setRNGSeed(0)
    _, mF = cv2.findFundamentalMat(p0_px, p1_px, cv2.USAC_MAGSAC, max_error_px, 0.999)
    nF = 0 if mF is None else int(mF.sum())
    # An independent essential matrix with this f must explain most F inliers (pycolmap's own pose
    # fits a near-planar scene with any f, so its inlier count is no test).
    cv2.setRNGSeed(0)
    _, mE = cv2.findEssentialMat(p0_px, p1_px, K, method=cv2.USAC_MAGSAC, prob=0.999, threshold=max_error_px)
    nE = 0 if mE is None else int(mE.sum())
    if nF > 0 and nE < MIN_INLIER_RATIO * nF:
        return FocalEstimate(None, f"focal estimate {f:.0f} px explains only {nE} of {nF} epipolar inliers", cfg, ninl)
    # Stability: each half of the matches (even / odd rows) must give the same f within STABILITY_TOL.
    # A nearly degenerate configuration (near-planar scene, weak rotation) returns a focal on the full set
    # that the halves do not reproduce (opencv_graf: 244 px, then 242 px and no focal).
    if n >= 2 * MIN_HALF:
        for half in (np.arange(0, n, 2), np.arange(1, n, 2)):  # interleaved split: deterministic, spatially mixed
            fh = _shared_focal(cam, a[half], b[half], opts)
            if fh is None or abs(fh / f - 1) > STABILITY_TOL:
                got = "no focal" if fh is None else f"{fh:.0f} px"
                return FocalEstimate(None, f"focal estimate {f:.0f} px is unstable (half of the matches gives {got})", cfg, ninl)
    return FocalEstimate(f, "ok", cfg, ninl)


def _shared_focal(cam, a, b, opts) -> float | None:
    from .._signals import import_pycolmap

    pycolmap = import_pycolmap()  # not a bare import: pycolmap's glog handler would turn SIGTERM into a stack dump

    n = a.shape[0]
    M = np.stack([np.arange(n), np.arange(n)], axis=1).astype(np.uint32)
    try:
        g = pycolmap.estimate_two_view_geometry(cam, np.ascontiguousarray(a), cam, np.ascontiguousarray(b), M, opts)
    except Exception:  # noqa: BLE001
        return None
    if g.camera1 is None or g.cam2_from_cam1 is None:
        return None
    return float(g.camera1.params[0])


# ====================================================================== stage 2: calibration (contract)
#: a given focal that differs from the one the views imply by more than this (relative) is warned about
FOCAL_CHECK_TOL = 0.05
CALIBRATION_METHODS = ("calibrated", "self-calibrated", "coarse-guess")


@dataclass(frozen=True)
class Calibration:
    """Output contract of :func:`calibrate`: the camera the next stages use.

    ``camera``: CameraModel (K (3, 3), distortion, image size, source); ``method``: ``calibrated`` (file, bag
    CameraInfo, ``--focal``), ``self-calibrated`` or ``coarse-guess``; ``K_trusted``: False for the coarse
    guess; ``self_calibration``: outcome of the self-calibration attempt ("" if not tried); ``focal_check``:
    given vs observed focal when the views make it observable ({} otherwise); ``warnings``."""

    camera: object
    method: str
    K_trusted: bool
    self_calibration: str = ""
    focal_check: dict = field(default_factory=dict)
    warnings: tuple = ()

    def __post_init__(self) -> None:
        from ..types import Camera

        if not isinstance(self.camera, Camera):
            raise TypeError("Calibration.camera must be a Camera (or CameraModel)")
        if self.method not in CALIBRATION_METHODS:
            raise ValueError(f"bad calibration method {self.method!r}")
        object.__setattr__(self, "warnings", tuple(self.warnings))
        object.__setattr__(self, "focal_check", dict(self.focal_check))


def prior_camera(camera, focal: float | None, principal_point, image_size: tuple[int, int]):
    """The calibration known before looking at the matches: ``camera`` (file or bag CameraModel, or None)
    scaled to ``image_size``, with ``--focal`` / ``--principal-point`` applied.  Returns (CameraModel or None,
    warnings)."""
    from ..errors import InputError
    from ..types import Camera
    from .camera import coarse_camera

    warnings: list[str] = []
    cam = camera
    W, H = image_size
    if cam is not None and not isinstance(cam, Camera):
        raise InputError("camera must be a Camera (or CameraModel)")
    if cam is not None and cam.image_size is not None and tuple(cam.image_size) != tuple(image_size):
        warnings.append(f"calibration is for {cam.image_size[0]}x{cam.image_size[1]} images but these are {W}x{H}: K scaled")
        cam = cam.scaled_to(image_size)
    if cam is not None and (focal is not None or principal_point is not None):
        K = cam.K.copy()
        if focal is not None:
            K[0, 0] = K[1, 1] = float(focal)
        if principal_point is not None:
            K[0, 2], K[1, 2] = principal_point
        cam = cam.with_K(K, cam.source + " + options")
    elif cam is None and focal is not None:
        cam = coarse_camera(image_size, float(focal), principal_point, source="option:--focal")
    return cam, tuple(warnings)


def _essential_support(p0, p1, f: float, cx: float, cy: float, thr: float) -> int:
    """Essential-matrix inliers (MAGSAC, seeded) with focal ``f``: a wrong focal explains fewer matches."""
    import cv2

    if p0.shape[0] < 8:
        return 0
    K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    cv2.setRNGSeed(0)
    try:
        _, m = cv2.findEssentialMat(p0, p1, K, method=cv2.USAC_MAGSAC, prob=0.999, threshold=thr)
    except cv2.error:
        return 0
    return 0 if m is None else int(m.sum())


def calibrate(p0_px: np.ndarray, p1_px: np.ndarray, prior, image_size: tuple[int, int], principal_point=None, *,
              check_focal: bool = True, self_calibrate: bool = True) -> Calibration:
    """Stage 2: the camera for the two-view model, from the prior calibration or the matches themselves.

    ``p0_px``, ``p1_px`` (n, 2): ideal pixels of the matches chosen by the motion stage.  With a prior camera:
    ``calibrated``; when ``check_focal`` and the views make the focal observable (self-calibration succeeds),
    the given focal is compared with it and a difference above ``FOCAL_CHECK_TOL`` that the essential-matrix
    support confirms (the observed focal explains at least as many matches) is a warning.  Without a prior:
    self-calibration, else the coarse guess (warning).  ``self_calibrate=False`` (nothing moves: G is the
    matches' homography whatever K) takes the coarse guess silently."""
    from .camera import coarse_camera

    p0 = np.asarray(p0_px, np.float64).reshape(-1, 2)
    p1 = np.asarray(p1_px, np.float64).reshape(-1, 2)
    if prior is not None:
        check: dict = {}
        warnings: list[str] = []
        reason = ""
        if check_focal:
            est = self_calibrate_focal(p0, p1, image_size, (prior.cx, prior.cy))
            reason = est.reason
            if est.f_px is not None:
                f_given = 0.5 * (prior.fx + prior.fy)
                diff = f_given / est.f_px - 1.0
                nE_given = _essential_support(p0, p1, f_given, prior.cx, prior.cy, MAX_ERROR_PX)
                nE_obs = _essential_support(p0, p1, est.f_px, prior.cx, prior.cy, MAX_ERROR_PX)
                check = {"given_px": round(f_given, 2), "observed_px": round(est.f_px, 2),
                         "difference_pct": round(100 * diff, 2), "essential_inliers_given": nE_given,
                         "essential_inliers_observed": nE_obs}
                if abs(diff) > FOCAL_CHECK_TOL and nE_obs >= nE_given:
                    warnings.append(
                        f"the given focal {f_given:.0f} px ({prior.source}) differs by {100 * diff:+.1f} % from the "
                        f"focal the views imply ({est.f_px:.0f} px, self-calibration; essential-matrix inliers "
                        f"{nE_given} vs {nE_obs}): check --camera / --focal (a wrong focal bends the plan)")
        return Calibration(prior, "calibrated", True, reason, check, warnings)
    if not self_calibrate:
        cam = coarse_camera(image_size, COARSE_FOCAL_FACTOR * max(image_size), principal_point, source="coarse-guess")
        return Calibration(cam, "coarse-guess", False, "not attempted: nothing moves (G does not depend on K)")
    est = self_calibrate_focal(p0, p1, image_size, principal_point)
    if est.f_px is not None:
        return Calibration(coarse_camera(image_size, est.f_px, principal_point, source="self-calibration"),
                           "self-calibrated", True, est.reason)
    return coarse_guess(image_size, principal_point, est.reason)


def coarse_guess(image_size: tuple[int, int], principal_point, reason: str) -> Calibration:
    """The fallback calibration f = ``COARSE_FOCAL_FACTOR`` max(W, H) after a failed self-calibration (``reason``),
    with its warning."""
    from .camera import coarse_camera

    cam = coarse_camera(image_size, COARSE_FOCAL_FACTOR * max(image_size), principal_point, source="coarse-guess")
    return Calibration(cam, "coarse-guess", False, reason, {}, (
        f"focal self-calibration failed ({reason}); using a coarse guess f = {cam.fx:.0f} px = "
        f"{COARSE_FOCAL_FACTOR} x max(W, H): G is exact only up to this guess, give --camera FILE or --focal PX "
        "for accuracy",))


#: the focal check of a K-free route needs this much rotation (deg): K^-1 G K is a rotation for any f when R = I
G_CHECK_MIN_ROTATION_DEG = 3.0
#: ... and warns only when the given K leaves K^-1 G K this far from a rotation (s1 / s3 - 1; also above
#: G_CHECK_NOISE_FACTOR x the estimate's own relative uncertainty)
G_CHECK_MIN_DEVIATION = 0.02
G_CHECK_NOISE_FACTOR = 4.0


def _rotation_deviation(G: np.ndarray, f: float, cx: float, cy: float) -> float:
    """How far K^-1 G K (det 1) is from a rotation for the pinhole K(f, cx, cy): s1 / s3 - 1 of its singular values."""
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    sv = np.linalg.svd(np.linalg.inv(K) @ G @ K, compute_uv=False)
    return float(sv[0] / sv[-1] - 1.0)


def check_focal_against_G(G_0_from_1: np.ndarray, prior, image_size: tuple[int, int], theta_deg: float,
                          G_rel_std: float | None = None) -> tuple[dict, tuple[str, ...]]:
    """A calibration-free route's G checks a given K: G = K R K^-1, so K^-1 G K must be a rotation.

    ``prior``: the given CameraModel (its principal point is kept; square pixels).  The focal that makes
    K^-1 G K closest to a rotation (``observed_px``, bounded search over ``F_BOUNDS``) is compared with the
    given one; when they differ by more than ``FOCAL_CHECK_TOL`` and the given K leaves K^-1 G K clearly
    non-orthogonal (``G_CHECK_MIN_DEVIATION``, and ``G_CHECK_NOISE_FACTOR`` x ``G_rel_std``), a warning says so:
    G and the image paths do not use K, the camera path does.  Not observable below
    ``G_CHECK_MIN_ROTATION_DEG`` of rotation: ({}, ()).  Returns (``focal_check`` dict, warnings)."""
    from scipy.optimize import minimize_scalar

    if not np.isfinite(theta_deg) or theta_deg < G_CHECK_MIN_ROTATION_DEG:
        return {}, ()
    G = np.asarray(G_0_from_1, np.float64)
    G = G / np.cbrt(np.linalg.det(G))
    cx, cy = prior.cx, prior.cy
    f_given = 0.5 * (prior.fx + prior.fy)
    lo, hi = F_BOUNDS[0] * max(image_size), F_BOUNDS[1] * max(image_size)
    # the deviation is unimodal in log f around the true focal; search on log f for even resolution
    r = minimize_scalar(lambda lf: _rotation_deviation(G, float(np.exp(lf)), cx, cy), bounds=(np.log(lo), np.log(hi)),
                        method="bounded", options={"xatol": 1e-6})
    f_obs = float(np.exp(r.x))
    dev_given, dev_obs = _rotation_deviation(G, f_given, cx, cy), float(r.fun)
    diff = f_given / f_obs - 1.0
    check = {"given_px": round(f_given, 2), "observed_px": round(f_obs, 2), "difference_pct": round(100 * diff, 2),
             "source": "G of the calibration-free route (K^-1 G K is a rotation)",
             "rotation_deviation_given": round(dev_given, 4), "rotation_deviation_observed": round(dev_obs, 4)}
    noise = G_CHECK_NOISE_FACTOR * (G_rel_std or 0.0)
    if abs(diff) > FOCAL_CHECK_TOL and dev_given > max(G_CHECK_MIN_DEVIATION, noise, 2 * dev_obs):
        return check, (
            f"the given focal {f_given:.0f} px ({prior.source}) does not fit G: K^-1 G K is {100 * dev_given:.1f} % away "
            f"from a rotation, {100 * dev_obs:.1f} % with f = {f_obs:.0f} px ({100 * diff:+.1f} %); G and the image "
            "paths do not use K, but the camera path (--camera-path, --normalized, render) does: check --camera / --focal",)
    return check, ()


# ====================================================================== focal sensitivity (coarse guess)
#: the lenses a coarse-guess estimate must be right for: horizontal field of view across the long side of the
#: image, widest first (deg).  f = max(W, H) / (2 tan(HFOV / 2)): 110 deg -> 0.35 max(W, H), 30 deg -> 1.87
#: max(W, H) (the coarse guess 1.2 max(W, H) is 45 deg).  A wide-angle robot camera (duckietown: 115 deg) is near
#: the wide end, a machine-vision lens near the narrow end.
FOCAL_SENSITIVITY_HFOV_DEG = (110.0, 30.0)
#: focals tried across that range (geometric grid, plus the guess itself)
FOCAL_SENSITIVITY_STEPS = 5
#: the rotation may change by at most this much (deg) across the focals tried (the fold check's bound,
#: verification.MAX_ROTATION_SPREAD_DEG: an error the planner treats as "not determined")
FOCAL_SENSITIVITY_MAX_DEG = 5.0
#: the re-fits use at most this many of the model's inliers (evenly strided, deterministic)
FOCAL_SENSITIVITY_POINTS = 400


@dataclass(frozen=True)
class FocalSensitivity:
    """Output contract of :func:`focal_sensitivity`: does the two-view answer depend on the focal?

    ``focals_px`` (k,): the focals tried (px, ascending; the guess among them); ``theta_deg`` (k,): the rotation
    angle of the model re-fitted with each (NaN where no model fits); ``G_rel_diff`` (k,): relative Frobenius
    difference of det-normalised G (in pixel coordinates scaled by 1 / max(W, H)) from the guess's;
    ``rotation_spread_deg``: the largest angle between any two of the re-fitted rotations (frame 0 = initial
    camera); ``verdict``: ``independent`` (spread <= ``FOCAL_SENSITIVITY_MAX_DEG``), ``dependent`` or
    ``not-applicable`` (``reason`` says why: G does not use K, nothing moves)."""

    focals_px: tuple = ()
    theta_deg: tuple = ()
    G_rel_diff: tuple = ()
    rotation_spread_deg: float | None = None
    verdict: str = "not-applicable"
    reason: str = ""
    guess_px: float | None = None

    def as_dict(self) -> dict:
        r2 = lambda v: None if v is None or not np.isfinite(v) else round(float(v), 2)  # noqa: E731
        d = {"verdict": self.verdict, "threshold_deg": FOCAL_SENSITIVITY_MAX_DEG}
        if self.reason:
            d["reason"] = self.reason
        if self.focals_px:
            d.update(guess_px=r2(self.guess_px), hfov_range_deg=list(FOCAL_SENSITIVITY_HFOV_DEG),
                     focals_px=[r2(f) for f in self.focals_px], theta_deg=[r2(t) for t in self.theta_deg],
                     G_rel_diff=[None if not np.isfinite(v) else round(float(v), 4) for v in self.G_rel_diff],
                     rotation_spread_deg=r2(self.rotation_spread_deg))
        return d

    def message(self) -> str:
        """The one-line refusal: the angles at the ends of the focal range."""
        th = np.asarray(self.theta_deg, float)
        ok = np.flatnonzero(np.isfinite(th))
        lo, hi = ok[0], ok[-1]
        g = int(np.argmin(np.abs(np.asarray(self.focals_px) - self.guess_px)))
        return (f"the focal is not observable from these views and the rotation depends on it: {th[lo]:.1f} deg at "
                f"f = {self.focals_px[lo]:.0f} px, {th[hi]:.1f} deg at f = {self.focals_px[hi]:.0f} px ({th[g]:.1f} deg "
                f"with the coarse guess {self.guess_px:.0f} px; the rotations differ by up to {self.rotation_spread_deg:.1f}"
                f" deg over lenses of {FOCAL_SENSITIVITY_HFOV_DEG[1]:g}-{FOCAL_SENSITIVITY_HFOV_DEG[0]:g} deg field of view)")


def focal_range_px(image_size: tuple[int, int]) -> tuple[float, float]:
    """(f_min, f_max) px of the lenses ``FOCAL_SENSITIVITY_HFOV_DEG`` across the long side of ``image_size`` (w, h)."""
    half = 0.5 * max(image_size)
    wide, narrow = FOCAL_SENSITIVITY_HFOV_DEG
    return half / np.tan(np.radians(wide) / 2), half / np.tan(np.radians(narrow) / 2)


def _refit_rotation(model_kind: str, p0: np.ndarray, p1: np.ndarray, H: np.ndarray | None, K: np.ndarray,
                    choice: int, thr: float) -> np.ndarray | None:
    """R_0_from_1 of the two-view model ``model_kind`` re-fitted with ``K`` on the same inliers (None: no model)."""
    import cv2

    from .twoview import CHEIRALITY_MAX_DEPTH, _homography_solutions

    if model_kind == "homography":
        sols = _homography_solutions(H, K, p0, p1)   # the same rule orders them: the goal camera faces the plane
        return None if not sols else sols[min(choice, len(sols)) - 1]["R"]
    cv2.setRNGSeed(0)
    try:
        E, m = cv2.findEssentialMat(p1, p0, K, method=cv2.USAC_MAGSAC, prob=0.9999, threshold=thr)
        if E is None or E.shape != (3, 3) or m is None:
            return None
        n, R, _, _, _ = cv2.recoverPose(E, p1, p0, K, distanceThresh=CHEIRALITY_MAX_DEPTH, mask=m.copy())
    except cv2.error:
        return None
    return None if n < 5 else np.asarray(R, np.float64)


def focal_sensitivity(model, p0_px: np.ndarray, p1_px: np.ndarray, K_guess: np.ndarray, image_size: tuple[int, int],
                      ransac_px: float) -> FocalSensitivity:
    """Does the two-view model depend on a focal the views do not determine (the coarse guess)?

    ``model``: the TwoViewModel fitted with ``K_guess`` (3, 3) to ``p0_px`` (initial), ``p1_px`` (goal) (n, 2),
    ideal pixels; its ``inliers`` index them.  The same model (``homography``: the inliers' homography,
    decomposed with each K by the same solution rule; ``essential``: the essential matrix re-fitted on the
    inliers, then the relative pose) is redone with K(f) = [[f, 0, cx], [0, f, cy], [0, 0, 1]] (the guess's
    principal point) for ``FOCAL_SENSITIVITY_STEPS`` focals across :func:`focal_range_px` and the guess.
    G = K R K^-1 (eq. 3) and R_0_from_1 (frame 0 = initial camera) are compared: ``rotation_spread_deg`` is the
    largest angle between two of the rotations.  A rotation model (G = the homography, whatever K), a model
    without a rotation or one with unobservable depths is ``not-applicable``: its G does not use K."""
    import cv2

    if model.model not in ("homography", "essential") or model.R_0_from_1 is None or model.depths != "observable":
        return FocalSensitivity(reason=f"G does not depend on K (model {model.model}, depths {model.depths})")
    inl = model.inliers
    step = max(1, int(np.ceil(inl.size / FOCAL_SENSITIVITY_POINTS)))
    inl = inl[::step]
    p0 = np.ascontiguousarray(p0_px[inl], np.float64)
    p1 = np.ascontiguousarray(p1_px[inl], np.float64)
    H = None
    if model.model == "homography":
        H, _ = cv2.findHomography(p1, p0, 0)   # goal -> initial, least squares on the inliers (no RANSAC)
        if H is None or not np.all(np.isfinite(H)):
            return FocalSensitivity(reason="no homography re-fit on the inliers")
    f_guess = float(K_guess[0, 0])
    lo, hi = focal_range_px(image_size)
    focals = np.unique(np.r_[np.geomspace(lo, hi, FOCAL_SENSITIVITY_STEPS), f_guess])
    choice = int(model.homography_choice or 1)
    s = 1.0 / max(image_size)
    T = np.diag([s, s, 1.0])
    Rs, Gs = [], []
    for f in focals:
        K = K_guess.astype(np.float64).copy()
        K[0, 0] = K[1, 1] = f
        R = _refit_rotation(model.model, p0, p1, H, K, choice, ransac_px)
        Rs.append(R)
        Gs.append(None if R is None else T @ K @ R @ np.linalg.inv(K) @ np.linalg.inv(T))   # det 1 (R is a rotation)
    theta = np.array([np.nan if R is None else rotation_angle_deg(R) for R in Rs])
    gi = int(np.argmin(np.abs(focals - f_guess)))
    G0 = Gs[gi]
    gdiff = np.array([np.nan if G is None or G0 is None else np.linalg.norm(G - G0) / np.linalg.norm(G0) for G in Gs])
    ok = [R for R in Rs if R is not None]
    if len(ok) < 2:
        return FocalSensitivity(tuple(focals), tuple(theta), tuple(gdiff), None, "not-applicable",
                                "the model could not be re-fitted with the other focals", f_guess)
    spread = max(rotation_angle_deg(a.T @ b) for i, a in enumerate(ok) for b in ok[i + 1:])
    verdict = "independent" if spread <= FOCAL_SENSITIVITY_MAX_DEG else "dependent"
    return FocalSensitivity(tuple(focals), tuple(theta), tuple(gdiff), float(spread), verdict, "", f_guess)


