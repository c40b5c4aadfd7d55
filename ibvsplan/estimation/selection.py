"""Choose the m points to plan for: a well-spread, well-fitting subset of the inliers.

Rule (deterministic, so ids are stable across runs on the same input):

1. Candidates are the inliers whose residual is at most ``max(2 x median, 0.5 px)`` and that lie at
   least ``BORDER_PX`` (25 px, a little more than the planner's default 20 px safety margin) inside the
   field of view in both images (each filter is dropped if it leaves fewer points than requested).
2. Greedy farthest-point sampling in the joint space [u0, v0, u1, v1] (each normalised
   by the image size), starting from the candidate farthest from the candidates' centroid,
   so the points are spread over both images (good conditioning for IBVS).
3. The selected points are returned sorted by their index in the input (the match order),
   which keeps the output order stable.
"""

from __future__ import annotations

import numpy as np

__all__ = ["select_points", "DEFAULT_POINTS", "spread_fraction"]

#: default ``--points``
DEFAULT_POINTS = 12
#: preferred distance of selected points from the FOV border (px)
BORDER_PX = 25.0


def select_points(p0_px: np.ndarray, p1_px: np.ndarray, residual_px: np.ndarray | None, n: int | None,
                  image_size: tuple[int, int], fov=None, border_px: float = BORDER_PX) -> np.ndarray:
    """Indices (sorted) of ``n`` well-spread points (``n`` None or >= len: all).  ``fov``: an
    ``ibvsplan.types.FOV`` (default: the whole image)."""
    m = p0_px.shape[0]
    if n is None or n >= m:
        return np.arange(m)
    if n <= 0:
        raise ValueError("n must be positive")
    cand = np.arange(m)
    if fov is None:
        from ..types import FOV

        fov = FOV.from_image_size(*image_size)
    inside = np.flatnonzero((fov.clearance(p0_px) >= border_px) & (fov.clearance(p1_px) >= border_px))
    if inside.size >= n:
        cand = inside
    if residual_px is not None and m > n:
        r = np.asarray(residual_px, float)
        good = cand[r[cand] <= max(2.0 * float(np.median(r[cand])), 0.5)]
        if good.size >= n:
            cand = good
    w, h = image_size
    X = np.hstack([p0_px[cand] / [w, h], p1_px[cand] / [w, h]])
    first = int(np.argmax(np.linalg.norm(X - X.mean(0), axis=1)))
    chosen = [first]
    d = np.linalg.norm(X - X[first], axis=1)
    d[first] = -1.0
    for _ in range(n - 1):
        k = int(np.argmax(d))
        if d[k] <= 0.0:
            # only duplicates of chosen points are left: never pick a point twice (ids must be unique)
            break
        chosen.append(k)
        d = np.minimum(d, np.linalg.norm(X - X[k], axis=1))
        d[chosen] = -1.0
    return np.sort(cand[chosen])


def spread_fraction(p_px: np.ndarray, image_size: tuple[int, int]) -> float:
    """Area of the convex hull of the points as a fraction of the image area."""
    import cv2

    if p_px.shape[0] < 3:
        return 0.0
    hull = cv2.convexHull(p_px.astype(np.float32))
    return float(cv2.contourArea(hull)) / float(image_size[0] * image_size[1])
