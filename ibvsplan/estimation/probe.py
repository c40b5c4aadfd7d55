"""The translation probe: G, g and the depths from three views without any calibration (paper, Assumption 1, ref. [18]).

Views: INITIAL (0), PROBE (2: the camera translated from INITIAL without rotating) and GOAL (1).
A pure translation of the robot flange is a pure translation of the camera, whatever the
hand-eye transform, so a robot can make the probe on its own.

Method (every step calibration free; ``w0 = Z0 p0`` is the paper's w^0 up to zeta):

1. INITIAL-PROBE is a pure translation: ``Z0 p0 = Z2 p2 + e`` with ``e = K t_0_from_2`` (eq. 3 with
   G = I), so ``F = [e]_x`` (Hartley & Zisserman result 9.8: the image points move radially from the
   epipole).  e is estimated robustly (``epipole.estimate_epipole``).  That the probe really was a
   translation is *checked* (``probe_translation_test``): the epipolar error of this 2-dof model is
   compared with that of a general motion linearised around it (``F = [e]_x + Delta``, Delta
   symmetric: a likelihood-ratio test that stays chi-square on planar scenes, where a general F
   fitted on its own is not unique and over-fits); a rotated probe is refused.
2. Affine reconstruction (H&Z sec. 10.3: two cameras with the same left 3x3 block fix the plane
   at infinity): with P0 = [I | 0] and P2 = [I | -e] the reconstruction is unique up to one scale
   and the point is exactly ``w0 = Z0 p0``.  The scale zeta is fixed so that the median Z0 is 1.
3. Resection of the goal camera P1 = [M | m] from the (w0, p1) pairs (H&Z sec. 7.1, DLT): since
   ``Z1 p1 = G^-1 (w0 - g)`` (eq. 3), ``M = G^-1`` and ``m = -G^-1 g``.  RANSAC with two kinds of
   hypotheses: 6-point DLT samples whose points are not coplanar (a coplanar sample fits the
   dominant plane with a wrong camera), and plane plus parallax (H&Z sec. 18.5 / Irani-Anandan):
   ``P1 = [H - m n^T | m]`` from the dominant plane's homography H (p1 ~ H p0) and plane
   ``n^T w0 = 1``, with m from two off-plane tracks.  The best hypotheses are scored again over
   the three views (each track re-triangulated with the hypothesis): w0 carries the probe's depth
   noise, and on the goal view alone a wrong member of the family P1 + v pi^T can fit the plane
   tracks' share of it better than the true camera fits everything.
4. Bundle adjustment of e, P1 and every w0 over the three views (variable projection, Huber loss,
   in normalised coordinates), then ``G = M^-1`` normalised to det 1 (G = K R K^-1 has det 1),
   ``g = -M^-1 m``, ``Z1 = (M w0 + m)_z``.
5. Coplanarity guard: when every track lies on one plane ``pi``, P1 and ``P1 + v pi^T`` fit equally
   (3 dof), so G is undetermined without K however good the probe.  The tracks are coplanar
   within noise when the INITIAL-PROBE homography explains them (plane plus parallax: fewer than
   ``MIN_OFF_PLANE`` tracks show parallax against it); then the estimate is refused.
6. Uncertainty: G's relative standard deviation, the larger of the first-order propagation and a
   jackknife over the tracks (G rests on the few off-plane tracks, often the worst ones); above
   ``MAX_G_REL_STD`` the estimate is refused, above ``WARN_G_REL_STD`` it is warned.

Inputs are ideal (undistorted) pixels, OpenCV convention: p0 (initial), p2 (probe), p1 (goal), one
row per track seen in all three views.  Pure numpy/scipy plus cv2 (robust F and homographies).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import EstimationError
from .epipole import RouteResult, depths_given_epipole, estimate_epipole
from .geometry import homog, rotation_angle_deg, sampson_px, skew
from .registry import TwoViewModel, register_route

__all__ = ["probe_route", "ProbeResult", "estimate_probe", "join_tracks", "TranslationTest", "probe_translation_test", "MIN_TRACKS",
           "MIN_PROBE_FLOW_PX", "PROBE_TEST_STAT", "PROBE_EXCESS_RATIO", "PROBE_WEAK_RATIO", "MIN_OFF_PLANE",
           "MAX_G_REL_STD", "WARN_G_REL_STD", "RANSAC_PX"]

#: fewest tracks in all three views (the resection needs 6; RANSAC and the checks need more)
MIN_TRACKS = 12
#: fewest tracks left after the robust steps
MIN_INLIERS = 10
#: the probe must move the points by at least this much (median, px): depth from the probe ~ noise / flow
MIN_PROBE_FLOW_PX = 2.0
#: inlier threshold (px) of the epipolar and resection steps (ideal pixels)
RANSAC_PX = 1.5
#: probe-is-a-translation test (``probe_translation_test``): refuse when the likelihood-ratio statistic of the
#: pure translation against a general motion (chi-square, 6 dof, for a true translation) exceeds PROBE_TEST_STAT
#: *and* the excess epipolar error exceeds PROBE_EXCESS_RATIO x the median probe flow (px / px).  An undetected
#: probe rotation biases G by about 200-700 deg x (excess / flow) (measured: rendered scenes, worst axis in the
#: image plane), so 1e-3 keeps that bias below ~0.7 deg; a true translation's excess is ~1e-4 of the flow.
PROBE_TEST_STAT = 40.0
PROBE_EXCESS_RATIO = 1e-3
#: ... or when more than this share (and more than 10) of the tracks that fit a general motion lie beyond
#: 4 x the inlier threshold of every pure translation
PROBE_MAX_OFF_TRANSLATION = 0.1
#: each track's term of the statistic is capped at this many noise sigmas (a mismatch adds at most its square)
TRANSLATION_CAP_SIGMAS = 3.0
#: the noise estimate of the test is at least this (px): exact tracks give no zero division
TRANSLATION_NOISE_FLOOR_PX = 0.02
_TRUNC3 = 0.97334  # variance of a unit normal truncated at +-3 sigma
_MAD = 1.4826  # sigma / median |d| of a normal
#: coplanarity guard: tracks with parallax against the INITIAL-PROBE homography above
#: ``OFF_PLANE_SIGMAS`` x the noise (and above ``OFF_PLANE_MIN_PX``) count as off the plane
OFF_PLANE_SIGMAS = 5.0
OFF_PLANE_MIN_PX = 0.75
#: fewest off-plane tracks: G's 3 free parameters rest on them, and their jackknife needs a sample
MIN_OFF_PLANE = 10
#: refuse when the relative standard deviation of G (the larger of the first-order and the jackknife
#: estimates) exceeds this; warn above WARN_G_REL_STD
MAX_G_REL_STD = 0.03
WARN_G_REL_STD = 0.01
#: warn when the smallest epipolar excess the probe check can see exceeds this share of the probe flow
#: (an undetected rotation below it biases G by up to ~40-75 x that share)
PROBE_WEAK_RATIO = 2e-3
DLT_ITERATIONS = 400
PLANE_PARALLAX_ITERATIONS = 300
#: the best goal-view resection hypotheses that are scored again over the three views
RESECTION_RESCORED = 24
#: a 6-point DLT sample is degenerate when its normalised 3D spread has sigma3 / sigma1 below this
SAMPLE_FLATNESS = 0.05

#: the way out of a refused probe: the calibrated route (a --camera given with --probe only undistorts)
_HINT_NO_K = "plan without the probe, with --camera FILE (or --focal PX): the calibrated route"


@dataclass(frozen=True)
class ProbeResult(RouteResult):
    """The probe route's estimate (eq. 3, frame 0 = initial, frame 1 = goal), one scale zeta (median Z0 = 1).

    Attributes
    ----------
    G_0_from_1 : (3, 3) collineation K R K^-1, det 1.
    g_0_from_1 : (3,) K t_0_from_1, same zeta as the depths.
    e_0_from_2 : (3,) the probe translation K t_0_from_2, same zeta (its epipole in the initial image).
    Z0_rel, Z1_rel, Z2_rel : (k,) depths of the kept tracks in the initial, goal and probe views.
    kept : (k,) indices of the kept tracks into the input arrays (increasing).
    residual_px : (k,) largest reprojection error of each kept track over the three views.
    checks : numbers of the probe-is-a-translation test, the coplanarity guard and the resection.
    warnings : human-readable warnings.
    """

    G_0_from_1: np.ndarray
    g_0_from_1: np.ndarray
    e_0_from_2: np.ndarray
    Z0_rel: np.ndarray
    Z1_rel: np.ndarray
    Z2_rel: np.ndarray
    kept: np.ndarray
    residual_px: np.ndarray
    checks: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self._freeze((("G_0_from_1", (3, 3)), ("g_0_from_1", (3,)), ("e_0_from_2", (3,))), ("kept",),
                     ("Z0_rel", "Z1_rel", "Z2_rel", "residual_px"), "track")


def join_tracks(ids_a, p0_a, p1_a, ids_b, p0_b, p2_b, tol_px: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Three-view tracks from two match sets sharing the initial image: (initial-goal) and (initial-probe).

    Matches are joined on their ids (``features.match_features`` names a match after its keypoint in
    the initial image, so the same keypoint gives the same id in both sets); a pair whose initial
    pixels differ by more than ``tol_px`` is dropped.  Returns (p0 (n, 2), p2 (n, 2), p1 (n, 2), ids)
    in the order of the first set.
    """
    where = {str(i): k for k, i in enumerate(ids_b)}
    ia, ib = [], []
    for k, i in enumerate(ids_a):
        j = where.get(str(i))
        if j is not None and np.all(np.abs(np.asarray(p0_a[k]) - np.asarray(p0_b[j])) <= tol_px):
            ia.append(k)
            ib.append(j)
    ia_, ib_ = np.array(ia, int), np.array(ib, int)
    p0 = np.asarray(p0_a, float).reshape(-1, 2)[ia_]
    return p0, np.asarray(p2_b, float).reshape(-1, 2)[ib_], np.asarray(p1_a, float).reshape(-1, 2)[ia_], [str(ids_a[k]) for k in ia]


# ------------------------------------------------------------------------------------------ helpers


def _project(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixels (n, 2) of 3D points X (n, 3) through camera P (3, 4)."""
    q = X @ P[:, :3].T + P[:, 3]
    return q[:, :2] / q[:, 2:3]


def _norm2d(p: np.ndarray) -> np.ndarray:
    c = p.mean(axis=0)
    s = np.sqrt(2.0) / max(float(np.mean(np.linalg.norm(p - c, axis=1))), 1e-12)
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _norm3d(X: np.ndarray) -> np.ndarray:
    c = np.median(X, axis=0)
    s = np.sqrt(3.0) / max(float(np.median(np.linalg.norm(X - c, axis=1))), 1e-12)
    U = np.eye(4)
    U[:3, :3] *= s
    U[:3, 3] = -s * c
    return U


def _dlt(X: np.ndarray, p: np.ndarray, U: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Camera P (3, 4) with p ~ P [X; 1] by the normalised DLT (H&Z alg. 7.1); U, T the 3D / 2D normalisations."""
    Xn = np.hstack([X, np.ones((X.shape[0], 1))]) @ U.T
    q = homog(p) @ T.T
    q = q[:, :2] / q[:, 2:3]
    n = X.shape[0]
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xn
    A[0::2, 8:12] = -q[:, :1] * Xn
    A[1::2, 4:8] = Xn
    A[1::2, 8:12] = -q[:, 1:2] * Xn
    Pn = np.linalg.svd(A, full_matrices=False)[2][-1].reshape(3, 4)
    return np.linalg.inv(T) @ Pn @ U


def _msac(P: np.ndarray, X: np.ndarray, p: np.ndarray, thr2: float) -> tuple[float, np.ndarray]:
    q = X @ P[:, :3].T + P[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        d2 = np.sum((q[:, :2] / q[:, 2:3] - p) ** 2, axis=1)
    d2 = np.where(np.isfinite(d2) & (q[:, 2] * np.sign(np.median(q[:, 2])) > 0), d2, np.inf)
    return float(np.minimum(d2, thr2).sum()), d2


def _resect(W: np.ndarray, p1: np.ndarray, p0: np.ndarray, thr_px: float, seed: int = 0,
            rescore=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Robust goal camera P1 from affine points W (n, 3) and goal pixels p1 (n, 2): (P1, inlier mask, info).

    ``rescore(P) -> (score, inlier mask)``: the best ``RESECTION_RESCORED`` hypotheses of the goal-view
    score are scored again by it (the three-view score of ``estimate_probe``) and the best of those wins.
    Why: W carries the probe's depth noise (a few % for a short probe), and on a mostly planar scene a
    wrong member of the family P1 + v pi^T can fit that noise of the plane's tracks better than the
    true camera fits everything: it wins on the goal view alone and drops the tracks off the plane.
    """
    import cv2

    n = W.shape[0]
    U, T = _norm3d(W), _norm2d(p1)
    Wn = W @ U[:3, :3].T + U[:3, 3]
    thr2 = thr_px ** 2
    rng = np.random.default_rng(seed)
    best = (np.inf, None, "none")
    hyps: list[tuple[float, int, np.ndarray, str]] = []  # (goal-view score, order, P, kind)
    skipped = 0
    for _ in range(DLT_ITERATIONS):
        s = rng.choice(n, 6, replace=False)
        S = Wn[s] - Wn[s].mean(axis=0)
        sv = np.linalg.svd(S, compute_uv=False)
        if sv[2] < SAMPLE_FLATNESS * sv[0]:
            skipped += 1  # a (nearly) coplanar sample: its DLT camera is degenerate (fits the plane, not G)
            continue
        P = _dlt(W[s], p1[s], U, T)
        score, _ = _msac(P, W, p1, thr2)
        hyps.append((score, len(hyps), P, "dlt"))
        if score < best[0]:
            best = (score, P, "dlt")
    # plane plus parallax: the dominant plane's homography p1 ~ H p0 and its plane n^T w0 = 1
    H, mH = cv2.findHomography(p0, p1, cv2.USAC_MAGSAC, thr_px, maxIters=5000, confidence=0.999)
    n_plane = 0
    if H is not None and mH is not None and np.all(np.isfinite(H)):
        on = mH.ravel().astype(bool)
        n_plane = int(on.sum())
        if n_plane >= 4:
            nrm = np.linalg.lstsq(W[on], np.ones(n_plane), rcond=None)[0]
            off = np.abs(1.0 - W @ nrm)
            cand = np.flatnonzero(~on & (off > 0.01))
            HW = W @ H.T  # H w0 ~ H p0 (w0 is on the ray of p0)
            k = 1.0 - W @ nrm
            x1 = homog(p1)
            if cand.size >= 2:
                for _ in range(PLANE_PARALLAX_ITERATIONS):
                    s = rng.choice(cand, 2, replace=False)
                    # p1 x (H w0 + m (1 - n^T w0)) = 0: two rows per track, linear in m (3 unknowns)
                    A = np.concatenate([skew(x1[i]) * k[i] for i in s])
                    b = -np.concatenate([np.cross(x1[i], HW[i]) for i in s])
                    m = np.linalg.lstsq(A, b, rcond=None)[0]
                    P = np.hstack([H - np.outer(m, nrm), m.reshape(3, 1)])
                    score, _ = _msac(P, W, p1, thr2)
                    hyps.append((score, len(hyps), P, "plane+parallax"))
                    if score < best[0]:
                        best = (score, P, "plane+parallax")
    if best[1] is None:
        raise _coplanar_error(0, n, None)

    def polish(P):  # a DLT on the hypothesis' inliers, when it scores better
        _, d2 = _msac(P, W, p1, thr2)
        inl = d2 <= thr2
        if inl.sum() >= 6:
            P2 = _dlt(W[inl], p1[inl], _norm3d(W[inl]), _norm2d(p1[inl]))
            if _msac(P2, W, p1, thr2)[0] <= _msac(P, W, p1, thr2)[0]:
                P = P2
        return P

    if rescore is None:
        P = polish(best[1])
        _, d2 = _msac(P, W, p1, thr2)
        return P, d2 <= thr2, {"hypothesis": best[2], "coplanar_samples_skipped": skipped, "dominant_plane_tracks": n_plane}
    hyps.sort(key=lambda h: (h[0], h[1]))
    top = [(h[2], h[3]) for h in hyps[:RESECTION_RESCORED]]
    top += [(polish(P), kind) for P, kind in top[:3]]
    scored = [(rescore(P), k, P, kind) for k, (P, kind) in enumerate(top)]
    (score3, inl), _, P, kind = min(scored, key=lambda t: (t[0][0], t[1]))
    return P, inl, {"hypothesis": kind, "coplanar_samples_skipped": skipped, "dominant_plane_tracks": n_plane}


def _coplanar_error(n_off: int, n: int, lim: float | None) -> EstimationError:
    above = f"above {lim:.2f} px " if lim is not None else ""
    return EstimationError(
        f"the tracks are coplanar within noise ({n_off} of {n} show parallax {above}against one plane, need "
        f"{MIN_OFF_PLANE}): on one plane the goal camera is determined only up to 3 degrees of freedom, so G cannot "
        "be found without K however good the probe",
        hint="plan without the probe, with --camera FILE (or --focal PX), or use views with relief (objects off the main plane)")


def _triangulate3(P_list: list[np.ndarray], p_list: list[np.ndarray]) -> np.ndarray:
    """Linear triangulation (H&Z sec. 12.2) of each track from several views, normalised; (n, 3)."""
    rows = []
    for P, p in zip(P_list, p_list):
        T = _norm2d(p)
        Pn = T @ P
        Pn = Pn / np.linalg.norm(Pn)
        q = homog(p) @ T.T
        rows.append(q[:, 0:1, None] * Pn[None, 2:3, :] - Pn[None, 0:1, :])
        rows.append(q[:, 1:2, None] * Pn[None, 2:3, :] - Pn[None, 1:2, :])
    A = np.concatenate(rows, axis=1)  # (n, 2 views, 4)
    X = np.linalg.svd(A, full_matrices=False)[2][:, -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return X[:, :3] / X[:, 3:4]


def _cameras(e: np.ndarray, P1: np.ndarray) -> list[np.ndarray]:
    return [np.hstack([np.eye(3), np.zeros((3, 1))]), np.hstack([np.eye(3), -e.reshape(3, 1)]), P1]


def _residuals(e, P1, W, p0, p2, p1) -> np.ndarray:
    """(n, 3) reprojection error (px) of each track in the initial, probe and goal views."""
    r0 = np.linalg.norm(W[:, :2] / W[:, 2:3] - p0, axis=1)
    V = W - e
    r2 = np.linalg.norm(V[:, :2] / V[:, 2:3] - p2, axis=1)
    r1 = np.linalg.norm(_project(P1, W) - p1, axis=1)
    return np.stack([r0, r2, r1], axis=1)


def _refine_points(e: np.ndarray, P1: np.ndarray, W: np.ndarray, p0, p2, p1, iterations: int = 6) -> np.ndarray:
    """Optimal 3-view triangulation of every track for fixed cameras: Gauss-Newton on each w0 (3 x 3 systems, vectorised).

    ``e`` (3,), ``P1`` (3, 4), ``W`` (n, 3); or a batch of camera sets: ``e`` (B, 3), ``P1`` (B, 3, 4),
    ``W`` (B, n, 3) (the finite differences of the bundle adjustment, in one call).
    """
    batch = np.ndim(e) == 2
    e_b = np.asarray(e, np.float64).reshape(-1, 3)
    P1_b = np.asarray(P1, np.float64).reshape(-1, 3, 4)
    W = np.asarray(W, np.float64).reshape(e_b.shape[0], -1, 3)
    B = e_b.shape[0]
    I3 = np.broadcast_to(np.eye(3), (B, 3, 3))
    views = ((I3, np.zeros((B, 3))), (I3, -e_b), (P1_b[:, :, :3], P1_b[:, :, 3]))
    obs = (p0, p2, p1)
    At = [A.transpose(0, 2, 1) for A, _ in views]
    for _ in range(iterations):
        JtJ = np.zeros(W.shape[:2] + (3, 3))
        Jtr = np.zeros(W.shape[:2] + (3,))
        for (A, b), AT, p in zip(views, At, obs):
            q = W @ AT + b[:, None, :]
            uv = q[..., :2] / q[..., 2:3]
            # d(u, v)/dw = (A_12 - (u, v) A_3) / q_3   (B, n, 2, 3)
            J = (A[:, None, :2, :] - uv[..., :, None] * A[:, None, 2:3, :]) / q[..., 2, None, None]
            ju, jv = J[..., 0, :], J[..., 1, :]
            JtJ += ju[..., :, None] * ju[..., None, :] + jv[..., :, None] * jv[..., None, :]
            d = uv - p
            Jtr += ju * d[..., 0:1] + jv * d[..., 1:2]
        # a track with no parallax (or at infinity) gives a (nearly) singular system: a tiny ridge keeps it
        # finite, and non-finite ones are left where they are (the caller's residual test drops them)
        bad = ~(np.isfinite(JtJ).all(axis=(-2, -1)) & np.isfinite(Jtr).all(axis=-1))
        JtJ[bad], Jtr[bad] = np.eye(3), 0.0
        JtJ += (1e-12 * np.trace(JtJ, axis1=-2, axis2=-1) + 1e-300)[..., None, None] * np.eye(3)
        W = W - _solve_sym3(JtJ, Jtr)
    return W if batch else W[0]


def _solve_sym3(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """x with M x = v for stacks of symmetric 3 x 3 M (..., 3, 3), v (..., 3): the adjugate (Cramer), vectorised.

    ~4 x faster than a batched LAPACK solve for thousands of tiny systems (the triangulations of a bundle
    adjustment's finite differences)."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 1], M[..., 1, 2], M[..., 2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([A * x + B * y + C * z, B * x + D * y + E * z, C * x + E * y + F * z], axis=-1) / det[..., None]


def _residuals_batch(e_b, P1_b, W_b, p0, p2, p1) -> np.ndarray:
    """(B, 6 n) reprojection residuals, track-major (u0, v0, u2, v2, u1, v1 of track 0, ...), of B camera sets."""
    out = []
    for A, b, p in ((None, None, p0), (None, -e_b, p2), (P1_b[:, :, :3], P1_b[:, :, 3], p1)):
        q = W_b if A is None else W_b @ A.transpose(0, 2, 1)
        if b is not None:
            q = q + b[:, None, :]
        out.append(q[..., :2] / q[..., 2:3] - p)
    return np.concatenate(out, axis=2).reshape(W_b.shape[0], -1)


def _ba_subset(idx: np.ndarray, parallax_px: np.ndarray, n_max: int = 500) -> np.ndarray:
    """At most ``n_max`` of ``idx`` (sorted): the tracks with the largest parallax against the dominant plane
    (up to half), then evenly spaced others.  Deterministic."""
    if idx.size <= n_max:
        return idx
    order = np.argsort(-np.nan_to_num(parallax_px, nan=0.0, posinf=0.0), kind="stable")
    top = order[: n_max // 2]
    rest = np.setdiff1d(np.arange(idx.size), top)
    pick = rest[np.linspace(0, rest.size - 1, n_max - top.size).round().astype(int)]
    return idx[np.sort(np.concatenate([top, pick]))]


def _bundle(e, P1, W, p0, p2, p1, f_scale):
    """Minimise the reprojection error over the three views (eq. 1 per view, P0 = [I|0], P2 = [I|-e], P1).

    Variable projection: the outer problem has the 13 camera parameters only (e: 2, its scale is the
    gauge zeta; P1: 11, its scale is a gauge), and every evaluation triangulates each w0 optimally for
    those cameras (``_refine_points``), so the reduced problem is small and dense (Huber loss).
    Solved in normalised image coordinates (one similarity T for the three images, which keeps the
    camera forms: T P0 diag(T^-1, 1) = P0, T P2 diag(T^-1, 1) = [I | -T e], w -> T w): in pixels the
    entries of P1 span ~1e-4 to ~1e2 and the problem is too ill-conditioned to converge in 40 steps.
    Returns (e, P1, W) at the optimum (pixels).
    """
    T = _norm2d(np.vstack([p0, p2, p1]))
    Ti = np.linalg.inv(T)
    s = float(T[0, 0])
    q0, q2, q1 = (homog(p)[:, :2] * s + T[:2, 2] for p in (p0, p2, p1))
    D = np.eye(4)
    D[:3, :3] = Ti
    en, P1n, Wn = T @ e, T @ P1 @ D, W @ T.T
    Be = np.linalg.svd(en.reshape(1, 3))[2][1:].T                     # (3, 2) chart orthogonal to e
    p1v = P1n.ravel() / np.linalg.norm(P1n)
    Bp = np.linalg.svd(p1v.reshape(1, 12))[2][1:].T                   # (12, 11) chart orthogonal to P1
    state = {"W": _refine_points(en, p1v.reshape(3, 4), Wn, q0, q2, q1)}

    def batch(X):
        # B camera sets at once (a step, or the 13 finite differences).  The points start from their optimum
        # at the last accepted cameras: three Gauss-Newton steps from there converge to machine precision for
        # the small moves of a step or a finite difference.
        e_b = en + X[:, :2] @ Be.T
        P_b = (p1v + X[:, 2:] @ Bp.T).reshape(-1, 3, 4)
        W_b = _refine_points(e_b, P_b, np.broadcast_to(state["W"], (X.shape[0],) + state["W"].shape), q0, q2, q1,
                             iterations=3)
        return _residuals_batch(e_b, P_b, W_b, q0, q2, q1)

    def fun(x):
        return batch(x[None])[0]

    def jac(x, r):
        h = 1.5e-8 * np.maximum(1.0, np.abs(x))
        return (batch(x[None, :] + np.diag(h)) - r[None, :]).T / h[None, :]

    def accepted(x):  # the points at their optimum for the new cameras; returns the residual there
        e_, P_ = en + Be @ x[:2], (p1v + Bp @ x[2:]).reshape(3, 4)
        state["W"] = _refine_points(e_, P_, state["W"], q0, q2, q1, iterations=4)
        return _residuals_batch(e_[None], P_[None], state["W"][None], q0, q2, q1)[0]

    x = _huber_lm(fun, np.zeros(13), f_scale * s, accepted, jac=jac)
    ee, PP = en + Be @ x[:2], (p1v + Bp @ x[2:]).reshape(3, 4)
    WW = _refine_points(ee, PP, state["W"], q0, q2, q1)
    Di = np.eye(4)
    Di[:3, :3] = T
    return Ti @ ee, Ti @ PP @ Di, WW @ Ti.T


def _huber_lm(fun, x0: np.ndarray, f_scale: float, accepted=None, jac=None, max_iterations: int = 40,
              step_sigmas: float = 0.01) -> np.ndarray:
    """Levenberg-Marquardt on a small dense problem with the Huber loss (IRLS weights min(1, f / |r|)).

    Minimises sum rho(r_i) with rho = r^2 inside f_scale, 2 f |r| - f^2 outside (scipy's "huber").
    ``jac(x, r)`` the Jacobian (default: forward differences of ``fun``); Marquardt's diagonal damping
    (scale invariant, as x_scale="jac"); ``accepted(x)`` is called after every accepted step (to
    warm-start inner solves) and returns the residual at x.  Stops when a step is below ``step_sigmas`` standard deviations of the
    estimate (its cost decrease ~ step^T A step < step_sigmas^2 sigma^2, sigma^2 >= cost / m): the
    reduced bundle problem converges only linearly (its weak direction is curved), and the last
    digits it would chase are far inside the uncertainty.
    Written out rather than scipy's trf because trf takes an SVD of the Jacobian at every step, and
    that LAPACK call is ~100 x slower with threaded OpenBLAS on a loaded machine than the 13 x 13 solve.
    """
    def cost(r):
        a = np.abs(r)
        return float(np.sum(np.where(a <= f_scale, a * a, 2.0 * f_scale * a - f_scale * f_scale)))

    def fd(x, r):
        J = np.empty((r.size, x.size))
        for k in range(x.size):
            h = 1.5e-8 * max(1.0, abs(x[k]))
            dx = np.zeros_like(x)
            dx[k] = h
            J[:, k] = (fun(x + dx) - r) / h
        return J

    jac = fd if jac is None else jac
    x = np.asarray(x0, np.float64).copy()
    r = fun(x)
    c = cost(r)
    lam = 1e-3
    for _ in range(max_iterations):
        J = jac(x, r)
        w = np.minimum(1.0, f_scale / np.maximum(np.abs(r), 1e-300))
        Jw = J * w[:, None]
        A, g = Jw.T @ J, Jw.T @ r
        dA = np.maximum(np.diag(A), 1e-300)
        for _ in range(12):
            try:
                step = np.linalg.solve(A + lam * np.diag(dA), -g)
            except np.linalg.LinAlgError:
                step = None
            if step is not None and np.all(np.isfinite(step)):
                rn = fun(x + step)
                cn = cost(rn) if np.all(np.isfinite(rn)) else np.inf
                if cn < c:
                    break
            lam *= 5.0
        else:
            return x  # no step reduces the cost: at the optimum (within the damping)
        x, r, gain, c = x + step, rn, c - cn, cn
        if accepted is not None:
            r = accepted(x)
        lam = max(lam / 5.0, 1e-12)
        if gain <= step_sigmas ** 2 * c / r.size:
            break
    return x


def _g_uncertainty(e, P1, W, p0, p2, p1, sigma: float) -> tuple[float, float, float]:
    """Relative standard deviation |std G|_F / |G|_F of G = M^-1 (det 1): (first order, jackknife, largest influence).

    First-order propagation (H&Z sec. 5.2): cov(x) = sigma^2 (J^T J)^-1 over the 13 camera parameters of
    the reduced bundle Jacobian J (the points are re-triangulated inside the residual, so their noise is
    accounted for), then cov(G) = D cov(x) D^T with D = dG/dx.  Near-coplanar tracks make it large (the
    P1 + v pi^T family).  It trusts one noise sigma for every track, and G rests on the few tracks off the
    dominant plane, which are often the worst ones (features on a small box's edges: 5 x the noise of the
    plane's), so it can be optimistic by that factor.  The jackknife does not trust sigma: each track is
    left out in turn (one Gauss-Newton step from the optimum, exact for the linearised problem:
    dx_i = (J^T J - J_i^T J_i)^-1 J_i^T r_i) and the spread of the n values of G is the standard
    deviation ((n-1)/n sum |dG_i - mean|^2, Efron-Stein); a single bad track shows as a large influence.
    """
    Be = np.linalg.svd(e.reshape(1, 3))[2][1:].T
    p1v = P1.ravel() / np.linalg.norm(P1)
    Bp = np.linalg.svd(p1v.reshape(1, 12))[2][1:].T
    W = _refine_points(e, p1v.reshape(3, 4), W, p0, p2, p1)

    def res(x):
        ee, PP = e + Be @ x[:2], (p1v + Bp @ x[2:]).reshape(3, 4)
        WW = _refine_points(ee, PP, W, p0, p2, p1, iterations=3)
        return np.concatenate([_project(P, WW) - p for P, p in zip(_cameras(ee, PP), (p0, p2, p1))], axis=1).ravel()

    def gmat(x):
        M = (p1v + Bp @ x[2:]).reshape(3, 4)[:, :3]
        G = np.linalg.inv(M)
        return (G / np.cbrt(np.linalg.det(G))).ravel()

    # The 13 parameters differ in effect by ~1e6 (P1 mixes entries ~1e-4 and ~1e2): one step for all and
    # an unscaled (J^T J)^-1 (condition ~1e16) lose exactly the weak direction (the P1 + v pi^T family)
    # and made this estimate 2-3 x optimistic.  So: a first pass finds each column's size, central
    # differences with a step that moves the residuals by ~1e-3 px rms, and the columns are scaled
    # before the inversion (Jacobi: the condition that is left is the problem's own).
    r0, g0 = res(np.zeros(13)), gmat(np.zeros(13))
    h = np.r_[np.full(2, 1e-7 * np.linalg.norm(e)), np.full(11, 1e-8)]
    size = np.empty(13)
    for k in range(13):
        dx = np.zeros(13)
        dx[k] = h[k]
        size[k] = np.linalg.norm(res(dx) - r0) / h[k]
    if not np.all(np.isfinite(size) & (size > 0)):
        return float("inf"), float("inf"), float("inf")
    h = 1e-3 * np.sqrt(r0.size) / size
    J = np.empty((r0.size, 13))
    D = np.empty((9, 13))
    for k in range(13):
        dx = np.zeros(13)
        dx[k] = h[k]
        J[:, k] = (res(dx) - res(-dx)) / (2 * h[k])
        D[:, k] = (gmat(dx) - gmat(-dx)) / (2 * h[k])
    sc = 1.0 / np.linalg.norm(J, axis=0)
    J, D = J * sc, D * sc  # scaled parameters x / sc: same covariance of G
    A = J.T @ J
    gn = float(np.linalg.norm(g0))
    try:
        covG = D @ (sigma ** 2 * np.linalg.inv(A)) @ D.T
    except np.linalg.LinAlgError:
        return float("inf"), float("inf"), float("inf")
    first = float(np.sqrt(max(np.trace(covG), 0.0)) / gn)
    # leave-one-track-out (rows 6i..6i+5 are track i: views initial, probe, goal), vectorised over tracks
    n = p0.shape[0]
    Jb, rb = J.reshape(n, 6, 13), r0.reshape(n, 6)
    Ai = A[None] - np.einsum("nki,nkj->nij", Jb, Jb)
    bi = np.einsum("nki,nk->ni", Jb, rb)
    with np.errstate(all="ignore"):
        try:
            dG = np.linalg.solve(Ai, bi[..., None])[..., 0] @ D.T
        except np.linalg.LinAlgError:  # a track without which G is undetermined: G rests on it alone
            return first, float("inf"), float("inf")
    if not np.all(np.isfinite(dG)):
        return first, float("inf"), float("inf")
    jack = float(np.sqrt((n - 1) / n * np.sum((dG - dG.mean(axis=0)) ** 2)) / gn)
    return first, jack, float(np.linalg.norm(dG, axis=1).max() / gn)


def _plane_parallax(p0: np.ndarray, p2: np.ndarray, thr_px: float) -> tuple[np.ndarray, np.ndarray | None]:
    """(|H p0 - p2| (n,) px, H) against the dominant INITIAL-PROBE homography (robust fit, then LS on its inliers)."""
    import cv2

    H, mH = cv2.findHomography(p0, p2, cv2.USAC_MAGSAC, thr_px, maxIters=5000, confidence=0.999)
    if H is None or not np.all(np.isfinite(H)):
        return np.full(p0.shape[0], np.inf), None
    q = homog(p0) @ H.T
    return np.linalg.norm(q[:, :2] / q[:, 2:3] - p2, axis=1), H


# ------------------------------------------------------------------------------------------ the probe check


@dataclass(frozen=True)
class TranslationTest:
    """Was the INITIAL-PROBE motion a pure translation?  The numbers of :func:`probe_translation_test`.

    Attributes
    ----------
    is_translation : the verdict (False: refuse the probe).
    statistic : the likelihood-ratio statistic (chi-square, ``dof`` degrees of freedom under a pure translation;
        each track's term capped at ``TRANSLATION_CAP_SIGMAS``^2, so a few mismatches cannot make it).
    dof : degrees of freedom of the test (6, fewer when the tracks do not determine every deviation).
    excess_px : rms (px) of the epipolar error that a general motion explains and a pure translation cannot
        (the larger of sigma sqrt(statistic / tracks) and the difference of the two robust errors below).
    excess_limit_px : the excess that counts as a rotation: ``PROBE_EXCESS_RATIO`` x the median probe flow.
    translation_error_px, general_error_px : robust rms Sampson error (1.4826 x median |d|, px) of the pure
        translation and of the general motion on the compared tracks.
    noise_px : the noise estimate (px, Sampson distance) the statistic is measured in.
    flow_px : median probe flow |p2 - p0| (px) of the compared tracks.
    tracks : number of compared tracks; fit_fraction : share of all tracks within 4 x ``ransac_px`` of the translation.
    off_translation : tracks that fit a general motion (``rigid_tracks`` of them, robust F) but lie beyond
        4 x ``ransac_px`` of every pure translation.
    e : (3,) the epipole (unit, sign arbitrary) of the pure-translation model.
    inliers : (n,) tracks within the inlier threshold of the pure translation.
    """

    is_translation: bool
    statistic: float
    dof: int
    excess_px: float
    excess_limit_px: float
    translation_error_px: float
    general_error_px: float
    noise_px: float
    flow_px: float
    tracks: int
    fit_fraction: float
    off_translation: int
    rigid_tracks: int
    e: np.ndarray
    inliers: np.ndarray

    @property
    def detectable_px(self) -> float:
        """The smallest excess (px) the statistic can tell from noise: n (excess / sigma)^2 = PROBE_TEST_STAT."""
        return float(self.noise_px * np.sqrt(PROBE_TEST_STAT / max(self.tracks, 1)))

    def evidence(self) -> str:
        """The numbers behind the verdict, for a message."""
        if not (self.statistic > PROBE_TEST_STAT and self.excess_px > self.excess_limit_px) and self.off_translation:
            return (f"{self.off_translation} of the {self.rigid_tracks} tracks that fit one rigid motion are far from the "
                    "epipolar lines of every pure translation")
        return (f"epipolar error {self.translation_error_px:.3f} px for a pure translation vs {self.general_error_px:.3f} px "
                f"for a general motion, test statistic {self.statistic:.0f}, limit {PROBE_TEST_STAT:g}")

    def as_checks(self) -> dict[str, Any]:
        f = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731  (None: not measured)
        return {"probe_is_translation": bool(self.is_translation), "translation_stat": f(self.statistic),
                "translation_stat_dof": int(self.dof), "translation_excess_px": f(self.excess_px),
                "translation_excess_limit_px": f(self.excess_limit_px),
                "translation_error_px": f(self.translation_error_px), "general_error_px": f(self.general_error_px),
                "translation_noise_px": f(self.noise_px), "translation_detectable_px": f(self.detectable_px),
                "translation_tracks": int(self.tracks),
                "translation_fit_fraction": float(self.fit_fraction), "translation_off_tracks": int(self.off_translation),
                "rigid_tracks": int(self.rigid_tracks)}


def probe_translation_test(p0_px: np.ndarray, p2_px: np.ndarray, *, ransac_px: float = RANSAC_PX,
                           e: np.ndarray | None = None, inliers: np.ndarray | None = None) -> TranslationTest:
    """Test the pure-translation model ``F = [e]_x`` (2 dof) of the INITIAL (p0) - PROBE (p2) tracks against a general motion.

    A pure translation moves every point along the line through the epipole e (H&Z result 9.8, F
    skew-symmetric); any rotation adds a symmetric part.  The reference is the general F *linearised
    around the translation*, ``F = [e]_x + Delta`` with Delta symmetric (6 more parameters: the
    score test of the nested models).  Why not a general F fitted on its own: on a plane (or a mostly
    planar scene) the general F is not unique (``[e']_x H`` fits for every e', H&Z sec. 11.9), so its
    non-linear fit over-fits the noise far beyond 6 parameters and passes through mismatches;
    linearised, the alternative is a linear regression whose gain is chi-square(6) under a pure
    translation on any scene.

    Robust and symmetric: both models are scored on one set of tracks (those within 4 x ``ransac_px``
    of the translation), each fitted by least squares truncated at ``TRANSLATION_CAP_SIGMAS`` x the
    noise (MSAC's cost, also the statistic's), so a few mismatches cannot fake a rotation.  Refused
    (``is_translation`` False) when the statistic exceeds ``PROBE_TEST_STAT`` *and* the excess
    epipolar error exceeds ``PROBE_EXCESS_RATIO`` x the median probe flow (the bias an undetected
    rotation gives G scales with excess / flow; a 0.005 px model error seen by thousands of tracks is
    significant but harmless), or when more than ``PROBE_MAX_OFF_TRANSLATION`` of the tracks that fit
    a general motion (robust F) are far from every pure translation (far points moved across the lines).

    What it can see: a rotation omega leaves an excess of about kappa f omega (f the focal in px,
    kappa ~ 0.02-0.04 for axes in the image plane, ~0.15 about the optical axis: the rest is absorbed
    by the epipole and the depths), the same for a short or a long probe; it is detected when
    n (excess / sigma)^2 > ``PROBE_TEST_STAT`` (n tracks, sigma the noise).  The harm of an undetected
    rotation grows as the probe gets shorter (docs/accuracy-routes.md).

    ``p0_px``, ``p2_px``: (n, 2) ideal pixels.  ``e``/``inliers``: a robust epipole already estimated
    (``epipole.estimate_epipole``), else it is estimated here.
    """
    p0 = np.asarray(p0_px, np.float64).reshape(-1, 2)
    p2 = np.asarray(p2_px, np.float64).reshape(-1, 2)
    thr = float(ransac_px)
    if e is None or inliers is None:
        e, inliers, _ = estimate_epipole(p0, p2, None, threshold_px=thr)
    e = np.asarray(e, np.float64) / np.linalg.norm(e)
    n = p0.shape[0]
    S = np.abs(sampson_px(skew(e), p0, p2)) <= 4.0 * thr  # gross mismatches out (the noise untruncated)
    nS = int(S.sum())

    flow_px = float(np.median(np.linalg.norm(p2[S] - p0[S], axis=1))) if nS else 0.0

    def verdict(ok, stat=np.nan, dof=6, excess=np.nan, rT=np.nan, rF=np.nan, sig=np.nan, k=nS, off=0, nF=0, limit=np.nan):
        return TranslationTest(bool(ok), float(stat), int(dof), float(excess), float(limit), float(rT), float(rF), float(sig),
                               flow_px, int(k), nS / max(n, 1), int(off), int(nF), e, np.asarray(inliers, bool))

    # Tracks of one rigid motion (a general F, robust) that no pure translation explains: a rotated probe
    # moves far points (small translation flow) across the epipolar lines.  A general F on a plane is not
    # unique and may pass through a few mismatches, so only a share counts (PROBE_MAX_OFF_TRANSLATION).
    import cv2

    cv2.setRNGSeed(0)
    F, mF = cv2.findFundamentalMat(p0, p2, cv2.USAC_MAGSAC, thr, 0.9999, 10000)
    if F is not None and F.shape == (3, 3) and mF is not None:
        on_F = np.abs(sampson_px(F, p2, p0)) <= thr  # OpenCV's F: p2^T F p0 = 0
        n_F, n_off = int(on_F.sum()), int((on_F & ~S).sum())
    else:
        n_F = n_off = 0
    off_rigid = n_off > max(PROBE_MAX_OFF_TRANSLATION * n_F, 10)
    if nS < max(MIN_INLIERS, 12):  # too few tracks to test (the caller refuses too few that fit the translation)
        return verdict(not off_rigid, off=n_off, nF=n_F)
    a0, a2 = p0[S], p2[S]
    x0, x2 = homog(a0), homog(a2)
    E = skew(e)
    l2, l0 = x2 @ E.T, x0 @ E  # epipolar lines in image 0 (of p2) and in image 2 (of p0)
    den = np.sqrt(l2[:, 0] ** 2 + l2[:, 1] ** 2 + l0[:, 0] ** 2 + l0[:, 1] ** 2)
    den = np.maximum(den, 1e-300)
    r = np.einsum("ij,ij->i", x0, l2) / den  # signed Sampson distance of the translation (px)
    # Jacobians of the Sampson distance r = alg / den.  For e the denominator's change must be kept
    # (d r = (d alg - r d den) / den): without it the two columns carry r itself times a smooth factor
    # and the regression "explains" the noise (on a plane most of it).  Delta's columns do not need it
    # (measured: the same statistic with and without it).
    B = np.linalg.svd(e.reshape(1, 3))[2][1:].T  # tangent plane of the unit epipole (its scale is no parameter)
    JT = np.empty((nS, 2))
    for k in range(2):
        d = B[:, k]
        dl2, dl0 = np.cross(d, x2), np.cross(x0, d)  # l2 = e x x2, l0 = x0 x e
        dden = (l2[:, 0] * dl2[:, 0] + l2[:, 1] * dl2[:, 1] + l0[:, 0] * dl0[:, 0] + l0[:, 1] * dl0[:, 1]) / den
        JT[:, k] = (np.einsum("ij,ij->i", x0, dl2) - r * dden) / den
    T = _norm2d(np.vstack([a0, a2]))
    y0, y2 = x0 @ T.T, x2 @ T.T  # normalised coordinates: a congruence of the basis, same span, better conditioned
    sym = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    JD = np.stack([(y0[:, i] * y2[:, j] + y0[:, j] * y2[:, i]) / (1.0 + (i == j)) for i, j in sym], axis=1) / den[:, None]
    JT /= np.linalg.norm(JT, axis=0)
    JD /= np.linalg.norm(JD, axis=0)
    J = np.hstack([JT, JD])
    sv = np.linalg.svd(J, compute_uv=False)
    dof = int(np.sum(sv > 1e-8 * sv[0])) - 2
    if dof <= 0:
        return verdict(not off_rigid, dof=0, off=n_off, nF=n_F)
    # Each model is fitted by iteratively reweighted least squares truncated at c = TRANSLATION_CAP_SIGMAS
    # sigma (MSAC's cost, min(d^2, c^2)), so neither is pulled by a mismatch the other one ignores; sigma is
    # the general model's (it fits whether or not the probe rotated).
    sig = max(_MAD * float(np.median(np.abs(r))), TRANSLATION_NOISE_FLOOR_PX)
    wF = np.ones(nS, bool)
    for _ in range(5):
        c = TRANSLATION_CAP_SIGMAS * sig
        rF = r - J @ np.linalg.lstsq(J[wF], r[wF], rcond=None)[0]
        w_new = np.abs(rF) <= c
        if w_new.sum() < 12:
            break
        sig = max(float(np.sqrt(np.sum(rF[w_new] ** 2) / max(w_new.sum() - 8, 1) / _TRUNC3)), TRANSLATION_NOISE_FLOOR_PX)
        if np.array_equal(w_new, wF):
            break
        wF = w_new
    c = TRANSLATION_CAP_SIGMAS * sig
    rF = r - J @ np.linalg.lstsq(J[wF], r[wF], rcond=None)[0]
    wT, rT = np.abs(r) <= c, r
    for _ in range(5):
        if wT.sum() < 3:
            break
        rT = r - JT @ np.linalg.lstsq(JT[wT], r[wT], rcond=None)[0]
        w_new = np.abs(rT) <= c
        if np.array_equal(w_new, wT):
            break
        wT = w_new
    stat = float(np.sum(np.minimum(rT ** 2, c ** 2) - np.minimum(rF ** 2, c ** 2)) / sig ** 2)
    # the size of the effect, two ways: the rms the statistic implies (capped per track, so it saturates
    # near 3 sigma for a large rotation, and is precise) and a median-based one (each model's scale corrected
    # for its parameters: no saturation, but noisy at high noise); a few chased mismatches move neither
    sT = _MAD * float(np.median(np.abs(rT))) * np.sqrt(nS / max(nS - 2, 1))
    sF = _MAD * float(np.median(np.abs(rF))) * np.sqrt(nS / max(nS - 8, 1))
    excess = max(float(np.sqrt(max(0.0, sT ** 2 - sF ** 2))), sig * float(np.sqrt(max(stat, 0.0) / nS)))
    limit = max(PROBE_EXCESS_RATIO * float(flow_px), TRANSLATION_NOISE_FLOOR_PX)
    rotated = (stat > PROBE_TEST_STAT and excess > limit) or off_rigid
    return verdict(not rotated, stat, dof, excess, sT, sF, sig, int(wF.sum()), n_off, n_F, limit)


# ------------------------------------------------------------------------------------------ main


def estimate_probe(p0_px: np.ndarray, p2_px: np.ndarray, p1_px: np.ndarray, *, ransac_px: float = RANSAC_PX,
                   check_translation: bool = True, check_uncertainty: bool = True) -> ProbeResult:
    """G, g, Z0, Z1 from tracks in the initial (p0), probe (p2) and goal (p1) images, without K.

    ``p0_px``, ``p2_px``, ``p1_px``: (n, 2) ideal (undistorted) pixels of the same n tracks.  The probe
    view must be the initial camera translated without rotation.  ``check_translation=False`` skips
    the refusal of a rotated probe, ``check_uncertainty=False`` that of an undetermined G (too few
    tracks off the dominant plane, relative standard deviation above ``MAX_G_REL_STD``): the numbers
    are still in ``checks`` and the reasons in ``warnings`` (for benchmarks: what a rule prevents).

    The refusal rules (each one line with its numbers and a hint; exit 5): too few tracks, too short
    a probe, a probe that was not a pure translation (``probe_translation_test``), fewer than
    ``MIN_OFF_PLANE`` tracks off the dominant plane (coplanar within noise: G undetermined without
    K), G's relative standard deviation above ``MAX_G_REL_STD`` (the larger of the first-order and
    the jackknife estimates: it covers the features G rests on being worse than the others), a
    failed resection.
    """
    import cv2

    cv2.setRNGSeed(0)  # USAC draws from OpenCV's global RNG: same input -> same output
    p0 = np.asarray(p0_px, np.float64).reshape(-1, 2)
    p2 = np.asarray(p2_px, np.float64).reshape(-1, 2)
    p1 = np.asarray(p1_px, np.float64).reshape(-1, 2)
    n = p0.shape[0]
    if p2.shape[0] != n or p1.shape[0] != n:
        raise EstimationError(f"the probe tracks have {n} initial, {p2.shape[0]} probe and {p1.shape[0]} goal points",
                              hint="give one row per track seen in all three views")
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p2)) and np.all(np.isfinite(p1))):
        raise EstimationError("the probe tracks contain NaN or inf")
    if n < MIN_TRACKS:
        raise EstimationError(
            f"only {n} tracks are seen in all three views (initial, probe, goal); the probe route needs at least {MIN_TRACKS}",
            hint="make the probe translation smaller so the probe view sees the same scene, use --features sift, "
                 "or give --matches FILE with u2,v2 columns")
    warnings: list[str] = []
    checks: dict[str, Any] = {"tracks": int(n)}
    thr = float(ransac_px)

    # ---------------------------------------------------------------- 1. the probe: F = [e]_x (eq. 3, G = I)
    flow = np.linalg.norm(p2 - p0, axis=1)
    checks["probe_flow_median_px"] = float(np.median(flow))
    if checks["probe_flow_median_px"] < MIN_PROBE_FLOW_PX:
        raise EstimationError(
            f"the probe moved the image points by only {checks['probe_flow_median_px']:.2f} px (median; need {MIN_PROBE_FLOW_PX:g})",
            hint="translate the camera further between the initial and the probe view (a few cm at 0.5 m), "
                 "and check that the probe is not the initial image")
    e, inl_T, _ = estimate_epipole(p0, p2, None, threshold_px=thr)
    checks["probe_inliers"] = int(inl_T.sum())
    test = probe_translation_test(p0, p2, ransac_px=thr, e=e, inliers=inl_T)
    checks.update(test.as_checks())
    rotated = not test.is_translation
    if rotated:
        msg = f"the probe was not a pure translation: its points do not move radially from one epipole ({test.evidence()})"
        if check_translation:
            raise EstimationError(msg, hint="translate the robot flange without any rotation between the initial and the "
                                            "probe view, or " + _HINT_NO_K)
        warnings.append(msg)
    elif np.isfinite(test.detectable_px) and test.detectable_px > PROBE_WEAK_RATIO * test.flow_px:
        warnings.append(
            f"the probe check is weak: at this noise ({test.noise_px:.2f} px) and track count ({test.tracks}) it cannot see a "
            f"probe rotation that leaves less than {test.detectable_px:.2f} px of epipolar error ({1000 * test.detectable_px / test.flow_px:.1f} "
            f"per mille of the probe flow), and such a rotation can bias G by several %: make sure the probe was a pure "
            "translation (a robot move), or use a longer probe or more tracks")
    if inl_T.sum() < MIN_INLIERS:
        raise EstimationError(f"only {int(inl_T.sum())} of {n} tracks fit the probe translation",
                              hint="check that the probe view is the initial view translated (not another scene)")

    # ---------------------------------------------------------------- 2. affine reconstruction, w0 = Z0 p0
    Z0, Z2 = depths_given_epipole(p0, p2, np.eye(3), e)
    ok = inl_T & np.isfinite(Z0)
    if np.median(Z0[ok]) < 0:  # e is known up to sign: the points are in front of the cameras
        e, Z0, Z2 = -e, -Z0, -Z2
    ok &= (Z0 > 0) & (Z2 > 0)
    if ok.sum() < MIN_INLIERS:
        raise EstimationError(f"only {int(ok.sum())} tracks lie in front of the initial and probe cameras",
                              hint="check the order of the views (initial, probe, goal)")
    s = 1.0 / float(np.median(Z0[ok]))
    e = e * s
    W = homog(p0) * (Z0 * s)[:, None]

    # ---------------------------------------------------------------- 3. resection of P1 = [M | m] (w0 -> p1)
    idx = np.flatnonzero(ok)
    thr1 = 2.0 * thr  # w0 carries the probe's depth noise into the goal view

    def rescore(P):
        # each track triangulated from the three views with this goal camera, then its largest reprojection
        # error: MSAC at the inlier threshold (the probe's depth noise no longer decides)
        Wc = _triangulate3(_cameras(e, P), [p0[idx], p2[idx], p1[idx]])
        Wc = _refine_points(e, P, np.where(np.isfinite(Wc), Wc, W[idx]), p0[idx], p2[idx], p1[idx], iterations=2)
        with np.errstate(invalid="ignore"):
            r = _residuals(e, P, Wc, p0[idx], p2[idx], p1[idx]).max(axis=1)
        r = np.where(np.isfinite(r) & (Wc[:, 2] > 0), r, np.inf)
        return float(np.minimum(r ** 2, thr1 ** 2).sum()), r <= thr1

    P1, inl1, rinfo = _resect(W[idx], p1[idx], p0[idx], thr1, rescore=rescore)
    checks["resection_hypothesis"] = rinfo["hypothesis"]
    checks["resection_coplanar_samples_skipped"] = rinfo["coplanar_samples_skipped"]
    checks["resection_inliers"] = int(inl1.sum())
    if inl1.sum() < MIN_INLIERS:
        raise EstimationError(f"only {int(inl1.sum())} of {idx.size} tracks fit one goal camera",
                              hint="check that the goal view shows the same rigid scene, or " + _HINT_NO_K)

    # ---------------------------------------------------------------- 4. bundle adjustment over the three views
    cand = idx  # every probe inlier is re-triangulated with the three cameras; those that reproject are kept
    par_all, _ = _plane_parallax(p0, p2, thr)
    keep = idx[inl1]
    for _round in range(3):
        # the cameras from a spread subset (all tracks off the dominant plane first: they fix G)
        sub = _ba_subset(keep, par_all[keep])
        e, P1, _ = _bundle(e, P1, W[sub], p0[sub], p2[sub], p1[sub], thr)
        Wc = _refine_points(e, P1, _triangulate3(_cameras(e, P1), [p0[cand], p2[cand], p1[cand]]), p0[cand], p2[cand], p1[cand])
        res = _residuals(e, P1, Wc, p0[cand], p2[cand], p1[cand])
        good = np.all(np.isfinite(res), axis=1) & (res.max(axis=1) <= 2.0 * thr) & (Wc[:, 2] > 0)
        W = W.copy()
        W[cand[good]] = Wc[good]
        done = np.array_equal(cand[good], keep)
        keep = cand[good]
        if done or keep.size < MIN_INLIERS:
            break
    if keep.size < MIN_INLIERS:
        raise EstimationError(f"only {keep.size} tracks reproject in all three views",
                              hint="check that the three views show the same rigid scene, or " + _HINT_NO_K)
    Wk = W[keep]

    # gauge: median Z0 = 1 (zeta), det M = 1 (G = M^-1 = K R K^-1 has det 1)
    s = 1.0 / float(np.median(Wk[:, 2]))
    Wk, e = Wk * s, e * s
    P1 = np.hstack([P1[:, :3], P1[:, 3:] * s])
    d = float(np.linalg.det(P1[:, :3]))
    if not np.isfinite(d) or abs(d) < 1e-300:
        raise EstimationError("the resected goal camera is singular", hint="use views with relief, or " + _HINT_NO_K)
    P1 = P1 / np.cbrt(d)
    M, m = P1[:, :3], P1[:, 3]
    G = np.linalg.inv(M)
    g = -G @ m
    Z0k = Wk[:, 2]
    Z1k = (Wk @ M.T + m)[:, 2]
    Z2k = (Wk - e)[:, 2]
    res = _residuals(e, P1, Wk, p0[keep], p2[keep], p1[keep])
    front = (Z0k > 0) & (Z1k > 0) & (Z2k > 0)
    if not front.all():
        warnings.append(f"{int((~front).sum())} track(s) behind a camera after the refinement were dropped")
    keep, Wk, Z0k, Z1k, Z2k, res = keep[front], Wk[front], Z0k[front], Z1k[front], Z2k[front], res[front]
    if keep.size < MIN_INLIERS:
        raise EstimationError(f"only {keep.size} tracks lie in front of all three cameras",
                              hint="check the order of the views (initial, probe, goal), or " + _HINT_NO_K)
    dof = max(6 * keep.size - 3 * keep.size - 13, 1)
    sigma = float(np.sqrt(np.sum(res ** 2) / dof))  # per-coordinate noise estimate (px)
    checks["residual_rms_px"] = {name: float(np.sqrt(np.mean(res[:, k] ** 2))) for k, name in enumerate(("initial", "probe", "goal"))}
    checks["noise_px"] = sigma
    checks["kept"] = int(keep.size)

    # ---------------------------------------------------------------- 5. coplanarity guard (plane plus parallax)
    par, _H02 = _plane_parallax(p0[keep], p2[keep], thr)
    lim = max(OFF_PLANE_MIN_PX, OFF_PLANE_SIGMAS * sigma)
    n_off = int(np.sum(par > lim))
    checks["off_plane_tracks"] = n_off
    checks["plane_parallax_p90_px"] = float(np.percentile(par, 90)) if np.all(np.isfinite(par)) else None
    checks["off_plane_threshold_px"] = float(lim)
    if n_off < MIN_OFF_PLANE:
        if check_uncertainty:
            raise _coplanar_error(n_off, keep.size, lim)
        warnings.append(_coplanar_error(n_off, keep.size, lim).what)
    sub = np.isin(keep, _ba_subset(keep, par_all[keep]))
    first, jack, infl = _g_uncertainty(e, P1, Wk[sub], p0[keep[sub]], p2[keep[sub]], p1[keep[sub]], sigma)
    rel_std = max(first, jack)
    checks.update(G_rel_std=rel_std, G_rel_std_first_order=first, G_rel_std_jackknife=jack, G_max_track_influence=infl)
    if not np.isfinite(rel_std) or rel_std > MAX_G_REL_STD:
        why = ("it rests on a few tracks that disagree: leaving one out moves G by up to "
               f"{100 * infl:.1f} %" if np.isfinite(infl) and jack > 2.0 * first else
               "too little relief against the dominant plane for this noise")
        err = EstimationError(
            f"G is not determined by these tracks (relative uncertainty {100 * rel_std:.1f} %, limit "
            f"{100 * MAX_G_REL_STD:.0f} %): {why}",
            hint="plan without the probe, with --camera FILE (or --focal PX), or use views with more relief (objects off the main plane)")
        if check_uncertainty:
            raise err
        warnings.append(err.what)
    elif rel_std > WARN_G_REL_STD:
        warnings.append(f"G is uncertain (relative standard deviation {100 * rel_std:.1f} %): little relief for this noise")
    if n_off < 3 * MIN_OFF_PLANE:
        warnings.append(f"little relief: only {n_off} of {keep.size} tracks lie off the dominant plane; G rests on them")
    checks["theta_deg"] = rotation_angle_deg(G)
    checks["epipole_probe"] = [float(v) for v in e / np.linalg.norm(e)]
    return ProbeResult(G_0_from_1=G, g_0_from_1=g, e_0_from_2=e, Z0_rel=Z0k, Z1_rel=Z1k, Z2_rel=Z2k, kept=keep,
                       residual_px=res.max(axis=1), checks=checks, warnings=tuple(warnings))


# ====================================================================== the route (two-view registry)
@register_route("probe", needs_K=False)
def probe_route(p0, p1, calibration, *, p2_px=None, ransac_px: float = RANSAC_PX, exact: bool = False,
                 **_ignored) -> TwoViewModel:
    """The translation probe (``estimation.probe``): G, g and the depths from the tracks p0 (initial), ``p2_px``
    (probe: the initial camera translated without rotating) and p1 (goal), without K.

    ``p2_px`` (k, 2): ideal pixels of the same tracks in the probe view.  The probe module refuses (exit 5) a
    probe that was not a pure translation, tracks coplanar within noise and an undetermined G."""
    if p2_px is None:
        raise EstimationError("the probe route needs the tracks' points in the probe view",
                              hint="give --probe PROBE (images), --probe-index I / --probe-time S (bags), or --matches "
                                   "FILE with u2,v2 columns")
    p2 = np.asarray(p2_px, np.float64).reshape(-1, 2)
    thr = max(ransac_px, 3.0) if exact else ransac_px
    r = estimate_probe(p0, p2, p1, ransac_px=thr)  # its refusals' hints name the way out (the calibrated route)
    return TwoViewModel(route="probe", model="probe", G_0_from_1=r.G_0_from_1, g_0_from_1=r.g_0_from_1,
                        inliers=r.kept, Z0_rel=r.Z0_rel, Z1_rel=r.Z1_rel, residual_px=r.residual_px,
                        theta_deg=r.theta_deg, method="probe", warnings=r.warnings, checks=r.checks)
