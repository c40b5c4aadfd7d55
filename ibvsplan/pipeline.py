"""Inputs -> Geometry: the front half of the pipeline (images or a bag -> G, g, depths).

Contract used by the `plan` and `estimate` commands:

    geometry_from_inputs(inputs: list[str], **options) -> tuple[Geometry, dict]

``inputs`` is two image paths (initial, goal) or one bag path; ``options`` are
the keyword arguments added by ``cli/_estimation_options.py`` and
``cli/_bag_options.py``.  Returns the Geometry (with the estimation report in
``Geometry.meta``) and the report dict.  Raises IbvsplanError subclasses.

In-memory API: :func:`estimate_geometry` (arrays in, Geometry + report out).

Pixels: with known lens distortion the matched points are undistorted, the
geometry (``p0``, ``p1``, ``fov``) is in *undistorted* pixels (the pinhole model of
the paper), and ``meta['pixels'] = 'undistorted'``; ``meta['output_pixels']`` says in
which pixels plans are to be written (``raw`` by default: what the controller
measures; :func:`plan_to_output_pixels` re-distorts a plan), and ``meta['camera']``
holds K and the distortion coefficients.  Without distortion both are ``raw``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Sequence

import numpy as np

from .errors import EstimationError, InputError
from .types import FOV, Geometry

__all__ = ["geometry_from_inputs", "estimate_geometry", "plan_to_output_pixels", "parse_roi", "parse_points",
           "parse_infinity_roi", "check_route_options", "far_flags", "ESTIMATION_OPTION_DEFAULTS", "BAG_OPTION_NAMES"]

#: every keyword of the estimation options (``cli/_estimation_options.py``) with its default.
ESTIMATION_OPTION_DEFAULTS: dict[str, Any] = {
    "camera": None, "focal": None, "principal_point": None, "features": "auto", "matches": None,
    "roi": (), "mask": (), "points": "12", "homography_solution": "auto", "undistorted_output": False,
    "ransac_px": None, "motion": "auto", "probe": None, "infinity_roi": None, "infinity_mask": None,
    "strict": False,
}
BAG_OPTION_NAMES = ("topic", "initial_index", "goal_index", "initial_time", "goal_time", "frames", "probe_index",
                    "probe_time")


def parse_roi(spec) -> tuple[float, float, float, float] | None:
    """``"X,Y,W,H"`` (pixels, top-left corner + size) -> tuple; None passes through."""
    if spec is None or spec == "":
        return None
    if isinstance(spec, str):
        try:
            vals = [float(s) for s in spec.replace(" ", "").split(",")]
        except ValueError:
            vals = []
    else:
        vals = [float(s) for s in spec]
    if len(vals) != 4 or not all(np.isfinite(vals)) or vals[2] <= 0 or vals[3] <= 0:  # (NaN passes every comparison)
        raise InputError(f"bad ROI {spec!r}", hint="give --roi X,Y,W,H in pixels (top-left corner, width, height)")
    return tuple(vals)  # type: ignore[return-value]


def parse_infinity_roi(spec) -> tuple[float, float, float, float] | None:
    """``--infinity-roi X,Y,W,H`` (pixels of the initial image) -> tuple; None passes through."""
    try:
        return parse_roi(spec)
    except InputError:
        raise InputError(f"bad --infinity-roi {spec!r}",
                         hint="give X,Y,W,H in pixels of the initial image (top-left corner, width, height)") from None


def far_flags(p0_px: np.ndarray, image_size: tuple[int, int], roi=None, mask=None) -> np.ndarray:
    """(n,) bool: the matches whose initial raw pixel lies in the far region (``roi`` (x, y, w, h) or ``mask``
    (H, W), non-zero = far).  InputError (exit 3) when the region misses the image or the mask's size differs."""
    W, H = image_size
    p = np.asarray(p0_px, np.float64).reshape(-1, 2)
    m = _check_far_region(image_size, roi, mask)
    if roi is not None:
        x, y, w, h = (float(v) for v in roi)
        # pixel centres inside the rectangle [x, x + w) x [y, y + h), as --roi counts pixels
        return (p[:, 0] + 0.5 >= x) & (p[:, 0] + 0.5 < x + w) & (p[:, 1] + 0.5 >= y) & (p[:, 1] + 0.5 < y + h)
    ij = np.clip(np.rint(p).astype(np.int64), 0, [W - 1, H - 1])
    return m[ij[:, 1], ij[:, 0]] > 0


def _check_far_region(image_size: tuple[int, int], roi=None, mask=None) -> np.ndarray | None:
    """Validate the far region against the initial image (InputError, exit 3); returns the 2-D mask or None."""
    W, H = image_size
    if roi is not None:
        x, y, w, h = (float(v) for v in roi)
        if x >= W or y >= H or x + w <= 0 or y + h <= 0:
            raise InputError(f"--infinity-roi {x:g},{y:g},{w:g},{h:g} does not overlap the {W}x{H} initial image",
                             hint="give --infinity-roi X,Y,W,H inside the initial image")
        return None
    m = np.asarray(mask)
    if m.ndim == 3:
        m = m[..., 0]
    if m.shape != (H, W):
        raise InputError(f"the infinity mask is {m.shape[1]}x{m.shape[0]} but the initial image is {W}x{H}",
                         hint="give --infinity-mask an image of the initial image's size (non-zero = far)")
    if not np.any(m):
        raise InputError("the infinity mask is empty (no non-zero pixel)", hint="mark the far structure non-zero")
    return m


def check_route_options(bag: bool, options: dict) -> None:
    """Usage errors (exit 2) of the calibration-free routes' options, before any file is read.

    ``bag``: the input is a bag; the bag options (``--topic``, ``--initial-index``, ...) need one.  ``--probe`` is an image (bags take ``--probe-index`` / ``--probe-time``, images
    do not); the probe and the points at infinity are two routes (give one); one far region
    (``--infinity-roi`` or ``--infinity-mask``); with far points the camera moves in a static world
    (``--motion moving`` does not apply); ``--homography-solution`` belongs to the calibrated route."""
    from .errors import UsageError

    get = options.get
    bag_probe = get("probe_index") is not None or get("probe_time") is not None
    if get("probe") is not None and bag:
        raise UsageError("--probe names a probe image, and the input is a bag",
                         hint="take the bag's probe frame with --probe-index I or --probe-time S")
    if bag_probe and not bag:
        raise UsageError("--probe-index / --probe-time pick a bag's probe frame, and the inputs are images",
                         hint="give the probe image with --probe PROBE")
    given = [n for n in BAG_OPTION_NAMES if n not in ("probe_index", "probe_time") and get(n) is not None]
    if given and not bag:  # silently ignored, they would plan for other frames than the user asked for
        names = ", ".join("--" + n.replace("_", "-") for n in given)
        raise UsageError(f"{names}: bag option(s) (they pick frames of a bag), and the inputs are two images",
                         hint="drop the bag option(s), or give one bag as INPUT")
    probe = get("probe") is not None or bag_probe
    infinity = get("infinity_roi") is not None or get("infinity_mask") is not None
    if get("infinity_roi") is not None and get("infinity_mask") is not None:
        raise UsageError("both --infinity-roi and --infinity-mask given", hint="give one far region")
    if probe and infinity:
        raise UsageError("the translation probe and the points at infinity are two routes to G: give one",
                         hint="drop --infinity-roi/--infinity-mask, or the probe option")
    if infinity and str(get("motion") or "auto").lower() == "moving":
        raise UsageError("--motion moving does not apply with points at infinity (the far structure is the static "
                         "world the camera moves in)", hint="drop --motion moving (auto and all fit one motion)")
    if (probe or infinity) and str(get("homography_solution") or "auto") != "auto":
        raise UsageError("--homography-solution applies to the calibrated two-view route, not to the probe or "
                         "the points at infinity", hint="drop --homography-solution")


def check_features(spec: str) -> str:
    """Validate a ``--features`` spelling (auto, sift, orb, chessboard:CxR, aruco:DICT, apriltag:FAMILY, charuco:CxR:DICT)."""
    from .estimation.features import FEATURE_KINDS
    from .estimation.targets import is_target_spec, parse_target

    s = str(spec).strip()
    if is_target_spec(s):
        parse_target(s)
    elif s.lower() not in FEATURE_KINDS + ("auto",):
        raise InputError(f"unknown feature detector {s!r}",
                         hint="use auto, sift, orb, chessboard:COLSxROWS, aruco:DICT_4X4_50, apriltag:36h11 or charuco:COLSxROWS:DICT")
    return s


def parse_points(spec) -> int | None:
    """``--points N|all`` -> N or None (all)."""
    if spec is None:
        return None
    if isinstance(spec, (int, np.integer)):
        n = int(spec)
    else:
        s = str(spec).strip().lower()
        if s == "all":
            return None
        try:
            n = int(s)
        except ValueError:
            raise InputError(f"bad --points {spec!r}", hint="give a number >= 3 or 'all'") from None
    if n < 3:
        raise InputError(f"--points {n} is too few", hint="give at least 3 points (8-16 recommended) or 'all'")
    return n


def _per_image(values) -> tuple[Any, Any]:
    """One value = both images; two = (initial, goal)."""
    if values is None:
        return None, None
    if isinstance(values, (str, np.ndarray)) or (isinstance(values, tuple) and len(values) == 4 and not isinstance(values[0], (str, tuple, list))):
        return values, values
    vals = list(values)
    if not vals:
        return None, None
    if len(vals) == 1:
        return vals[0], vals[0]
    if len(vals) == 2:
        return vals[0], vals[1]
    raise InputError(f"{len(vals)} values given for a per-image option", hint="give it once (both images) or twice (initial, goal)")


def _principal_point(spec) -> tuple[float, float] | None:
    if spec is None or spec == "":
        return None
    try:
        vals = [float(s) for s in spec.split(",")] if isinstance(spec, str) else [float(s) for s in spec]
    except ValueError:
        vals = []
    if len(vals) != 2:
        raise InputError(f"bad --principal-point {spec!r}", hint="give U,V in pixels, e.g. 319.5,239.5")
    return vals[0], vals[1]


def _gray_pair(img0, img1) -> tuple[np.ndarray, np.ndarray]:
    import cv2

    img0, img1 = (cv2.cvtColor(im, cv2.COLOR_BGR2GRAY) if im.ndim == 3 and im.shape[2] == 3 and im.dtype == np.uint8 else im
                  for im in (np.asarray(img0), np.asarray(img1)))
    for name, im in (("initial", img0), ("goal", img1)):
        if im.ndim != 2 or im.dtype != np.uint8 or min(im.shape) < 16:
            raise InputError(f"the {name} image must be a gray uint8 array of at least 16x16 pixels, got {im.dtype} {im.shape}")
    if img0.shape != img1.shape:
        raise InputError(f"the images have different sizes: initial {img0.shape[1]}x{img0.shape[0]}, goal {img1.shape[1]}x{img1.shape[0]}",
                         hint="both images must come from the same camera at the same resolution")
    return img0, img1


def estimate_geometry(img0: np.ndarray, img1: np.ndarray, camera=None, features: str = "auto", matches=None,
                      roi0=None, roi1=None, mask0=None, mask1=None, points: "int | str | None" = 12,
                      focal: float | None = None, principal_point=None, homography_solution: "str | int" = "auto",
                      undistorted_output: bool = False, ransac_px: float | None = None,
                      timings: dict | None = None, motion: str = "auto", correspondences=None,
                      route: str = "essential", route_options: dict | None = None, probe: np.ndarray | None = None,
                      infinity_roi=None, infinity_mask=None) -> tuple[Geometry, dict]:
    """Estimate the planner's geometry from two gray uint8 images (initial, goal).

    ``camera``: a CameraModel (file or bag) or None (self-calibrate).  ``focal`` / ``principal_point``
    override its K (or define a pinhole camera).  ``features``: ``sift``, ``orb``, ``chessboard:CxR``,
    ``aruco:DICT``, ``apriltag:FAMILY``.  ``matches``: (p0_px, p1_px[, ids]) raw pixels, skipping
    detection (a ``Matches`` with ``.p2_px``, or a 4th item, gives the probe view's points); ``correspondences``:
    a ready ``Correspondences`` (skips stage 1).  ``roi``: (x, y, w, h); ``mask``: uint8 array.  ``points``: N,
    ``"all"`` or None (all).  ``motion``: ``auto | all | moving``.  ``route``: the two-view route
    (``ibvsplan.estimation.twoview.TWO_VIEW_ROUTES``), ``route_options`` its extra keywords.

    Calibration-free routes (issue 9; no K needed, a given one only undistorts and is written for the camera
    path): ``probe`` (a gray uint8 image of the initial camera translated without rotating, or ``route="probe"``
    with matches that carry the probe points) selects the ``probe`` route; ``infinity_roi`` (x, y, w, h) or
    ``infinity_mask`` (uint8 (H, W), non-zero = far) in the initial image select the ``infinity`` route (the far
    matches fix G and are not planned).  Returns (Geometry, report dict); the report is also
    ``Geometry.meta['estimation']``.

    The stages (``ibvsplan/estimation/``, one contract each; README "Estimation")::

        images -> 1 correspondences -> 2a prior calibration, undistortion -> 3 motion segmentation
               -> 2b calibration (self-calibration, focal check) -> 4 two-view model (G, g, Z0, Z1)
               -> 5 verification (evidence, neighbour support) -> 6 selection -> Geometry
    """
    import cv2

    from .errors import UsageError
    from .estimation.calibration import Calibration, calibrate, coarse_guess, prior_camera
    from .estimation.camera import coarse_camera
    from .estimation.correspondences import find_correspondences, find_tracks
    from .estimation.features import RATIO
    from .estimation.motion import check_motion_mode, segment_motions
    from .estimation.report import assemble_report
    from .estimation.selection import select
    from .estimation.target_pose import target_route_options
    from .estimation.twoview import RANSAC_PX, route_needs_K, two_view_model
    from .estimation.verification import verify

    # Every RANSAC is seeded where it runs; this also pins anything OpenCV draws elsewhere (same input ->
    # same bytes, in-process and across runs).
    cv2.setRNGSeed(0)
    tm = timings if timings is not None else {}
    img0, img1 = _gray_pair(img0, img1)
    size = (img0.shape[1], img0.shape[0])
    n_points = parse_points(points)
    pp = _principal_point(principal_point)
    motion_mode = check_motion_mode(motion)
    thr = RANSAC_PX if ransac_px is None else float(ransac_px)
    far_given = infinity_roi is not None or infinity_mask is not None
    if probe is not None or route == "probe":
        if route not in ("essential", "probe") or far_given:
            raise UsageError("a probe image selects the probe route: give no other route and no far region")
        route = "probe"
        if probe is not None:
            probe = _gray_like(probe, img0)
    elif far_given:
        if route not in ("essential", "infinity"):
            raise UsageError("a far region (infinity_roi / infinity_mask) selects the infinity route: give no other route")
        if motion_mode == "moving":
            raise UsageError("--motion moving does not apply with points at infinity", hint="use auto or all")
        _check_far_region(size, infinity_roi, infinity_mask)  # a bad region fails before the matching
        route = "infinity"
    elif route == "infinity":
        raise UsageError("the infinity route needs a far region", hint="give --infinity-roi X,Y,W,H or --infinity-mask MASK.png")
    needs_K = route_needs_K(route)

    t0 = time.perf_counter()
    # 1 correspondences (raw pixels); with a probe: tracks in three views, p2r their probe pixels
    p2r = None
    if correspondences is not None:
        corr = correspondences
        if route == "probe":
            p2r = np.asarray((route_options or {}).get("p2_px"), np.float64).reshape(-1, 2)
    elif route == "probe":
        corr, p2r = find_tracks(img0, img1, probe, features, matches, roi0, roi1, mask0, mask1, timings=tm)
    else:
        corr = find_correspondences(img0, img1, features, matches, roi0, roi1, mask0, mask1, timings=tm)
    far = far_flags(corr.p0_px, size, infinity_roi, infinity_mask) if route == "infinity" else None
    t1 = time.perf_counter()
    natural = corr.kind in ("sift", "orb")
    # 2a calibration known beforehand; ideal pixels
    prior, warns = prior_camera(camera, focal, pp, size)
    warnings = list(corr.stats.get("warnings", [])) + list(warns)
    if matches is not None and route != "probe" and getattr(matches, "p2_px", None) is not None:
        warnings.append("the matches file's u2,v2 columns (probe points) are not used: give --probe PROBE (or "
                        "--probe-index I for a bag) for the probe route")
    undist = prior.undistort_px if prior is not None else (lambda q: np.asarray(q, np.float64).copy())
    p0u, p1u = undist(corr.p0_px), undist(corr.p1_px)
    p2u = undist(p2r) if p2r is not None else None
    imaged = np.isfinite(p0u).all(1) & np.isfinite(p1u).all(1)  # NaN: beyond the fold of the lens model
    if p2u is not None:
        imaged &= np.isfinite(p2u).all(1)
    if not imaged.all():
        corr, p0u, p1u = corr.subset(imaged), p0u[imaged], p1u[imaged]
        p2u = None if p2u is None else p2u[imaged]
        far = None if far is None else far[imaged]
        warnings.append(f"{int((~imaged).sum())} match(es) where the lens distortion model folds over (imaged by no ray) were dropped")
    # 3 motion segmentation: which matches move together.  Points at infinity: the camera moves in a static world
    # (the far structure is part of it), so every match follows one motion (the route's RANSAC drops the others).
    K_hint = prior.K if prior is not None else coarse_camera(size, None, pp).K
    seg = segment_motions(p0u, p1u, size, K_hint, "all" if route == "infinity" else motion_mode, ransac_px=thr,
                          segment=natural or (motion_mode == "moving" and not corr.exact))
    c = seg.chosen
    static = seg.decision == "static"
    # 2b calibration: self-calibration, or a check of the given focal, on the chosen matches.  A K-free route
    # needs none: a given K is only used to undistort (above) and for the camera path; without one, no K.
    if needs_K:
        cal = calibrate(p0u[c], p1u[c], prior, size, pp, check_focal=not corr.exact and not static, self_calibrate=not static)
    elif prior is not None:
        cal = Calibration(prior, "calibrated", True, f"not attempted: the {route} route finds G without K")
    else:
        cal = Calibration(coarse_camera(size, None, pp, source="none"), "coarse-guess", False,
                          f"not attempted: the {route} route finds G without K")
    cam = cal.camera
    K_known = needs_K or prior is not None
    warnings += list(cal.warnings)
    # 4 two-view model
    opts = dict(route_options or {})
    if p2u is not None:
        opts["p2_px"] = p2u[c]
    if far is not None:
        opts["far_mask"] = far[c]
    if not needs_K:
        opts.setdefault("image_size", size)
    if route == "essential" and (target_opts := target_route_options(corr, cal, c)) is not None:
        route = "target"  # a calibrated target: the motion from its geometry (estimation.target_pose)
        opts.update(target_opts)
    model = two_view_model(p0u[c], p1u[c], cal, route, homography_solution=homography_solution, ransac_px=thr,
                           exact=corr.exact, static=static, **opts)
    if cal.method == "self-calibrated" and model.model == "homography":
        # a plane's homography does not determine the focal: pycolmap's shared-focal solver does not always flag
        # the plane (few matches), and its focal then bends G (ViSP chessboard, SIFT: 257 px for 608, 8.7 deg off)
        cal = coarse_guess(size, pp, f"the scene is planar (the homography model was chosen): the self-calibrated "
                                     f"focal {cal.camera.fx:.0f} px is not determined by a plane")
        cam = cal.camera
        warnings += list(cal.warnings)
        model = two_view_model(p0u[c], p1u[c], cal, route, homography_solution=homography_solution, ransac_px=thr,
                               exact=corr.exact, static=static, **opts)

    # 5 verification (refit: the same route on a subset, for the rotation's stability; the K-free routes have no
    # R to compare, their own checks stand for it: the probe's G uncertainty, the far homography's evidence)
    def refit(q0, q1):
        return two_view_model(q0, q1, cal, route, homography_solution=homography_solution, ransac_px=thr,
                              exact=corr.exact, **opts)

    ver = verify(model, p0u[c], p1u[c], size, kind=corr.kind, exact=corr.exact, ransac_px=thr, matches_total=corr.n,
                 refit=refit if needs_K else None)
    # 5b focal sensitivity: with a coarse guess, does the answer depend on the focal the views do not determine?
    fsens = None
    if needs_K and cal.method == "coarse-guess" and not static:
        from .estimation.calibration import focal_sensitivity

        fsens = focal_sensitivity(model, p0u[c], p1u[c], cam.K, size, max(thr, 3.0) if corr.exact else thr)
        if fsens.verdict == "dependent":
            from .estimation.intrinsics import calibrate_hint

            raise EstimationError(fsens.message(), hint=calibrate_hint())
    # FOV: the undistorted sensor (lens distortion), else the image
    fov = None
    if cam.has_distortion:
        r = cam.undistorted_fov()
        if r is not None:
            fov = FOV(*r)
            inside = fov.contains(p0u[c][model.inliers], tol=0.0) & fov.contains(p1u[c][model.inliers], tol=0.0)
            if not inside.all():
                warnings.append(f"{int((~inside).sum())} inlier(s) outside the undistorted field of view were not used")
    # 6 selection
    sel = select(model, ver, p0u[c], p1u[c], n_points, size, fov, score=None if corr.score is None else corr.score[c],
                 ratio_threshold=RATIO if natural else None)
    pick = model.inliers[sel.index]          # into the chosen matches
    kept = c[pick]                           # into the correspondences
    P0, P1 = p0u[kept], p1u[kept]
    Z0, Z1 = model.Z0_rel[sel.index], model.Z1_rel[sel.index]
    res = model.residual_px[sel.index]
    t2 = time.perf_counter()

    if not needs_K and prior is not None:
        # the given K is not used for G: G checks it (K^-1 G K must be a rotation), for the camera path's sake
        from .estimation.calibration import check_focal_against_G

        chk, w = check_focal_against_G(model.G_0_from_1, prior, size, model.theta_deg, model.checks.get("G_rel_std"))
        cal = dataclasses.replace(cal, focal_check=chk)
        warnings += list(w)
    rep = assemble_report(str(features), corr, cal, seg, model, ver, P0, P1, res, size, thr, warnings)
    if fsens is not None:
        rep.focal_sensitivity = fsens.as_dict()
    if route == "probe":
        rep.probe = _route_record(model.checks, corr.stats, ("keypoints_probe", "matches_initial_goal", "matches_initial_probe",
                                                             "tracks"))
    elif route == "infinity":
        rep.infinity = _route_record(model.checks, {
            "region": ("roi " + ",".join(f"{v:g}" for v in infinity_roi)) if infinity_roi is not None else "mask",
            "far_planned": 0,
            "note": "the far matches fix G (their homography) and are not planned: they have no finite depth"}, None)
    if not K_known:
        rep.focal_px, rep.focal_source, rep.principal_point = None, "none", None

    # ---------------------------------------------------------------- geometry (and the report in its meta)
    rep.pixels = "undistorted" if cam.has_distortion else "raw"
    rep.output_pixels = "undistorted" if (cam.has_distortion and undistorted_output) else "raw"
    tm["estimate"] = tm.get("estimate", 0.0) + (t2 - t1)
    rep.timings_s = dict(tm)
    report = rep.to_dict()
    # The file keeps everything but the timings: same inputs -> same bytes (Makefiles compare outputs).
    file_report = {k: v for k, v in report.items() if k != "timings_s"}
    zeta = "depths Z0, Z1 and g share one unknown scale zeta, fixed so that the median Z0 of the inliers is 1"
    if model.depths == "unobservable":
        zeta = "g = 0 (no observable translation): the depths are unobservable (Z1 = 1) and the image paths do not depend on them"
    meta = {
        "pixels": rep.pixels,
        "output_pixels": rep.output_pixels,
        "camera": cam.as_dict() if K_known else None,
        "zeta_note": zeta,
        "estimation": file_report,
    }
    geom = Geometry(p0_px=P0, p1_px=P1, Z0_rel=Z0, Z1_rel=Z1, G_0_from_1=model.G_0_from_1, g_0_from_1=model.g_0_from_1,
                    image_size=size, fov=fov, ids=tuple(corr.ids[i] for i in kept), K=cam.K if K_known else None, meta=meta)
    return geom, report


def _gray_like(img, ref: np.ndarray) -> np.ndarray:
    """The probe image as gray uint8 of the initial image's size (InputError, exit 3, otherwise)."""
    import cv2

    im = np.asarray(img)
    if im.ndim == 3 and im.shape[2] == 3 and im.dtype == np.uint8:
        im = cv2.cvtColor(im, cv2.COLOR_BGR2GRAY)
    if im.ndim != 2 or im.dtype != np.uint8:
        raise InputError(f"the probe image must be a gray uint8 array, got {im.dtype} {im.shape}")
    if im.shape != ref.shape:
        raise InputError(f"the probe image is {im.shape[1]}x{im.shape[0]}, the initial image {ref.shape[1]}x{ref.shape[0]}",
                         hint="the probe is a third view from the same camera at the same resolution")
    return im


def _rounded(v, digits: int = 4):
    """Floats to ``digits`` significant digits, recursively (numbers in the geometry file: same bytes)."""
    if isinstance(v, dict):
        return {str(k): _rounded(x, digits) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_rounded(x, digits) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(f"{float(v):.{digits}g}") if np.isfinite(v) else None
    return v


def _route_record(checks: dict, extra: dict, keys) -> dict:
    """A calibration-free route's numbers for the report: its checks (rounded) plus ``extra`` (or its ``keys``)."""
    d = {k: extra[k] for k in keys if k in extra} if keys is not None else dict(extra)
    d.update(checks)
    return _rounded(d)


def plan_to_output_pixels(plan, geometry: Geometry):
    """The plan in the pixels it is to be written in (``geometry.meta['output_pixels']``).

    A geometry in raw pixels: ``plan`` unchanged.  Undistorted pixels with ``output_pixels: undistorted``:
    unchanged but for ``info['pixels']``.  Undistorted with raw output (the default with lens distortion):
    ``p_px`` re-distorted with ``meta['camera']`` (what the controller measures), ``fov_full`` the raw sensor
    and ``fov`` the raw sensor after the margins (relaxed to the end points as the planner does), so that
    ``visible`` and ``min_clearance_px`` are raw-pixel numbers; the undistorted planning rectangles are kept
    in ``info['fov_undistorted']`` / ``info['fov_full_undistorted']``.  ``info['pixels']`` says which pixels
    the result holds.  Its velocities (and accelerations) are those of the written pixels
    (:func:`ibvsplan.core.kinematics.remap_pixels`, chain rule through the distortion); normalised coordinates
    stay those of the undistorted pixels.  Needs no cv2 (numpy lens model, :mod:`ibvsplan.core.lens`)."""
    import dataclasses

    from .core.lens import Lens
    from .core.planner import raw_fovs

    meta = geometry.meta or {}
    if meta.get("pixels") != "undistorted" or plan.info.get("pixels") is not None:
        return plan
    info = dict(plan.info)
    lens = Lens.for_raw_output(geometry)
    if lens is None:  # undistorted output asked for (or no distortion): the planning pixels are written
        info["pixels"] = info["fov_pixels"] = "undistorted"
        return dataclasses.replace(plan, info=info)
    full, fov = raw_fovs(lens, plan.margins, plan.fov)
    info["pixels"] = info["fov_pixels"] = "raw"
    info["pixels_note"] = ("u, v re-distorted with meta camera K and dist (what the camera measures); fov, visible and "
                           "clearance in the same raw pixels; G, g and the planning in undistorted pixels")
    info["fov_undistorted"] = plan.fov.as_dict()
    info["fov_full_undistorted"] = plan.fov_full.as_dict()
    info["margins_effective"] = {"left": fov.u_min - full.u_min, "right": full.u_max - fov.u_max,
                                 "top": fov.v_min - full.v_min, "bottom": full.v_max - fov.v_max}
    from .core.kinematics import remap_pixels

    # the rates follow the written (raw) pixels by the chain rule through the distortion
    out = remap_pixels(plan, lens.distort_px, fov=fov, fov_full=full, info=info)
    if plan.visible and not out.visible:  # only where end points forced the planning rectangle past the sensor
        out = dataclasses.replace(out, warnings=tuple(out.warnings) + (
            f"plan is not visible in raw pixels: it comes {-out.min_clearance_px:.2f} px too close to the border "
            "(the undistorted planning rectangle was enlarged past the sensor to contain the end points)",))
    return out


def _bag_kwargs(options: dict) -> dict:
    return {k: options[k] for k in BAG_OPTION_NAMES if options.get(k) is not None}


def geometry_from_inputs(inputs: Sequence[str], **options: Any) -> tuple[Geometry, dict]:
    """Two image files, or one bag, plus the CLI options -> (Geometry, report).

    ``max_pixels`` (option ``--max-pixels``; None = 100 megapixels): images and bag messages above it
    are refused from their header, before decoding.  One input that is not a bag is a usage error.
    """
    import os

    from .errors import UsageError

    max_pixels = options.pop("max_pixels", None)
    opts = dict(ESTIMATION_OPTION_DEFAULTS)
    unknown = [k for k, v in options.items() if k not in opts and k not in BAG_OPTION_NAMES and v is not None]
    if unknown:
        raise TypeError(f"geometry_from_inputs got unexpected option(s) {unknown}")
    opts.update({k: v for k, v in options.items() if v is not None or k in BAG_OPTION_NAMES})
    inputs = [str(i) for i in inputs]
    if len(inputs) not in (1, 2):
        raise UsageError(f"{len(inputs)} inputs given", hint="give INITIAL GOAL image files, or one bag")
    check_route_options(len(inputs) == 1, opts)
    tm: dict[str, float] = {}
    t0 = time.perf_counter()
    camera = None
    probe_img = None
    if len(inputs) == 2:
        from .io.images import read_gray

        img0 = read_gray(inputs[0], "initial image", max_pixels)
        img1 = read_gray(inputs[1], "goal image", max_pixels)
        if opts["probe"] is not None:
            probe = opts["probe"]
            probe_img = read_gray(probe, "probe image", max_pixels) if isinstance(probe, str) or hasattr(probe, "__fspath__") else probe
    else:
        from .io import bags

        if not bags.is_bag(inputs[0]) and not os.path.isdir(inputs[0]):
            raise UsageError(f"one input given and it is not a bag: {inputs[0]}",
                             hint="give two images (INITIAL GOAL) or one bag (.bag, .db3, .mcap or a ROS2 bag folder)")
        pair = bags.read_image_pair(inputs[0], max_pixels=max_pixels, **_bag_kwargs(opts))
        img0, img1, camera = pair.image0, pair.image1, getattr(pair, "camera", None)
        if getattr(pair, "probe", None) is not None:
            probe_img = pair.probe.image
    if opts["camera"] is not None:
        if isinstance(opts["camera"], (str, bytes)) or hasattr(opts["camera"], "__fspath__"):
            from .io.camera_file import load_camera

            camera = load_camera(opts["camera"])
        else:
            camera = opts["camera"]
    matches = opts["matches"]
    if matches is not None and (isinstance(matches, str) or hasattr(matches, "__fspath__")):
        from .io.matches_file import load_matches

        matches = load_matches(matches)
    roi0, roi1 = (parse_roi(r) for r in _per_image(opts["roi"]))
    m0, m1 = _per_image(opts["mask"])
    if m0 is not None or m1 is not None:
        from .io.images import read_mask

        m0 = read_mask(m0, max_pixels) if isinstance(m0, str) else m0
        m1 = read_mask(m1, max_pixels) if isinstance(m1, str) else m1
    inf_roi = parse_infinity_roi(opts["infinity_roi"])
    inf_mask = opts["infinity_mask"]
    if isinstance(inf_mask, str) or hasattr(inf_mask, "__fspath__"):
        from .io.images import read_gray

        inf_mask = read_gray(inf_mask, "infinity mask", max_pixels)
    tm["load"] = time.perf_counter() - t0
    try:
        geom, report = estimate_geometry(
            img0, img1, camera=camera, features=opts["features"], matches=matches, roi0=roi0, roi1=roi1, mask0=m0, mask1=m1,
            points=opts["points"], focal=opts["focal"], principal_point=opts["principal_point"],
            homography_solution=opts["homography_solution"], undistorted_output=bool(opts["undistorted_output"]),
            ransac_px=opts["ransac_px"], motion=opts["motion"], timings=tm, probe=probe_img, infinity_roi=inf_roi,
            infinity_mask=inf_mask)
    except EstimationError as exc:  # the want of K: the hint names `ibvsplan calibrate` with the user's input
        from .estimation.intrinsics import with_calibrate_hint

        raise with_calibrate_hint(exc, inputs, opts.get("topic")) from None
    report["inputs"] = inputs
    geom.meta["estimation"]["inputs"] = inputs
    for key, path in (("probe", opts["probe"]), ("infinity", opts["infinity_mask"])):
        if isinstance(path, str) and key in report:  # the file the route read, beside its numbers
            report[key] = geom.meta["estimation"][key] = {("image" if key == "probe" else "mask"): path, **report[key]}
    if len(inputs) == 1:
        extra = {"topic": getattr(pair, "topic", None), "stamps_ns": [int(s) for s in getattr(pair, "stamps_ns", ()) or ()]}
        if getattr(pair, "probe", None) is not None:
            extra.update(probe_index=int(pair.probe.index), probe_stamp_ns=int(pair.probe.stamp_ns))
        report["bag"] = extra
        geom.meta["estimation"]["bag"] = extra
        for w in getattr(pair, "warnings", None) or ():
            if w not in report["warnings"]:
                report["warnings"].append(w)
    if opts["strict"]:
        # where K did not come from is no doubt about the estimate: the focal's own warnings say that
        doubts = [w for w in report["warnings"] if not w.endswith("no calibration from the bag")]
        if doubts:
            refuse_warned(doubts)
    return geom, report


def refuse_warned(warnings: Sequence[str]) -> None:
    """``--strict``: an estimate that carries any warning (a guessed focal, near-identical views, an ambiguous
    board orientation, a given focal the views contradict, ...) is refused (EstimationError, exit 5)."""
    first = warnings[0].rstrip(".")
    more = f" (and {len(warnings) - 1} more warning(s))" if len(warnings) > 1 else ""
    raise EstimationError(f"refused (--strict): the estimate carries a warning: {first}{more}",
                          hint="remove its cause (the warning says how), or drop --strict to plan with the warning")
