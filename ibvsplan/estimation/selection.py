"""Choose the m points to plan for: a well-spread, well-fitting subset of the inliers.

Rule (deterministic, so ids are stable across runs on the same input):

0. Only inliers confirmed by their neighbours (verification stage) are candidates, and the field of view
   must contain them in both images.
1. Candidates are the inliers whose residual is at most ``max(2 x median, 0.5 px)``, that lie at
   least ``BORDER_PX`` (25 px, a little more than the planner's default 20 px safety margin) inside the
   field of view in both images, that agree with their neighbours within ``verification.WELL_SUPPORTED_PX``,
   and whose descriptor ratio has a margin (``verification.RATIO_MARGIN``
   below the ratio test's threshold) (each filter is dropped if it leaves fewer points than requested).
2. Greedy farthest-point sampling in the joint space [u0, v0, u1, v1] (each normalised
   by the image size), starting from the candidate farthest from the candidates' centroid,
   so the points are spread over both images (good conditioning for IBVS).
3. The selected points are returned sorted by their index in the input (the match order),
   which keeps the output order stable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import spread_fraction
from .verification import RATIO_MARGIN, WELL_SUPPORTED_PX

__all__ = ["select_points", "DEFAULT_POINTS", "spread_fraction", "Selection", "select"]

#: default ``--points``
DEFAULT_POINTS = 12
#: preferred distance of selected points from the FOV border (px)
BORDER_PX = 25.0


def select_points(p0_px: np.ndarray, p1_px: np.ndarray, residual_px: np.ndarray | None, n: int | None,
                  image_size: tuple[int, int], fov=None, border_px: float = BORDER_PX, prefer=()) -> np.ndarray:
    """Indices (sorted) of ``n`` well-spread points (``n`` None or >= len: all).  ``fov``: an
    ``ibvsplan.types.FOV`` (default: the whole image).  ``prefer``: boolean masks (m,), applied in order,
    each only if it leaves at least ``n`` candidates."""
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
    for mask in prefer:
        good = cand[np.asarray(mask, bool)[cand]]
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


@dataclass(frozen=True)
class Selection:
    """Output contract of :func:`select`: ``index`` (m,) sorted indices into the model's inliers."""

    index: np.ndarray

    def __post_init__(self) -> None:
        idx = np.asarray(self.index, np.int64).ravel()
        if idx.size == 0 or idx.min() < 0 or np.any(np.diff(idx) <= 0):
            raise ValueError("Selection.index must be non-empty sorted unique indices")
        idx.setflags(write=False)
        object.__setattr__(self, "index", idx)


def select(model, verification, p0_px: np.ndarray, p1_px: np.ndarray, n: int | None, image_size: tuple[int, int],
           fov=None, score: np.ndarray | None = None, ratio_threshold: float | None = None) -> Selection:
    """Stage 6: the points to plan for among the model's supported inliers inside ``fov`` (the rule above).

    ``p0_px``, ``p1_px``: the points given to the model (ideal pixels); ``score`` (same length): descriptor
    ratios or None; ``ratio_threshold``: the ratio test's threshold (for the margin)."""
    from ..errors import EstimationError
    from ..types import FOV

    inl = model.inliers
    P0, P1 = p0_px[inl], p1_px[inl]
    full = fov if fov is not None else FOV.from_image_size(*image_size)
    usable = verification.supported & full.contains(P0, tol=0.0 if fov is not None else 1e-6) & \
        full.contains(P1, tol=0.0 if fov is not None else 1e-6)
    u = np.flatnonzero(usable)
    if u.size < 3:
        raise EstimationError(f"only {u.size} confirmed inliers lie inside the field of view",
                              hint="check the distortion coefficients of --camera, or give more matches")
    prefer = []
    if verification.checked:
        prefer.append(verification.disagreement_px[u] <= WELL_SUPPORTED_PX)
    if score is not None and ratio_threshold is not None:
        prefer.append(np.asarray(score, float)[inl[u]] <= ratio_threshold - RATIO_MARGIN)
    pick = select_points(P0[u], P1[u], model.residual_px[u], n, image_size, fov, prefer=prefer)
    return Selection(u[pick])
