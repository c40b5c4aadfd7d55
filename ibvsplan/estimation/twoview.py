"""Two-view geometry for the planner: G = K R K^-1, g = K t and depths up to one scale zeta.

Frames (paper eq. 2-3): frame 0 = initial camera, frame 1 = goal camera,
``x0 = R_0_from_1 x1 + t_0_from_1`` and ``Z0 p0 = G Z1 p1 + g``.  OpenCV's
``recoverPose(E, pts_a, pts_b)`` returns ``x_b = R x_a + t``; we pass the goal
points as ``pts_a`` and the initial points as ``pts_b`` so its (R, t) *is*
(R_0_from_1, t_0_from_1) (likewise the homography is estimated goal -> initial).

Input points are ideal (undistorted) pixels, OpenCV convention, with a K.

Model choice (documented rule):

1. Fewer than 8 correspondences, or the homography explains at least
   ``PLANAR_RATIO`` (85 %) of the essential-matrix inliers: the views are related by a
   homography (planar scene or pure rotation).
   a. If the homography is a pure rotation (``_rotation_only``: with a trusted K the
      best rotation transfers the points within ``ROTATION_TRANSFER_PX``; without a trusted K,
      the normalised homography has unit-modulus eigenvalues and is not a shear), depths are
      unobservable: ``g = 0`` with a warning, ``G = H`` (calibration free), Z1 = 1.
   b. Otherwise a planar scene: decompose H (cv2.decomposeHomographyMat), keep the physically
      valid solutions (all points in front of both cameras: two remain in general) and order
      them by the rule *the goal camera faces the plane* (largest |n_z| of the plane normal in
      the goal frame, the usual IBVS goal view); ``homography_solution`` = "auto" or 1 takes
      the first, 2 the other.  Both are reported, and the ambiguity is a warning.
   Also planar: a homography explains ``PLANAR_RATIO`` of the essential inliers' count within
   ``NOISY_PLANE_FACTOR`` x the threshold (noisy wide-baseline matches of a plane: the 2-D transfer error
   admits fewer matches than the 1-D epipolar one at the same threshold; relief does not go away at 3x).
2. Otherwise an essential matrix (MAGSAC), relative pose, triangulation with cheirality.
   If the triangulated inliers lie on one plane (median off-plane distance below
   ``PLANE_REL_TOL`` of the depth, or below the triangulation noise when that is at most
   4 x ``PLANE_REL_TOL``), the scene is planar after
   all (an essential matrix always fits a plane, and its 1-D error often admits more matches
   than the homography's 2-D one): go to 1.
   If the median triangulation angle is below ``MIN_PARALLAX_DEG``, depths are unobservable:
   ``g = 0`` with a warning (G from the rotation).

Scale: zeta is fixed so that the median initial depth Z0 of the inliers is 1.

This module is the calibrated route ``essential`` of the two-view registry (``registry``: the contract
``TwoViewModel``, re-exported here with ``two_view_model`` and ``register_route`` for older imports).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import EstimationError
from .geometry import homog as _h
from .geometry import rotation_angle_deg
from .geometry import transfer as _transfer
from .geometry import translation_effect_px as _translation_effect_px
from .registry import (K_FREE_ROUTES, RANSAC_PX, TWO_VIEW_ROUTES, RouteConfig, TwoViewModel, register_route,
                       route_needs_K, two_view_model)

__all__ = ["TwoViewResult", "estimate_two_view", "PLANAR_RATIO", "MIN_PARALLAX_DEG", "RANSAC_PX", "rotation_angle_deg",
           "TwoViewModel", "two_view_model", "register_route", "TWO_VIEW_ROUTES", "TRANSLATION_PX", "route_needs_K",
           "K_FREE_ROUTES", "RouteConfig"]

PLANAR_RATIO = 0.85
MIN_PARALLAX_DEG = 0.5
#: triangulated points whose median off-plane distance is below this fraction of their depth
#: (or below the triangulation noise, 2 x threshold/f / parallax) make the scene planar
PLANE_REL_TOL = 0.005
ROTATION_TRANSFER_PX = 1.0
EIG_UNIT_TOL = 0.01
MIN_INLIERS_E = 8
MIN_INLIERS_H = 4
FEW_INLIERS = 30
#: planar after all when a homography explains PLANAR_RATIO of the E inliers within this x the threshold
NOISY_PLANE_FACTOR = 3.0
#: a translation that moves no inlier by more than this (px, beyond the rotation G) is unobservable: g = 0
TRANSLATION_PX = 1.0
#: recoverPose's cheirality test counts points up to this depth (in baselines): in effect no cap (far points
#: are inliers of the rotation; the triangulation below and the parallax test judge their depths)
CHEIRALITY_MAX_DEPTH = 1e9


@dataclass
class TwoViewResult:
    model: str                      # "essential" | "homography" | "rotation"
    R_0_from_1: np.ndarray
    t_0_from_1: np.ndarray          # scaled with zeta (zeros for "rotation")
    G_0_from_1: np.ndarray
    g_0_from_1: np.ndarray
    inliers: np.ndarray             # indices into the input arrays
    Z0_rel: np.ndarray              # per inlier
    Z1_rel: np.ndarray
    residual_px: np.ndarray         # per inlier: reprojection (essential) or transfer (homography) error
    theta_deg: float
    num_inliers_E: int = 0
    num_inliers_H: int = 0
    parallax_deg: float | None = None
    homography_solutions: list = field(default_factory=list)
    homography_choice: int | None = None
    warnings: list = field(default_factory=list)


def _polar(M):
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1, 1, -1]) @ Vt
    return R


def _normalise_det(H):
    d = np.linalg.det(H)
    return H / np.cbrt(d)


def _rotation_only(H, K, K_trusted, p0, p1, thr_px) -> tuple[bool, np.ndarray | None, str]:
    """Is the homography goal->initial a pure rotation?  Returns (yes, R or None, why)."""
    Hn = _normalise_det(H)
    Ki = np.linalg.inv(K)
    if K_trusted:
        R = _polar(Ki @ Hn @ K)
        err = np.linalg.norm(_transfer(K @ R @ Ki, p1) - p0, axis=1)
        med = float(np.median(err))
        return med <= max(ROTATION_TRANSFER_PX, 0.7 * thr_px), R, f"rotation-only transfer error {med:.2f} px"
    lam = np.linalg.eigvals(Hn)
    dev = float(np.max(np.abs(np.abs(lam) - 1.0)))
    th = np.degrees(np.arccos(np.clip((np.trace(Hn).real - 1) / 2, -1, 1)))
    shear = float(np.linalg.norm(Hn - np.eye(3)))
    ok = dev < EIG_UNIT_TOL and (th > 3.0 or shear < 0.02)
    return ok, None, f"eigenvalue modulus deviation {dev:.3g}"


def _homography_solutions(H, K, p0, p1):
    """Physically valid decompositions of H (goal->initial): list of dicts sorted by the choice rule."""
    import cv2

    n_sol, Rs, ts, ns = cv2.decomposeHomographyMat(H, K)
    Ki = np.linalg.inv(K)
    m1 = _h(p1) @ Ki.T
    sols = []
    for R, t, nrm in zip(Rs, ts, ns):
        R = np.asarray(R, float)
        t = np.asarray(t, float).ravel()
        nrm = np.asarray(nrm, float).ravel()
        den = m1 @ nrm
        # a point on the plane's horizon (den = 0) has no finite depth: it counts as "not in front"
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            Z1 = np.where(np.abs(den) > 1e-12, 1.0 / np.where(den == 0, 1.0, den), np.inf)
            X1 = m1 * Z1[:, None]
            Z0 = (X1 @ R.T + t)[:, 2]
        front = np.isfinite(Z1) & np.isfinite(Z0) & (Z1 > 0) & (Z0 > 0)
        sols.append(dict(R=R, t=t, n=nrm, Z1=Z1, Z0=Z0, front=float(front.mean())))
    valid = [s for s in sols if s["front"] >= 0.95]
    if not valid:
        best = max(s["front"] for s in sols) if sols else 0.0
        valid = [s for s in sols if s["front"] >= best - 1e-9 and best > 0.5]
    # Duplicates (t = 0 / identical R) collapse.
    uniq = []
    for s in valid:
        if not any(np.allclose(s["R"], u["R"], atol=1e-6) and np.allclose(s["t"], u["t"], atol=1e-6) for u in uniq):
            uniq.append(s)
    uniq.sort(key=lambda s: -abs(s["n"][2]))
    return uniq


def _triangulate(R, t, m1, m0):
    """Points in frame 1 from normalized coords m1 (goal), m0 (initial) with x0 = R x1 + t."""
    import cv2

    P1 = np.eye(3, 4)
    P0 = np.hstack([R, t.reshape(3, 1)])
    Xh = cv2.triangulatePoints(P1, P0, m1.T.astype(np.float64), m0.T.astype(np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        X1 = np.nan_to_num((Xh[:3] / Xh[3]).T, nan=0.0, posinf=0.0, neginf=0.0)  # at infinity: fails cheirality
    X0 = X1 @ R.T + t
    return X1, X0


def _project(K, X):
    q = X @ K.T
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.nan_to_num(q[:, :2] / q[:, 2:3], nan=np.inf)


def estimate_two_view(p0_px: np.ndarray, p1_px: np.ndarray, K: np.ndarray, *, K_trusted: bool = True,
                      homography_solution: str | int = "auto", ransac_px: float = RANSAC_PX, exact: bool = False) -> TwoViewResult:
    """Estimate the planner's geometry from matched ideal pixels ``p0_px`` (initial), ``p1_px`` (goal).

    ``K_trusted``: K comes from a calibration or self-calibration (False for a coarse guess; then the
    pure-rotation test is calibration free).  ``exact``: correspondences from a target (no outliers),
    which uses a looser RANSAC threshold so that detector noise is not mistaken for outliers.
    Raises EstimationError (exit 5) for too few matches/inliers or degenerate geometry.
    """
    import cv2

    p0 = np.asarray(p0_px, np.float64).reshape(-1, 2)
    p1 = np.asarray(p1_px, np.float64).reshape(-1, 2)
    n = p0.shape[0]
    warnings: list[str] = []
    thr = max(ransac_px, 3.0) if exact else ransac_px
    if n < MIN_INLIERS_H:
        raise EstimationError(
            f"only {n} correspondences (need at least 4 for a planar target, 8 for a general scene)",
            hint="try --features sift (more features), a larger --roi, better-textured images, or --matches FILE",
        )
    Ki = np.linalg.inv(K)
    cv2.setRNGSeed(0)
    H, mH = cv2.findHomography(p1, p0, cv2.USAC_MAGSAC if n > 4 else 0, thr, maxIters=10000, confidence=0.9999)
    if H is None or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
        raise EstimationError(f"no homography fits the {n} correspondences (degenerate point configuration)",
                              hint="check that the points are not collinear, or give more matches")
    inlH = mH.ravel().astype(bool) if mH is not None else np.ones(n, bool)
    if n <= 4:
        inlH[:] = True
    nH = int(inlH.sum())

    nE = 0
    E_pose = None
    if n >= MIN_INLIERS_E:
        try:
            cv2.setRNGSeed(0)
            E, mE = cv2.findEssentialMat(p1, p0, K, method=cv2.USAC_MAGSAC, prob=0.9999, threshold=thr)
        except cv2.error:
            E, mE = None, None
        if E is not None and E.shape == (3, 3) and mE is not None:
            # cheirality without OpenCV's default depth cap of 50 baselines: with a short baseline it drops every
            # far inlier (ViSP RGB-D 0-16: 465 of 465 E inliers -> 37), a homography then "explains" the rest and a
            # scene with relief is decomposed as a plane (rotation 2x off, translation 100 deg off)
            _, R, t, mP, _ = cv2.recoverPose(E, p1, p0, K, distanceThresh=CHEIRALITY_MAX_DEPTH, mask=mE.copy())
            inlE = mP.ravel() > 0
            nE = int(inlE.sum())
            E_pose = (R, t.ravel(), inlE)
    planar = n < MIN_INLIERS_E or E_pose is None or nH >= PLANAR_RATIO * nE
    if not planar and not exact:
        # Noisy wide-baseline matches of a plane: the 2-D transfer error admits far fewer matches than the 1-D
        # epipolar one at the same threshold, but a homography explains (nearly) every E inlier at
        # NOISY_PLANE_FACTOR x the threshold (a scene with relief leaves its parallax out at any threshold).
        cv2.setRNGSeed(0)
        H3, mH3 = cv2.findHomography(p1, p0, cv2.USAC_MAGSAC, NOISY_PLANE_FACTOR * thr, maxIters=10000, confidence=0.9999)
        if H3 is not None and mH3 is not None and int(mH3.sum()) >= PLANAR_RATIO * nE:
            planar = True
            warnings.append(f"a homography explains {int(mH3.sum())} matches within {NOISY_PLANE_FACTOR * thr:.1f} px "
                            f"(the essential matrix {nE} within {thr:.1f} px): treating the scene as planar (noisy matches)")

    if planar:
        if nH < MIN_INLIERS_H:
            raise EstimationError(f"only {nH} homography inliers among {n} matches", hint="try another --features or a --roi on the target")
        rot, R_rot, why = _rotation_only(H, K, K_trusted, p0[inlH], p1[inlH], thr)
        if rot:
            return _rotation_result(H, K, R_rot, p0, p1, inlH, nE, nH, warnings + [
                f"the views are related by a pure rotation ({why}): depths and translation are unobservable, planning with g = 0"])
        return _planar_result(H, K, p0, p1, inlH, nE, nH, homography_solution, warnings)

    R, t, inl = E_pose
    m0 = _h(p0[inl]) @ Ki.T
    m1 = _h(p1[inl]) @ Ki.T
    X1, X0 = _triangulate(R, t, m1[:, :2], m0[:, :2])
    idx = np.flatnonzero(inl)
    e0 = np.linalg.norm(_project(K, X0) - p0[idx], axis=1)
    e1 = np.linalg.norm(_project(K, X1) - p1[idx], axis=1)
    res = np.maximum(e0, e1)
    ok = (X1[:, 2] > 0) & (X0[:, 2] > 0) & (res <= 2 * thr)
    idx, X0, X1, res = idx[ok], X0[ok], X1[ok], res[ok]
    if idx.size < MIN_INLIERS_E:
        raise EstimationError(f"only {idx.size} inliers in front of both cameras among {n} matches",
                              hint="the images may show different scenes; try --features sift, a --roi, or --matches FILE")
    # Parallax: angle between the two viewing rays of each point.
    c0 = -R.T @ t  # initial camera centre in frame 1
    r1 = X1 / np.linalg.norm(X1, axis=1, keepdims=True)
    r0 = X1 - c0
    r0 /= np.linalg.norm(r0, axis=1, keepdims=True)
    parallax = float(np.degrees(np.median(np.arccos(np.clip((r1 * r0).sum(1), -1, 1)))))
    theta = rotation_angle_deg(R)
    if parallax >= MIN_PARALLAX_DEG and nH >= MIN_INLIERS_H:
        # relative depth noise of a triangulated point: (pixel threshold / f) / parallax angle
        noise = 2.0 * (thr / float(K[0, 0])) / np.radians(parallax)
        off = _off_plane_fraction(X0)
        # too little parallax to tell a plane from a shallow scene: keep the essential matrix
        if noise <= 4 * PLANE_REL_TOL and off < max(PLANE_REL_TOL, noise):
            # An essential matrix always fits a planar scene (E is then not unique), often with more
            # inliers than the homography because its error is 1-D: the reconstruction tells.
            warnings.append(f"the {idx.size} essential-matrix inliers triangulate onto one plane (median off-plane "
                            f"distance {100 * off:.2f} % of the depth): treating the scene as planar")
            rot, R_rot, why = _rotation_only(H, K, K_trusted, p0[inlH], p1[inlH], thr)
            if rot:
                return _rotation_result(H, K, R_rot, p0, p1, inlH, nE, nH, warnings + [
                    f"the views are related by a pure rotation ({why}): depths and translation are unobservable, planning with g = 0"])
            return _planar_result(H, K, p0, p1, inlH, nE, nH, homography_solution, warnings)
    if parallax < MIN_PARALLAX_DEG:
        warnings.append(f"small parallax (median {parallax:.2f} deg): depths are unobservable, planning with g = 0")
        res_rot = _rotation_result(_normalise_det(K @ R @ Ki), K, R, p0, p1, inl, nE, nH, warnings)
        res_rot.parallax_deg = parallax
        return res_rot
    s = 1.0 / float(np.median(X0[:, 2]))
    tz = t * s
    return TwoViewResult(
        model="essential", R_0_from_1=R, t_0_from_1=tz, G_0_from_1=K @ R @ Ki, g_0_from_1=K @ tz, inliers=idx,
        Z0_rel=X0[:, 2] * s, Z1_rel=X1[:, 2] * s, residual_px=res, theta_deg=theta, num_inliers_E=nE, num_inliers_H=nH,
        parallax_deg=parallax, warnings=warnings)


def _off_plane_fraction(X: np.ndarray) -> float:
    """Median distance of 3D points X (N, 3) to their total-least-squares plane, relative to their median depth."""
    c = np.median(X, axis=0)
    n = np.linalg.svd(X - c, full_matrices=False)[2][-1]
    return float(np.median(np.abs((X - c) @ n)) / max(float(np.median(np.abs(X[:, 2]))), 1e-12))


def _rotation_result(H, K, R, p0, p1, inl, nE, nH, warnings):
    G = _normalise_det(H)
    idx = np.flatnonzero(inl)
    Z1 = np.ones(idx.size)
    Z0 = (_h(p1[idx]) @ G.T)[:, 2]
    keep = Z0 > 0
    idx, Z1, Z0 = idx[keep], Z1[keep], Z0[keep]
    if idx.size < MIN_INLIERS_H:
        raise EstimationError("degenerate rotation-only geometry", hint="give images with a clear view of the same scene")
    s = 1.0 / float(np.median(Z0))
    res = np.linalg.norm(_transfer(G, p1[idx]) - p0[idx], axis=1)
    Ki = np.linalg.inv(K)
    Rr = R if R is not None else _polar(Ki @ G @ K)
    theta = rotation_angle_deg(G)  # trace G = trace R: the same angle
    return TwoViewResult(model="rotation", R_0_from_1=Rr, t_0_from_1=np.zeros(3), G_0_from_1=G, g_0_from_1=np.zeros(3),
                         inliers=idx, Z0_rel=Z0 * s, Z1_rel=Z1 * s, residual_px=res, theta_deg=theta,
                         num_inliers_E=nE, num_inliers_H=nH, warnings=list(warnings))


def _planar_result(H, K, p0, p1, inlH, nE, nH, choice, warnings):
    idx = np.flatnonzero(inlH)
    sols = _homography_solutions(H, K, p0[idx], p1[idx])
    if not sols:
        raise EstimationError("the homography has no physically valid decomposition (points behind a camera)",
                              hint="check the correspondences (e.g. --matches order u0,v0,u1,v1 = initial, goal)")
    if isinstance(choice, str) and choice.lower() == "auto":
        k = 0
    else:
        try:
            k = int(choice) - 1
        except (TypeError, ValueError):
            raise EstimationError(f"bad homography solution {choice!r}", hint="use auto, 1 or 2") from None
        if not 0 <= k < len(sols):
            raise EstimationError(f"homography solution {k + 1} requested but only {len(sols)} valid solution(s) exist",
                                  hint="use --homography-solution auto or 1")
    s = sols[k]
    front = np.isfinite(s["Z1"]) & np.isfinite(s["Z0"]) & (s["Z1"] > 0) & (s["Z0"] > 0)
    idx = idx[front]
    Z0, Z1 = s["Z0"][front], s["Z1"][front]
    if idx.size < MIN_INLIERS_H or not np.isfinite(np.median(Z0)) or np.median(Z0) <= 0:
        raise EstimationError("the homography decomposition leaves too few points with finite depths in front of both cameras",
                              hint="the translation may be too small to observe; check the correspondences")
    scale = 1.0 / float(np.median(Z0))
    R, t = s["R"], s["t"] * scale
    Ki = np.linalg.inv(K)
    res = np.linalg.norm(_transfer(H, p1[idx]) - p0[idx], axis=1)
    summary = [dict(index=i + 1, theta_deg=round(rotation_angle_deg(x["R"]), 4),
                    normal_goal=[round(float(v), 6) for v in x["n"]],
                    t_dir=[round(float(v), 6) for v in x["t"] / max(np.linalg.norm(x["t"]), 1e-300)],
                    R_0_from_1=[[round(float(v), 9) for v in row] for row in x["R"]]) for i, x in enumerate(sols)]
    if len(sols) > 1:
        warnings = warnings + [
            f"planar scene: the homography has {len(sols)} valid decompositions; using solution {k + 1} "
            f"(theta {summary[k]['theta_deg']:.1f} deg, plane normal {summary[k]['normal_goal']}) "
            f"over solution {2 - k if len(sols) == 2 else 'others'} (theta {summary[1 - k]['theta_deg']:.1f} deg); "
            "pick with --homography-solution 1|2"]
    return TwoViewResult(model="homography", R_0_from_1=R, t_0_from_1=t, G_0_from_1=K @ R @ Ki, g_0_from_1=K @ t,
                         inliers=idx, Z0_rel=Z0 * scale, Z1_rel=Z1 * scale, residual_px=res,
                         theta_deg=rotation_angle_deg(R), num_inliers_E=nE, num_inliers_H=nH,
                         homography_solutions=summary, homography_choice=k + 1, warnings=warnings)


def _model_from_result(r: TwoViewResult, depths: str = "observable") -> TwoViewModel:
    if r.model == "rotation":
        depths = "unobservable"
    return TwoViewModel(route="essential", model=r.model, G_0_from_1=r.G_0_from_1, g_0_from_1=r.g_0_from_1,
                        inliers=r.inliers, Z0_rel=r.Z0_rel, Z1_rel=r.Z1_rel, residual_px=r.residual_px,
                        theta_deg=float(r.theta_deg), depths=depths, R_0_from_1=r.R_0_from_1, t_0_from_1=r.t_0_from_1,
                        num_inliers_E=int(r.num_inliers_E), num_inliers_H=int(r.num_inliers_H),
                        parallax_deg=r.parallax_deg, homography_solutions=tuple(r.homography_solutions),
                        homography_choice=r.homography_choice, warnings=tuple(r.warnings))


def _static_rotation(p0, p1, K, thr) -> TwoViewResult:
    """Nothing moves (near-identical views): G = the homography of the matches (det 1), g = 0, Z1 = 1."""
    import cv2

    n = p0.shape[0]
    if n < MIN_INLIERS_H:
        raise EstimationError(f"only {n} correspondences", hint="give images with a clear view of the same scene")
    cv2.setRNGSeed(0)
    H, mH = cv2.findHomography(p1, p0, cv2.USAC_MAGSAC if n > 4 else 0, thr, maxIters=10000, confidence=0.9999)
    if H is None or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
        H, mH = np.eye(3), np.ones((n, 1), np.uint8)
    inl = mH.ravel().astype(bool) if mH is not None else np.ones(n, bool)
    return _rotation_result(H, K, None, p0, p1, inl, 0, int(inl.sum()), [])


@register_route("essential")
def _essential_route(p0, p1, calibration, *, homography_solution="auto", ransac_px: float = RANSAC_PX,
                     exact: bool = False, static: bool = False, **_ignored) -> TwoViewModel:
    """The calibrated route: essential matrix or homography with the calibration stage's K (module doc).

    ``static``: the motion stage found that nothing moves: plan the pure rotation (g = 0).  After the fit,
    a translation that moves no inlier by more than ``TRANSLATION_PX`` beyond the rotation is unobservable:
    g = 0 and G = the inliers' homography (their paths then do not depend on the depths)."""
    K = calibration.camera.K
    thr = max(ransac_px, 3.0) if exact else ransac_px
    if static:
        r = _static_rotation(p0, p1, K, thr)
        return _model_from_result(r)
    r = estimate_two_view(p0, p1, K, K_trusted=calibration.K_trusted, homography_solution=homography_solution,
                          ransac_px=ransac_px, exact=exact)
    if r.model != "rotation":
        eff = _translation_effect_px(r.G_0_from_1, r.g_0_from_1, p1[r.inliers], r.Z1_rel)
        if float(np.max(eff)) < TRANSLATION_PX:
            import cv2

            cv2.setRNGSeed(0)
            H, _ = cv2.findHomography(p1[r.inliers], p0[r.inliers], 0)
            if H is not None and np.all(np.isfinite(H)) and abs(np.linalg.det(H)) > 1e-12:
                inl = np.zeros(p0.shape[0], bool)
                inl[r.inliers] = True
                rot = _rotation_result(H, K, None, p0, p1, inl, r.num_inliers_E, r.num_inliers_H, list(r.warnings) + [
                    f"the translation moves no point by more than {float(np.max(eff)):.2f} px: it is unobservable; "
                    "planning the pure rotation (g = 0), the depths are unobservable"])
                return _model_from_result(rot)
    return _model_from_result(r)
