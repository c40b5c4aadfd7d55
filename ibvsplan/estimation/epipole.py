"""Two views with a known collineation G: the translation g (the epipole) and the depths, calibration free.

Shared by the translation probe (``probe``: INITIAL-PROBE pair, G = I) and the points at infinity
(``infinity``: G from the far matches).  Both are eq. (3) of the paper with G known:

    Z0 p0 = Z1 G p1 + g                                   (3)

so p0, G p1 and g are coplanar: ``g . (p0 x G p1) = 0``, i.e. the fundamental matrix is
``F = [g]_x G`` with ``p0^T F p1 = 0`` (Hartley & Zisserman, sec. 9.2: F of a known infinite
homography; for G = I a pure translation, ``F = [e]_x``, H&Z result 9.8).  g has 2 degrees of
freedom (up to the scale zeta), so two tracks give a hypothesis: the intersection of their
"flow lines" ``p0 x G p1``.

Pure numpy/scipy, pixels in, pixels out; no K anywhere.  Points are (n, 2) rows of ideal
(undistorted) pixels, OpenCV convention.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from .geometry import homog, rotation_angle_deg, sampson_px, skew

__all__ = ["homog", "sampson_px", "estimate_epipole", "refine_epipole", "depths_given_epipole", "skew", "RouteResult"]


class RouteResult:
    """What the results of the two routes built on this module share (``probe.ProbeResult``,
    ``infinity.InfinityResult``, frozen dataclasses with ``G_0_from_1``, ``kept``, ``checks``, ``warnings``):
    read-only validated arrays and the rotation angle of G."""

    def _freeze(self, fixed: Iterable[tuple[str, tuple[int, ...]]], indices: Iterable[str], per_kept: Iterable[str],
                unit: str) -> None:
        """Validate and freeze (for ``__post_init__``): ``fixed`` finite float arrays of the given shapes,
        ``indices`` int arrays (``kept`` among them), ``per_kept`` finite floats, one per kept ``unit``."""
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        for name, shape in fixed:
            a = np.array(getattr(self, name), np.float64)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite {shape}")
            a.setflags(write=False)
            set_(name, a)
        for name in indices:
            a = np.array(getattr(self, name), np.int64).ravel()
            a.setflags(write=False)
            set_(name, a)
        for name in per_kept:
            a = np.array(getattr(self, name), np.float64).ravel()
            if a.shape != self.kept.shape or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite, one value per kept {unit}")
            a.setflags(write=False)
            set_(name, a)
        set_("checks", dict(self.checks))
        set_("warnings", tuple(self.warnings))

    @property
    def theta_deg(self) -> float:
        """Rotation angle of G (similar to R: same eigenvalues, so trace G = 1 + 2 cos theta)."""
        return rotation_angle_deg(self.G_0_from_1)


def _similarity(p: np.ndarray) -> np.ndarray:
    """Hartley normalisation (3, 3): centroid to 0, mean distance sqrt(2)."""
    c = p.mean(axis=0)
    d = float(np.mean(np.linalg.norm(p - c, axis=1)))
    s = np.sqrt(2.0) / max(d, 1e-12)
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def refine_epipole(g: np.ndarray, G: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """g (unit) minimising the Sampson error of F = [g]_x G on the tracks (2 dof: a chart on the unit sphere)."""
    from scipy.optimize import least_squares

    g = g / np.linalg.norm(g)
    B = np.linalg.svd(g.reshape(1, 3))[2][1:].T  # (3, 2) orthonormal basis of the tangent plane

    def fun(a):
        gg = g + B @ a
        return sampson_px(skew(gg) @ G, p0, p1)

    sol = least_squares(fun, np.zeros(2), method="lm", xtol=1e-12, ftol=1e-12)
    out = g + B @ sol.x
    return out / np.linalg.norm(out)


def estimate_epipole(p0_px: np.ndarray, p1_px: np.ndarray, G: np.ndarray | None = None, *, threshold_px: float = 1.5,
                     iterations: int = 1000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robust g (unit 3-vector, sign arbitrary) with ``F = [g]_x G`` from tracks p0 (view 0), p1 (view 1).

    RANSAC over 2-track samples (g = intersection of the two flow lines ``p0 x G p1``), MSAC score on
    the Sampson distance, then a Sampson least-squares refinement on the inliers.  Deterministic
    (seeded).  Returns (g (3,), inlier mask (n,), Sampson distance (n,) px).  ``G`` None = identity (a
    pure translation between the views).
    """
    p0 = np.asarray(p0_px, np.float64).reshape(-1, 2)
    p1 = np.asarray(p1_px, np.float64).reshape(-1, 2)
    G = np.eye(3) if G is None else np.asarray(G, np.float64)
    n = p0.shape[0]
    if n < 2:
        raise ValueError("need at least 2 tracks")
    # Normalised coordinates for the linear steps: with one similarity T for both images,
    # T^-T [g]_x T^-1 is proportional to [T g]_x, so the skew structure survives (q1 = T G p1).
    T = _similarity(np.vstack([p0, p1]))
    q0 = homog(p0) @ T.T
    q1 = homog(p1) @ G.T @ T.T
    lines = np.cross(q0, q1)
    lines /= np.maximum(np.linalg.norm(lines, axis=1, keepdims=True), 1e-300)
    thr2 = threshold_px ** 2
    rng = np.random.default_rng(seed)
    best_score, best_g = np.inf, None
    Ti = np.linalg.inv(T)
    pairs = rng.integers(0, n, size=(iterations, 2))
    cand = np.cross(lines[pairs[:, 0]], lines[pairs[:, 1]])  # (iterations, 3) hypotheses, normalised frame
    ok = (pairs[:, 0] != pairs[:, 1]) & (np.linalg.norm(cand, axis=1) > 1e-9)
    for h in cand[ok]:
        g = Ti @ h
        d2 = sampson_px(skew(g) @ G, p0, p1) ** 2
        score = float(np.minimum(d2, thr2).sum())  # MSAC
        if score < best_score:
            best_score, best_g = score, g
    if best_g is None:
        # all tracks on one flow line (or n == 2): least squares
        best_g = Ti @ np.linalg.svd(lines, full_matrices=False)[2][-1]
    inl = sampson_px(skew(best_g) @ G, p0, p1) ** 2 <= thr2
    g = best_g / np.linalg.norm(best_g)
    if inl.sum() >= 3:
        # linear least squares on the inliers (normalised), then the Sampson refinement
        h = np.linalg.svd(lines[inl], full_matrices=False)[2][-1]
        g_ls = Ti @ h
        g_ls /= np.linalg.norm(g_ls)
        if g_ls @ g < 0:
            g_ls = -g_ls
        g = refine_epipole(g_ls, G, p0[inl], p1[inl])
        d = sampson_px(skew(g) @ G, p0, p1)
        inl = d ** 2 <= thr2
        if inl.sum() >= 3:
            g = refine_epipole(g, G, p0[inl], p1[inl])
    d = sampson_px(skew(g) @ G, p0, p1)
    return g, d ** 2 <= thr2, d


def depths_given_epipole(p0_px: np.ndarray, p1_px: np.ndarray, G: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depths (Z0, Z1) (n,) solving eq. (3) ``Z0 p0 = Z1 G p1 + g`` per track in least squares.

    The 3 x 2 system [p0, -G p1] [Z0, Z1]^T = g; its scale is that of g.  Tracks with no parallax
    (p0 parallel to G p1) get NaN.
    """
    x0 = homog(p0_px)
    x1 = homog(p1_px) @ np.asarray(G, np.float64).T
    # normal equations of the 2-unknown system, vectorised over tracks
    a11 = np.einsum("ij,ij->i", x0, x0)
    a12 = -np.einsum("ij,ij->i", x0, x1)
    a22 = np.einsum("ij,ij->i", x1, x1)
    b1 = x0 @ g
    b2 = -(x1 @ g)
    det = a11 * a22 - a12 ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = det / np.maximum(a11 * a22, 1e-300)
        Z0 = np.where(rel > 1e-14, (a22 * b1 - a12 * b2) / det, np.nan)
        Z1 = np.where(rel > 1e-14, (a11 * b2 - a12 * b1) / det, np.nan)
    return Z0, Z1
