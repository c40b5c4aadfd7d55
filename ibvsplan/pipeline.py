"""Inputs -> Geometry: the front half of the pipeline (images or a bag -> G, g, depths).

Contract used by the ``plan``, ``estimate`` and ``batch`` commands::

    geometry_from_inputs(inputs: list[str], opts: EstimationOptions, frames: FrameSelection | None = None)
        -> tuple[Geometry, EstimationReport]

``inputs`` is two image paths (initial, goal) or one bag path; ``opts`` and ``frames`` are the option bundles
of :mod:`ibvsplan.options` (the CLI builds them).  Returns the Geometry (the report, without its timings, in
``Geometry.meta['estimation']``) and the report.  Raises IbvsplanError subclasses.

In-memory API: ``estimate_geometry(img0, img1, opts) -> (Geometry, EstimationReport)`` (arrays in).  It runs the
stages of ``ibvsplan/estimation/`` (one contract each; README "Estimation"), one call per stage, on one
:class:`_Estimate` (the state they fill in turn), after :func:`resolve_route` has chosen the two-view route::

    images -> 1 correspondences -> 2a prior calibration, undistortion -> 3 motion segmentation
           -> 2b calibration (self-calibration, focal check) -> 4 two-view model (G, g, Z0, Z1)
           -> 5 verification (evidence, neighbour support) -> 6 selection -> report -> Geometry

Pixels: with known lens distortion the matched points are undistorted, the geometry (``p0``, ``p1``, ``fov``) is
in *undistorted* pixels (the pinhole model of the paper) and ``Geometry.pixels == 'undistorted'``;
``Geometry.output_pixels`` says in which pixels plans are to be written (``raw`` by default: what the controller
measures; :func:`ibvsplan.core.pixels.plan_to_output_pixels` re-distorts a plan), and ``Geometry.camera`` holds K
and the distortion coefficients.  Without distortion both are ``raw``.

Old API, kept for one release (DeprecationWarning): ``estimate_geometry(img0, img1, **keywords)`` (``camera``,
``features``, ``roi0``, ``roi1``, ``mask0``, ``mask1``, ``points``, ...) and ``geometry_from_inputs(inputs,
**options)`` (the CLI's option names); both return (Geometry, report dict) as before.
"""

from __future__ import annotations

import dataclasses
import os
import time
import warnings as _warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .core.pixels import plan_to_output_pixels  # moved to core/pixels.py: re-exported for one release
from .errors import EstimationError, InputError, UsageError
from .options import (BAG_OPTION_NAMES, EstimationOptions, FrameSelection, check_usage, options_from_kwargs,
                      parse_infinity_roi, parse_points, parse_roi)
from .options import parse_features as check_features
from .types import FOV, Geometry

__all__ = ["geometry_from_inputs", "estimate_geometry", "resolve_route", "Route", "plan_to_output_pixels",
           "far_flags", "refuse_warned", "parse_roi", "parse_points", "parse_infinity_roi", "check_features",
           "check_route_options", "ESTIMATION_OPTION_DEFAULTS", "BAG_OPTION_NAMES"]

#: every keyword of the old ``geometry_from_inputs(inputs, **options)`` with its default (as the CLI passed it);
#: kept for one release: the defaults live in :class:`ibvsplan.options.EstimationOptions`
ESTIMATION_OPTION_DEFAULTS: dict[str, Any] = {k: v for k, v in EstimationOptions().as_kwargs().items()
                                              if k != "max_pixels"}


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
    """Old form of :func:`ibvsplan.options.check_usage` (a dict of the CLI's option names); kept for one release."""
    _deprecated("check_route_options(bag, options)", "ibvsplan.options.check_usage(opts, frames, bag=...)")
    check_usage(*options_from_kwargs(options), bag=bag)


def _deprecated(old: str, new: str) -> None:
    _warnings.warn(f"{old} is deprecated (one release): use {new}", DeprecationWarning, stacklevel=3)


# ------------------------------------------------------------------------------------------ the two-view route
@dataclass(frozen=True)
class Route:
    """The two-view route of one estimate (:func:`resolve_route`): its ``name`` in the registry
    (``ibvsplan.estimation.registry.TWO_VIEW_ROUTES``), whether it uses the calibration stage's K (``needs_K``),
    the probe image (gray, the initial image's size; probe route from images) and the caller's route options."""

    name: str
    needs_K: bool
    probe: np.ndarray | None = None
    options: dict = field(default_factory=dict)


def resolve_route(opts: EstimationOptions, img0: np.ndarray, route: str | None = None,
                  route_options: dict | None = None, *, corr=None, K_given: bool = False) -> Route:
    """The route of an estimate: ``route`` if given (an in-memory caller's choice), else what the options and the
    correspondences select: a probe image -> ``probe``; a far region (``infinity_roi`` / ``infinity_mask``) ->
    ``infinity``; a target's corners with its geometry (``corr.target_xyz``: a target named by ``--features`` or
    found by ``auto``) and a K given (``K_given``: file, bag CameraInfo, ``--focal``) -> ``target`` (the motion from
    the target's geometry, ``estimation.target_pose``; an uncalibrated target takes ``essential``'s homography,
    where the focal check judges it); else the calibrated route ``essential``.  UsageError (exit 2) for
    contradicting choices; InputError (exit 3) for a probe image or a far region that does not fit the initial
    image ``img0`` (gray (H, W)).

    The pipeline asks twice: before stage 1 (``corr`` None: the probe route matches three views, a far region is
    checked before any matching) and once the correspondences and the prior calibration are known (stage 2a)."""
    from .estimation.routes import route_needs_K

    if route is None and corr is not None and K_given and getattr(corr, "target_xyz", None) is not None \
            and opts.probe is None and not opts.far_given:
        return Route("target", route_needs_K("target"), None, dict(route_options or {}))
    name = route or "essential"
    probe = opts.probe
    if probe is not None or name == "probe":
        if name not in ("essential", "probe") or opts.far_given:
            raise UsageError("a probe image selects the probe route: give no other route and no far region")
        name = "probe"
        if probe is not None:
            probe = _gray_like(probe, img0)
    elif opts.far_given:
        if name not in ("essential", "infinity"):
            raise UsageError("a far region (infinity_roi / infinity_mask) selects the infinity route: give no other route")
        if opts.motion == "moving":
            raise UsageError("--motion moving does not apply with points at infinity", hint="use auto or all")
        _check_far_region((img0.shape[1], img0.shape[0]), opts.infinity_roi, opts.infinity_mask)  # before matching
        name = "infinity"
    elif name == "infinity":
        raise UsageError("the infinity route needs a far region", hint="give --infinity-roi X,Y,W,H or --infinity-mask MASK.png")
    return Route(name, route_needs_K(name), probe, dict(route_options or {}))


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


# ------------------------------------------------------------------------------------------ the stages
@dataclass
class _Estimate:
    """One estimate's state, filled by the stage functions below in turn (each reads what the ones before set).

    Pixels: ``p0u``, ``p1u`` (n, 2) ideal (undistorted) pixels of the correspondences ``corr`` (``p2u``: the probe
    view's, ``far``: (n,) far flags of the infinity route); ``kept``: indices into ``corr`` of the planned points
    (``sel.index`` into the model's inliers).  ``warnings`` collects the stages' warnings in order."""

    opts: EstimationOptions
    route: Route
    size: tuple[int, int]
    thr: float
    tm: dict
    warnings: list = field(default_factory=list)
    corr: Any = None
    p2r: np.ndarray | None = None
    far: np.ndarray | None = None
    prior: Any = None
    p0u: np.ndarray | None = None
    p1u: np.ndarray | None = None
    p2u: np.ndarray | None = None
    seg: Any = None
    cal: Any = None
    config: Any = None
    model: Any = None
    ver: Any = None
    fsens: Any = None
    fov: FOV | None = None
    sel: Any = None
    kept: np.ndarray | None = None

    @property
    def chosen(self) -> np.ndarray:
        """Indices into ``corr`` of the matches of the chosen motion (stage 3)."""
        return self.seg.chosen

    @property
    def static(self) -> bool:
        return self.seg.decision == "static"

    @property
    def natural(self) -> bool:
        """Natural features (descriptor matches), not target corners or a matches file."""
        return self.corr.kind in ("sift", "orb")

    @property
    def K_known(self) -> bool:
        """A K is written: the route used one, or one was given (file, bag CameraInfo, --focal)."""
        return self.route.needs_K or self.prior is not None


def _stage_correspondences(e: _Estimate, img0: np.ndarray, img1: np.ndarray, given=None) -> None:
    """1: matched raw pixels (``given``: ready ``Correspondences``); with a probe, tracks in three views."""
    from .estimation.correspondences import find_correspondences, find_tracks

    o = e.opts
    (r0, r1), (m0, m1) = o.roi, o.mask
    if given is not None:
        e.corr = given
        if e.route.name == "probe":
            e.p2r = np.asarray(e.route.options.get("p2_px"), np.float64).reshape(-1, 2)
    elif e.route.name == "probe":
        e.corr, e.p2r = find_tracks(img0, img1, e.route.probe, o.features, o.matches, r0, r1, m0, m1, timings=e.tm)
    else:
        e.corr = find_correspondences(img0, img1, o.features, o.matches, r0, r1, m0, m1, timings=e.tm)
    if e.route.name == "infinity":
        e.far = far_flags(e.corr.p0_px, e.size, o.infinity_roi, o.infinity_mask)


def _stage_ideal_pixels(e: _Estimate) -> None:
    """2a: the calibration known beforehand (file, bag, options) and the ideal pixels it gives."""
    from .estimation.calibration import prior_camera

    o = e.opts
    e.prior, warns = prior_camera(o.camera, o.focal, o.principal_point, e.size)
    e.warnings += list(e.corr.stats.get("warnings", [])) + list(warns)
    if o.matches is not None and e.route.name != "probe" and getattr(o.matches, "p2_px", None) is not None:
        e.warnings.append("the matches file's u2,v2 columns (probe points) are not used: give --probe PROBE (or "
                          "--probe-index I for a bag) for the probe route")
    undist = e.prior.undistort_px if e.prior is not None else (lambda q: np.asarray(q, np.float64).copy())
    e.p0u, e.p1u = undist(e.corr.p0_px), undist(e.corr.p1_px)
    e.p2u = undist(e.p2r) if e.p2r is not None else None
    imaged = np.isfinite(e.p0u).all(1) & np.isfinite(e.p1u).all(1)  # NaN: beyond the fold of the lens model
    if e.p2u is not None:
        imaged &= np.isfinite(e.p2u).all(1)
    if not imaged.all():
        e.corr, e.p0u, e.p1u = e.corr.subset(imaged), e.p0u[imaged], e.p1u[imaged]
        e.p2u = None if e.p2u is None else e.p2u[imaged]
        e.far = None if e.far is None else e.far[imaged]
        e.warnings.append(f"{int((~imaged).sum())} match(es) where the lens distortion model folds over (imaged by no "
                          "ray) were dropped")


def _stage_motion(e: _Estimate) -> None:
    """3: which matches move together.  Points at infinity: the camera moves in a static world (the far structure
    is part of it), so every match follows one motion (the route's RANSAC drops the others)."""
    from .estimation.camera import coarse_camera
    from .estimation.motion import segment_motions

    o = e.opts
    K_hint = e.prior.K if e.prior is not None else coarse_camera(e.size, None, o.principal_point).K
    e.seg = segment_motions(e.p0u, e.p1u, e.size, K_hint, "all" if e.route.name == "infinity" else o.motion,
                            ransac_px=e.thr, segment=e.natural or (o.motion == "moving" and not e.corr.exact))


def _stage_calibration(e: _Estimate) -> None:
    """2b: self-calibration, or a check of the given focal, on the chosen matches.  A K-free route needs none: a
    given K is only used to undistort (2a) and for the camera path; without one, no K."""
    from .estimation.calibration import Calibration, calibrate
    from .estimation.camera import coarse_camera

    c, pp, name = e.chosen, e.opts.principal_point, e.route.name
    if e.route.needs_K:
        e.cal = calibrate(e.p0u[c], e.p1u[c], e.prior, e.size, pp, check_focal=not e.corr.exact and not e.static,
                          self_calibrate=not e.static)
    elif e.prior is not None:
        e.cal = Calibration(e.prior, "calibrated", True, f"not attempted: the {name} route finds G without K")
    else:
        e.cal = Calibration(coarse_camera(e.size, None, pp, source="none"), "coarse-guess", False,
                            f"not attempted: the {name} route finds G without K")
    e.warnings += list(e.cal.warnings)


def _stage_two_view(e: _Estimate) -> None:
    """4: the two-view model by the route, with one :class:`RouteConfig` for every call of this estimate."""
    from .estimation.calibration import coarse_guess
    from .estimation.routes import RouteConfig, two_view_model

    c = e.chosen
    extra = dict(e.route.options)
    if e.p2u is not None:
        extra["p2_px"] = e.p2u[c]
    if e.far is not None:
        extra["far_mask"] = e.far[c]
    if e.route.name == "target" and e.corr.target_xyz is not None:  # the target's geometry of the chosen corners
        extra.update(target_xyz=e.corr.target_xyz[c], target_group=e.corr.target_group[c])
    if not e.route.needs_K:
        extra.setdefault("image_size", e.size)
    e.config = RouteConfig(homography_solution=e.opts.homography_solution, ransac_px=e.thr, exact=e.corr.exact,
                           static=e.static, extra=extra)
    e.model = two_view_model(e.p0u[c], e.p1u[c], e.cal, e.route.name, e.config)
    if e.cal.method == "self-calibrated" and e.model.model == "homography":
        # a plane's homography does not determine the focal: pycolmap's shared-focal solver does not always flag
        # the plane (few matches), and its focal then bends G (ViSP chessboard, SIFT: 257 px for 608, 8.7 deg off)
        e.cal = coarse_guess(e.size, e.opts.principal_point, f"the scene is planar (the homography model was chosen): "
                             f"the self-calibrated focal {e.cal.camera.fx:.0f} px is not determined by a plane")
        e.warnings += list(e.cal.warnings)
        e.model = two_view_model(e.p0u[c], e.p1u[c], e.cal, e.route.name, e.config)


def _stage_verification(e: _Estimate) -> None:
    """5: evidence and neighbour support (refit: the same route on a subset, for the rotation's stability; the
    K-free routes have no R to compare, their own checks stand for it: the probe's G uncertainty, the far
    homography's evidence); 5b with a coarse guess: does the answer depend on the focal the views do not fix?"""
    from .estimation.routes import two_view_model
    from .estimation.verification import verify

    c, cal, thr = e.chosen, e.cal, e.thr
    refit_config = dataclasses.replace(e.config, static=False)

    def refit(q0, q1):
        return two_view_model(q0, q1, cal, e.route.name, refit_config)

    e.ver = verify(e.model, e.p0u[c], e.p1u[c], e.size, kind=e.corr.kind, exact=e.corr.exact, ransac_px=thr,
                   matches_total=e.corr.n, refit=refit if e.route.needs_K else None)
    if e.route.needs_K and cal.method == "coarse-guess" and not e.static:
        from .estimation.calibration import focal_sensitivity

        e.fsens = focal_sensitivity(e.model, e.p0u[c], e.p1u[c], cal.camera.K, e.size,
                                    max(thr, 3.0) if e.corr.exact else thr)
        if e.fsens.verdict == "dependent":
            from .estimation.intrinsics import calibrate_hint

            # the hint names `ibvsplan calibrate`; geometry_from_inputs puts the user's inputs in it
            raise EstimationError(e.fsens.message(), hint=calibrate_hint())


def _stage_selection(e: _Estimate) -> None:
    """6: the points to plan for, inside the field of view (the undistorted sensor with lens distortion)."""
    from .estimation.features import RATIO
    from .estimation.selection import select

    c, cam, model = e.chosen, e.cal.camera, e.model
    if cam.has_distortion:
        r = cam.undistorted_fov()
        if r is not None:
            e.fov = FOV(*r)
            inside = e.fov.contains(e.p0u[c][model.inliers], tol=0.0) & e.fov.contains(e.p1u[c][model.inliers], tol=0.0)
            if not inside.all():
                e.warnings.append(f"{int((~inside).sum())} inlier(s) outside the undistorted field of view were not used")
    e.sel = select(model, e.ver, e.p0u[c], e.p1u[c], e.opts.points, e.size, e.fov,
                   score=None if e.corr.score is None else e.corr.score[c], ratio_threshold=RATIO if e.natural else None)
    e.kept = c[model.inliers[e.sel.index]]  # into the correspondences


def _stage_report(e: _Estimate):
    """The report: the stages' outputs and warnings (``ibvsplan.estimation.report.assemble_report``), the route's
    own record, and where K did not come from."""
    from .estimation.report import assemble_report

    if not e.route.needs_K and e.prior is not None:
        # the given K is not used for G: G checks it (K^-1 G K must be a rotation), for the camera path's sake
        from .estimation.calibration import check_focal_against_G

        chk, w = check_focal_against_G(e.model.G_0_from_1, e.prior, e.size, e.model.theta_deg,
                                       e.model.checks.get("G_rel_std"))
        e.cal = dataclasses.replace(e.cal, focal_check=chk)
        e.warnings += list(w)
    res = e.model.residual_px[e.sel.index]
    rep = assemble_report(str(e.opts.features), e.corr, e.cal, e.seg, e.model, e.ver, e.p0u[e.kept], e.p1u[e.kept],
                          res, e.size, e.thr, e.warnings)
    if e.fsens is not None:
        rep.focal_sensitivity = e.fsens.as_dict()
    if e.route.name == "probe":
        rep.probe = _route_record(e.model.checks, e.corr.stats, ("keypoints_probe", "matches_initial_goal",
                                                                 "matches_initial_probe", "tracks"))
    elif e.route.name == "target":  # the target's own pose: how well it fixes the rotation (estimation.target_pose)
        rep.target.update({f"pose_{k}": v for k, v in e.model.checks.items()})
    elif e.route.name == "infinity":
        roi = e.opts.infinity_roi
        rep.infinity = _route_record(e.model.checks, {
            "region": ("roi " + ",".join(f"{v:g}" for v in roi)) if roi is not None else "mask",
            "far_planned": 0,
            "note": "the far matches fix G (their homography) and are not planned: they have no finite depth"}, None)
    if not e.K_known:
        rep.focal_px, rep.focal_source, rep.principal_point = None, "none", None
    rep.pixels = "undistorted" if e.cal.camera.has_distortion else "raw"
    rep.output_pixels = "undistorted" if (e.cal.camera.has_distortion and e.opts.undistorted_output) else "raw"
    return rep


def _geometry(e: _Estimate, rep) -> Geometry:
    """The Geometry of a finished estimate, the report (without its timings: same inputs -> same bytes, Makefiles
    compare outputs) in its meta."""
    cam, kept, sel = e.cal.camera, e.kept, e.sel.index
    zeta = "depths Z0, Z1 and g share one unknown scale zeta, fixed so that the median Z0 of the inliers is 1"
    if e.model.depths == "unobservable":
        zeta = "g = 0 (no observable translation): the depths are unobservable (Z1 = 1) and the image paths do not depend on them"
    return Geometry(p0_px=e.p0u[kept], p1_px=e.p1u[kept], Z0_rel=e.model.Z0_rel[sel], Z1_rel=e.model.Z1_rel[sel],
                    G_0_from_1=e.model.G_0_from_1, g_0_from_1=e.model.g_0_from_1, image_size=e.size, fov=e.fov,
                    ids=tuple(e.corr.ids[i] for i in kept), camera=cam if e.K_known else None,
                    pixels=rep.pixels, output_pixels=rep.output_pixels,
                    meta={"zeta_note": zeta, "estimation": rep.to_dict(timings=False)})


# ------------------------------------------------------------------------------------------ the drivers
def estimate_geometry(img0: np.ndarray, img1: np.ndarray, opts: "EstimationOptions | None" = None, *,
                      correspondences=None, route: str | None = None, route_options: dict | None = None,
                      timings: dict | None = None, **old_keywords: Any):
    """Estimate the planner's geometry from two gray uint8 images (initial, goal) -> (Geometry, EstimationReport).

    ``opts``: the estimation options (:class:`ibvsplan.options.EstimationOptions`) with what they name in memory:
    ``camera`` a CameraModel or None (self-calibrate), ``matches`` (p0_px, p1_px[, ids]) raw pixels or a
    ``Matches`` (``.p2_px``: the probe view's points), ``mask`` arrays, ``probe`` a gray uint8 image (the initial
    camera translated without rotating: the ``probe`` route), ``infinity_mask`` a uint8 (H, W) array (non-zero =
    far: the ``infinity`` route, as ``infinity_roi``).  ``correspondences``: a ready ``Correspondences`` (skips
    stage 1); ``route``: a two-view route by name (``ibvsplan.estimation.registry.TWO_VIEW_ROUTES``; default: what
    the options select, :func:`resolve_route`), ``route_options`` its extra keywords; ``timings``: a dict the
    stages add their seconds to.  The report is also ``Geometry.meta['estimation']`` (without the timings).

    Old form (one release, DeprecationWarning): ``estimate_geometry(img0, img1, camera=None, features="auto", ...,
    roi0, roi1, mask0, mask1, ...)`` returns (Geometry, report dict).
    """
    if not isinstance(opts, EstimationOptions):
        return _estimate_geometry_old(img0, img1, opts, old_keywords, correspondences=correspondences, route=route,
                                      route_options=route_options, timings=timings)
    if old_keywords:
        raise TypeError(f"estimate_geometry() got unexpected keyword(s) {sorted(old_keywords)} with an EstimationOptions")
    e, rep = _estimate(img0, img1, opts, correspondences, route, route_options, timings)
    return _geometry(e, rep), rep


def _estimate(img0, img1, opts: EstimationOptions, correspondences=None, route=None, route_options=None,
              timings=None):
    """Every stage, in order, on one :class:`_Estimate` -> (the estimate, its report)."""
    import cv2

    # Every RANSAC is seeded where it runs; this also pins anything OpenCV draws elsewhere (same input ->
    # same bytes, in-process and across runs).
    cv2.setRNGSeed(0)
    tm = timings if timings is not None else {}
    img0, img1 = _gray_pair(img0, img1)
    thr = opts.ransac_px if opts.ransac_px is not None else _default_ransac_px()
    e = _Estimate(opts, resolve_route(opts, img0, route, route_options), (img0.shape[1], img0.shape[0]), thr, tm)
    _stage_correspondences(e, img0, img1, correspondences)   # 1
    t1 = time.perf_counter()
    _stage_ideal_pixels(e)                                    # 2a
    e.route = resolve_route(opts, img0, route, route_options, corr=e.corr, K_given=e.prior is not None)
    _stage_motion(e)                                          # 3
    _stage_calibration(e)                                     # 2b
    _stage_two_view(e)                                        # 4
    _stage_verification(e)                                    # 5
    _stage_selection(e)                                       # 6
    t2 = time.perf_counter()
    rep = _stage_report(e)
    tm["estimate"] = tm.get("estimate", 0.0) + (t2 - t1)
    rep.timings_s = dict(tm)
    return e, rep


def _default_ransac_px() -> float:
    from .estimation.registry import RANSAC_PX

    return RANSAC_PX


def geometry_from_inputs(inputs: Sequence[str], opts: "EstimationOptions | None" = None,
                         frames: "FrameSelection | None" = None, **old_options: Any):
    """Two image files, or one bag, and the option bundles -> (Geometry, EstimationReport).

    Reads the images (or the bag's frames, picked by ``frames``) and every file an option names (calibration,
    matches, masks, probe, far mask), then :func:`estimate_geometry`.  ``opts.max_pixels`` (``--max-pixels``;
    None = 100 megapixels): images and bag messages above it are refused from their header, before decoding.
    One input that is not a bag, or options that contradict each other or the input kind, are usage errors;
    ``opts.strict`` refuses an estimate with a warning (exit 5).  The report records the inputs, the files the
    routes read and, for a bag, its topic and frame times (``EstimationReport.bag``).

    Old form (one release, DeprecationWarning): ``geometry_from_inputs(inputs, **options)`` with the CLI's option
    names returns (Geometry, report dict).
    """
    if not isinstance(opts, EstimationOptions):
        if opts is not None or frames is not None:
            raise TypeError("geometry_from_inputs(inputs, opts, frames): opts must be an EstimationOptions")
        _deprecated("geometry_from_inputs(inputs, **options)", "geometry_from_inputs(inputs, EstimationOptions(...), "
                    "FrameSelection(...))")
        geom, rep = geometry_from_inputs(inputs, *options_from_kwargs(old_options))
        return geom, rep.to_dict()
    if old_options:
        raise TypeError(f"geometry_from_inputs() got unexpected keyword(s) {sorted(old_options)} with an EstimationOptions")
    frames = frames if frames is not None else FrameSelection()
    inputs = [str(i) for i in inputs]
    if len(inputs) not in (1, 2):
        raise UsageError(f"{len(inputs)} inputs given", hint="give INITIAL GOAL image files, or one bag")
    if len(inputs) == 2:
        _check_two_images(inputs)
    check_usage(opts, frames, bag=len(inputs) == 1)
    tm: dict[str, float] = {}
    t0 = time.perf_counter()
    img0, img1, pair, in_memory = _read_inputs(inputs, opts, frames)
    tm["load"] = time.perf_counter() - t0
    try:
        e, rep = _estimate(img0, img1, in_memory, timings=tm)
    except EstimationError as exc:  # a refusal for want of K: its hint names `ibvsplan calibrate` with these inputs
        from .estimation.intrinsics import with_calibrate_hint

        raise with_calibrate_hint(exc, inputs, frames.topic) from None
    _record_inputs(rep, inputs, opts, pair)
    geom = _geometry(e, rep)
    if opts.strict:
        # where K did not come from is no doubt about the estimate: the focal's own warnings say that
        doubts = [w for w in rep.warnings if not w.endswith("no calibration from the bag")]
        if doubts:
            refuse_warned(doubts)
    return geom, rep


def _check_two_images(inputs: list[str]) -> None:
    """Two inputs are the initial and goal images: a bag among them is a usage error (exit 2), not an image that
    cannot be read."""
    from .io import bags

    given = [i for i in inputs if bags.is_bag(i)]
    if given:
        what = f"{given[0]} is a bag" if len(given) == 1 else "both inputs are bags"
        raise UsageError(f"two inputs given and {what}",
                         hint="give two images or one bag (INITIAL GOAL image files, or BAG alone)")


def _is_path(v) -> bool:
    return isinstance(v, (str, bytes)) or hasattr(v, "__fspath__")


def _read_inputs(inputs: list[str], opts: EstimationOptions, frames: FrameSelection):
    """The images (two files, or the frames of one bag) and the files the options name, read in this order ->
    (img0, img1, the bag's ImagePair or None, ``opts`` with every file replaced by what it holds)."""
    mp = opts.max_pixels
    pair, camera, probe = None, None, opts.probe
    if len(inputs) == 2:
        from .io.images import read_gray

        img0 = read_gray(inputs[0], "initial image", mp)
        img1 = read_gray(inputs[1], "goal image", mp)
        if probe is not None and _is_path(probe):
            probe = read_gray(probe, "probe image", mp)
    else:
        from .io import bags

        if not bags.is_bag(inputs[0]) and not os.path.isdir(inputs[0]):
            raise UsageError(f"one input given and it is not a bag: {inputs[0]}",
                             hint="give two images (INITIAL GOAL) or one bag (.bag, .db3, .mcap or a ROS2 bag folder)")
        pair = bags.read_image_pair(inputs[0], max_pixels=mp, **frames.bag_kwargs())
        img0, img1, camera = pair.image0, pair.image1, getattr(pair, "camera", None)
        if getattr(pair, "probe", None) is not None:
            probe = pair.probe.image
    if opts.camera is not None:
        camera = _load_camera(opts.camera)
    matches = opts.matches
    if matches is not None and _is_path(matches):
        from .io.matches_file import load_matches

        matches = load_matches(matches)
    masks = opts.mask
    if any(m is not None for m in masks):
        from .io.images import read_mask

        masks = tuple(read_mask(m, mp) if isinstance(m, str) else m for m in masks)
    far_mask = opts.infinity_mask
    if far_mask is not None and _is_path(far_mask):
        from .io.images import read_gray

        far_mask = read_gray(far_mask, "infinity mask", mp)
    return img0, img1, pair, opts.replace(camera=camera, matches=matches, mask=masks, probe=probe,
                                          infinity_mask=far_mask)


def _load_camera(camera):
    if not _is_path(camera):
        return camera  # a CameraModel already
    from .io.camera_file import load_camera

    return load_camera(camera)


def _record_inputs(rep, inputs: list[str], opts: EstimationOptions, pair) -> None:
    """The report's record of the inputs: their paths, the files the routes read, a bag's topic and frame times
    (and its reader's warnings)."""
    from .estimation.report import BagFrames

    rep.inputs = inputs
    if isinstance(opts.probe, str):
        rep.probe_image = opts.probe
    if isinstance(opts.infinity_mask, str):
        rep.infinity_mask_file = opts.infinity_mask
    if pair is None:
        return
    probe = getattr(pair, "probe", None)
    rep.bag = BagFrames(getattr(pair, "topic", None), tuple(getattr(pair, "stamps_ns", ()) or ()),
                        None if probe is None else int(probe.index), None if probe is None else int(probe.stamp_ns))
    for w in getattr(pair, "warnings", None) or ():
        if w not in rep.warnings:
            rep.warnings.append(w)


#: the keywords of the old ``estimate_geometry`` that are estimation options (-> EstimationOptions fields)
_OLD_ESTIMATE_KEYWORDS = ("features", "matches", "points", "focal", "principal_point", "homography_solution",
                          "undistorted_output", "ransac_px", "motion", "probe", "infinity_roi", "infinity_mask")


def _estimate_geometry_old(img0, img1, camera, keywords: dict, **extra):
    """``estimate_geometry(img0, img1, camera=None, features=..., roi0=..., ...)`` (one release): the old keywords
    mapped onto EstimationOptions; returns (Geometry, report dict) as before."""
    _deprecated("estimate_geometry(img0, img1, **keywords)", "estimate_geometry(img0, img1, EstimationOptions(...))")
    kw = dict(keywords)
    camera = kw.pop("camera", camera)
    roi = (kw.pop("roi0", None), kw.pop("roi1", None))
    mask = (kw.pop("mask0", None), kw.pop("mask1", None))
    unknown = sorted(k for k in kw if k not in _OLD_ESTIMATE_KEYWORDS)
    if unknown:
        raise TypeError(f"estimate_geometry() got unexpected keyword(s) {unknown}")
    opts = EstimationOptions(camera=camera, roi=roi, mask=mask, **kw)
    geom, rep = estimate_geometry(img0, img1, opts, **extra)
    return geom, rep.to_dict()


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


def refuse_warned(warnings: Sequence[str]) -> None:
    """``--strict``: an estimate that carries any warning (a guessed focal, near-identical views, an ambiguous
    board orientation, a given focal the views contradict, ...) is refused (EstimationError, exit 5)."""
    first = warnings[0].rstrip(".")
    more = f" (and {len(warnings) - 1} more warning(s))" if len(warnings) > 1 else ""
    raise EstimationError(f"refused (--strict): the estimate carries a warning: {first}{more}",
                          hint="remove its cause (the warning says how), or drop --strict to plan with the warning")
