"""Points at infinity: G, g and the depths from two views without any calibration (paper, Assumption 1, ref. [17]).

Matches flagged *far* (sky, a far wall: a boolean mask over the matches, e.g. from ``--infinity-roi``
or ``--infinity-mask``) are moved by the rotation only: with Z -> infinity eq. (3)
``Z0 p0 = G Z1 p1 + g`` becomes ``p0 ~ G p1``, so their homography *is* G (the infinite homography,
Hartley & Zisserman sec. 13.4), normalised to det 1.  With G known, g and every near depth follow
linearly from eq. (3) (``epipole``: ``g . (p0 x G p1) = 0`` robustly, then the 3 x 2 system
``[p0, -G p1] [Z0, Z1]^T = g`` per match; this is the stacked system ``Z0 p0 - Z1 G p1 - g = 0`` of
all near matches solved with g eliminated), one scale zeta (median Z0 = 1), positive depths.

Limits (said in the warnings and docs): "far" must be far *relative to the camera translation*: a
far point at depth D biases G by about |t| / D (radians of rotation).  Far matches at several depths
show parallax against their homography and are reported; a far *plane* at a finite depth is
indistinguishable from infinity without K (its homography is G + g n^T / D), so choose genuinely far
structure.  The far matches get no finite depth, so the result keeps the near matches only.

Pure numpy/scipy plus cv2 (robust homography); ideal (undistorted) pixels in, OpenCV convention.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import EstimationError
from .epipole import RouteResult, depths_given_epipole, estimate_epipole
from .evidence import MAX_LOG10_NFA, SAMPLE_SIZE, alpha_transfer, log10_nfa
from .geometry import homog, rotation_angle_deg
from .geometry import transfer as _transfer
from .registry import TwoViewModel, register_route

__all__ = ["infinity_route", "InfinityResult", "estimate_infinity", "MIN_FAR", "MIN_NEAR", "FAR_PARALLAX_PX", "RANSAC_PX"]

MIN_FAR = 8
MIN_NEAR = 8
RANSAC_PX = 1.5
#: warn when the far matches' rms transfer error against their homography exceeds this (px) ...
FAR_PARALLAX_PX = 0.75
#: ... or when more than this fraction of them are not homography inliers
FAR_OUTLIER_FRACTION = 0.3
#: the near matches must move by at least this (median px) against G, else g is unobservable
MIN_NEAR_PARALLAX_PX = 1.0

_HINT_FAR = ("put --infinity-roi X,Y,W,H (or --infinity-mask MASK.png) over genuinely far structure (sky, distant "
             "buildings), or drop the far region and use --probe PROBE or --camera FILE")


@dataclass(frozen=True)
class InfinityResult(RouteResult):
    """The infinity route's estimate (eq. 3), one scale zeta (median Z0 = 1).

    Attributes
    ----------
    G_0_from_1 : (3, 3) collineation K R K^-1 from the far matches, det 1.
    g_0_from_1 : (3,) K t_0_from_1, same zeta as the depths (zeros when the translation is unobservable).
    Z0_rel, Z1_rel : (k,) depths of the kept near matches.
    kept : (k,) indices of the kept near matches into the input arrays (increasing).
    far_inliers : indices of the far matches that fit G.
    residual_px : (k,) reprojection error of each kept match (largest of the two views).
    checks : numbers (far homography fit, parallax, near epipolar fit).
    warnings : human-readable warnings.
    """

    G_0_from_1: np.ndarray
    g_0_from_1: np.ndarray
    Z0_rel: np.ndarray
    Z1_rel: np.ndarray
    kept: np.ndarray
    far_inliers: np.ndarray
    residual_px: np.ndarray
    checks: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self._freeze((("G_0_from_1", (3, 3)), ("g_0_from_1", (3,))), ("kept", "far_inliers"),
                     ("Z0_rel", "Z1_rel", "residual_px"), "match")


def _refine_near(G, g, Z0, Z1, p0, p1):
    """Per-match optimal depths for fixed G, g: minimise the two-view reprojection error of w0 (Gauss-Newton)."""
    # w0 = Z0 p0 initially; view 0 projects w0, view 1 projects G^-1 (w0 - g) (eq. 3)
    Gi = np.linalg.inv(G)
    W = homog(p0) * Z0[:, None]
    for _ in range(5):
        JtJ = np.zeros((W.shape[0], 3, 3))
        Jtr = np.zeros((W.shape[0], 3, 1))
        for A, b, p in ((np.eye(3), np.zeros(3), p0), (Gi, -Gi @ g, p1)):
            q = W @ A.T + b
            uv = q[:, :2] / q[:, 2:3]
            J = (A[None, :2, :] - uv[:, :, None] * A[None, 2:3, :]) / q[:, 2, None, None]
            Jt = J.transpose(0, 2, 1)
            JtJ += Jt @ J
            Jtr += Jt @ (uv - p)[:, :, None]
        # two views give 4 equations for 3 unknowns; the tiny ridge keeps a no-parallax match finite
        JtJ += 1e-9 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] * np.eye(3)
        W = W - np.linalg.solve(JtJ, Jtr)[..., 0]
    W1 = (W - g) @ Gi.T
    r0 = np.linalg.norm(W[:, :2] / W[:, 2:3] - p0, axis=1)
    r1 = np.linalg.norm(W1[:, :2] / W1[:, 2:3] - p1, axis=1)
    return W[:, 2], W1[:, 2], np.maximum(r0, r1)


def estimate_infinity(p0_px: np.ndarray, p1_px: np.ndarray, far_mask: np.ndarray, *, ransac_px: float = RANSAC_PX) -> InfinityResult:
    """G from the far matches, then g and the near depths (eq. 3), without K.

    ``p0_px``, ``p1_px``: (n, 2) ideal pixels in the initial and goal images; ``far_mask``: (n,) bool,
    True for matches on far structure.  Raises EstimationError (exit 5) for too few far or near
    matches, or when no homography fits the far matches.
    """
    import cv2

    cv2.setRNGSeed(0)
    p0 = np.asarray(p0_px, np.float64).reshape(-1, 2)
    p1 = np.asarray(p1_px, np.float64).reshape(-1, 2)
    far = np.asarray(far_mask, bool).ravel()
    n = p0.shape[0]
    if p1.shape[0] != n or far.shape[0] != n:
        raise EstimationError(f"{n} initial points, {p1.shape[0]} goal points and {far.shape[0]} far flags",
                              hint="give one far flag per match")
    thr = float(ransac_px)
    n_far, n_near = int(far.sum()), int((~far).sum())
    checks: dict[str, Any] = {"far_matches": n_far, "near_matches": n_near}
    warnings: list[str] = []
    if n_far < MIN_FAR:
        raise EstimationError(f"only {n_far} matches lie in the far region (need {MIN_FAR} for its homography)",
                              hint=_HINT_FAR)
    if n_near < MIN_NEAR:
        raise EstimationError(f"only {n_near} matches lie outside the far region (need {MIN_NEAR} for the translation "
                              "and the depths)", hint="make the far region smaller: the near object must not be in it")

    # ---------------------------------------------------------------- G: the far matches' homography (eq. 3, Z -> inf)
    i_far, i_near = np.flatnonzero(far), np.flatnonzero(~far)
    H, mH = cv2.findHomography(p1[i_far], p0[i_far], cv2.USAC_MAGSAC, thr, maxIters=10000, confidence=0.9999)
    if H is None or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
        raise EstimationError(f"no homography fits the {n_far} far matches", hint=_HINT_FAR)
    inl = mH.ravel().astype(bool)
    if inl.sum() < MIN_FAR:
        raise EstimationError(f"only {int(inl.sum())} of the {n_far} far matches fit one homography", hint=_HINT_FAR)
    G = H / np.cbrt(np.linalg.det(H))
    far_res = np.linalg.norm(_transfer(G, p1[i_far]) - p0[i_far], axis=1)
    rms = float(np.sqrt(np.mean(far_res[inl] ** 2)))
    out_frac = float(1.0 - inl.mean())
    checks.update(far_inliers=int(inl.sum()), far_rms_px=rms, far_outlier_fraction=out_frac)
    if rms > FAR_PARALLAX_PX or out_frac > FAR_OUTLIER_FRACTION:
        warnings.append(
            f"the far matches show parallax against their homography (rms {rms:.2f} px, {100 * out_frac:.0f} % do not fit): "
            "they are not far enough, so G is biased (by about |t| / depth); put the far region on more distant structure")

    # ---------------------------------------------------------------- g and the depths (eq. 3 with G known)
    q0, q1 = p0[i_near], p1[i_near]
    par = np.linalg.norm(_transfer(G, q1) - q0, axis=1)
    checks["near_parallax_median_px"] = float(np.median(par))
    if checks["near_parallax_median_px"] < MIN_NEAR_PARALLAX_PX:
        # the near matches move like the far ones: a pure rotation (or everything is far); g is unobservable
        warnings.append(f"the near matches move like the far ones (median parallax {checks['near_parallax_median_px']:.2f} px): "
                        "the translation is unobservable, planning with g = 0")
        Z1 = np.ones(q0.shape[0])
        Z0 = (homog(q1) @ G.T)[:, 2]
        keep = Z0 > 0
        s = 1.0 / float(np.median(Z0[keep]))
        return InfinityResult(G_0_from_1=G, g_0_from_1=np.zeros(3), Z0_rel=Z0[keep] * s, Z1_rel=Z1[keep] * s,
                              kept=i_near[keep], far_inliers=i_far[inl], residual_px=par[keep], checks=checks,
                              warnings=tuple(warnings))
    g, inl_g, _ = estimate_epipole(q0, q1, G, threshold_px=thr)
    checks["near_inliers"] = int(inl_g.sum())
    if inl_g.sum() < MIN_NEAR:
        raise EstimationError(f"only {int(inl_g.sum())} of {n_near} near matches fit one translation with this G",
                              hint="the far region may hold near structure (its homography is then not G); " + _HINT_FAR)
    Z0, Z1 = depths_given_epipole(q0, q1, G, g)
    ok = inl_g & np.isfinite(Z0) & np.isfinite(Z1)
    if np.median(Z0[ok]) < 0:  # g is known up to sign: the points are in front of the cameras
        g, Z0, Z1 = -g, -Z0, -Z1
    ok &= (Z0 > 0) & (Z1 > 0)
    if ok.sum() < MIN_NEAR:
        raise EstimationError(f"only {int(ok.sum())} near matches lie in front of both cameras", hint=_HINT_FAR)
    Z0, Z1, res = _refine_near(G, g, Z0[ok], Z1[ok], q0[ok], q1[ok])
    front = (Z0 > 0) & (Z1 > 0) & (res <= 2.0 * thr)
    idx = i_near[ok][front]
    Z0, Z1, res = Z0[front], Z1[front], res[front]
    if idx.size < MIN_NEAR:
        raise EstimationError(f"only {idx.size} near matches reproject within {2 * thr:g} px", hint=_HINT_FAR)
    s = 1.0 / float(np.median(Z0))
    checks["residual_median_px"] = float(np.median(res))
    checks["theta_deg"] = rotation_angle_deg(G)
    return InfinityResult(G_0_from_1=G, g_0_from_1=g * s, Z0_rel=Z0 * s, Z1_rel=Z1 * s, kept=idx, far_inliers=i_far[inl],
                          residual_px=res, checks=checks, warnings=tuple(warnings))


# ====================================================================== the route (two-view registry)
@register_route("infinity", needs_K=False)
def infinity_route(p0, p1, calibration, *, far_mask=None, ransac_px: float = RANSAC_PX, exact: bool = False,
                    image_size=None, **_ignored) -> TwoViewModel:
    """Points at infinity (``estimation.infinity``): G is the homography of the far matches (``far_mask`` (k,)
    bool), g and the near depths follow from eq. 3; no K.  The far matches are no inliers (no finite depth:
    they are not planned); ``candidates`` are the near matches.  Refused (exit 5) when the far homography does
    not beat chance (a-contrario NFA, ``image_size`` (w, h) needed for it)."""

    if far_mask is None:
        raise EstimationError("the infinity route needs the far matches",
                              hint="give --infinity-roi X,Y,W,H or --infinity-mask MASK.png")
    far = np.asarray(far_mask, bool).ravel()
    thr = max(ransac_px, 3.0) if exact else ransac_px
    r = estimate_infinity(p0, p1, far, ransac_px=thr)
    checks = dict(r.checks)
    if image_size is not None:
        nfa = log10_nfa(int(far.sum()), int(r.far_inliers.size), SAMPLE_SIZE["homography"], alpha_transfer(thr, image_size))
        checks["far_log10_nfa"] = round(float(nfa), 1) if np.isfinite(nfa) else None
        if not nfa <= MAX_LOG10_NFA:
            raise EstimationError(
                f"the far matches do not show one homography clearly enough ({r.far_inliers.size} of {int(far.sum())} "
                f"fit it, log10 NFA {nfa:.1f}: no better than chance)",
                hint="put --infinity-roi X,Y,W,H (or --infinity-mask) over far structure with texture, or drop the "
                     "far region and use --probe PROBE or --camera FILE")
    unobservable = not np.any(r.g_0_from_1)
    return TwoViewModel(route="infinity", model="infinity", G_0_from_1=r.G_0_from_1, g_0_from_1=r.g_0_from_1,
                        inliers=r.kept, Z0_rel=r.Z0_rel, Z1_rel=r.Z1_rel, residual_px=r.residual_px,
                        theta_deg=r.theta_deg, depths="unobservable" if unobservable else "observable",
                        method="infinity", warnings=r.warnings, candidates=np.flatnonzero(~far), checks=checks)
