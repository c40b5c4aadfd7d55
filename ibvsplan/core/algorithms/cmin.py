"""Algorithm cmin: algorithm A plus, at each tau, the *smallest* translation that makes every point visible.

As in algorithm C (eq. 7), ``w = w_A - delta`` with delta in the affine coordinates of frame tau.  Point i
is inside the FOV iff (for w3 > 0) ``u_min <= w1/w3 <= u_max`` and ``v_min <= w2/w3 <= v_max``; with
``w = w_A,i - delta`` each of the four sides is one linear inequality ``n_k . delta >= b_k,i`` whose
normal ``n_k`` is the same for every point::

    u_min:  n = [-1, 0,  u_min]   b_i = -(x_i - u_min z_i)
    u_max:  n = [ 1, 0, -u_max]   b_i = -(u_max z_i - x_i)
    v_min:  n = [ 0,-1,  v_min]   b_i = -(y_i - v_min z_i)
    v_max:  n = [ 0, 1, -v_max]   b_i = -(v_max z_i - y_i)

so only the tightest point per side matters, ``b_k = max_i b_k,i``: four half-spaces in R^3.  The two u
sides together imply w3 >= 0 (positive depth; the planner refuses a plan with a depth <= 0).

Metric (calibration free): ``|| A_n delta ||`` with ``A_n = [[1/W, 0, -u_c/W], [0, 1/H, -v_c/H], [0, 0, 1]]``
(W, H, u_c, v_c: planning FOV width, height, centre), i.e. K^-1 of a camera with focal lengths W and H
and principal point at the FOV centre: roughly the metric camera displacement, independent of where
the pixel origin is.

Exact solution, vectorised over tau: the minimum-norm point of {x : N x >= b} satisfies KKT with an
active set of at most 3 constraints (4 normals in R^3; conic Caratheodory), so the 15 candidate active
sets (sizes 0..3) are solved in closed form, ``x = N_S^T (N_S N_S^T)^-1 b_S``, those primal feasible with
multipliers >= 0 are kept and the smallest is taken: arrays (T, 15, 3).  The set is never empty
(moving the camera back along the optical axis makes every point visible), the minimiser of a strictly
convex problem with a continuously moving right-hand side is continuous in tau, and delta = 0 wherever A
is visible (b <= 0).
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations

import numpy as np

from . import AlgorithmResult, PlanContext, corrected_plan

NAME = "cmin"

_SUBSETS = [s for k in range(4) for s in combinations(range(4), k)]  # 15 active sets


def fov_normals(fov) -> np.ndarray:
    """Constraint normals N (4, 3), sides u_min, u_max, v_min, v_max: point i visible after delta iff N delta >= N w_i."""
    return np.array(
        [[-1.0, 0.0, fov.u_min], [1.0, 0.0, -fov.u_max], [0.0, -1.0, fov.v_min], [0.0, 1.0, -fov.v_max]]
    )


def metric_matrix(fov) -> np.ndarray:
    """A_n (3, 3): pixels -> ((u - u_c)/W, (v - v_c)/H, 1)."""
    uc, vc = fov.centre
    W, H = fov.width, fov.height
    return np.array([[1.0 / W, 0.0, -uc / W], [0.0, 1.0 / H, -vc / H], [0.0, 0.0, 1.0]])


@lru_cache(maxsize=64)
def _candidate_maps(fov_tuple: tuple[float, float, float, float]):
    """For each active set: M (15, 3, 4) with x' = M b' and Lm (15, 4, 4) with lambda = Lm b'; normals N' (4, 3)."""
    from ...types import FOV

    fov = FOV(*fov_tuple)
    A = metric_matrix(fov)
    A_inv = np.linalg.inv(A)
    Np = fov_normals(fov) @ A_inv  # n'^T = n^T A^-1
    scale = np.linalg.norm(Np, axis=1)
    Np = Np / scale[:, None]
    M = np.zeros((len(_SUBSETS), 3, 4))
    Lm = np.zeros((len(_SUBSETS), 4, 4))
    for c, S in enumerate(_SUBSETS):
        if not S:
            continue
        S = list(S)
        NS = Np[S]
        Ginv = np.linalg.inv(NS @ NS.T)
        M[c][:, S] = NS.T @ Ginv
        Lm[c][np.ix_(S, S)] = Ginv
    for arr in (M, Lm, Np, scale, A_inv):
        arr.setflags(write=False)
    return M, Lm, Np, scale, A_inv


def correction_cmin(w_A: np.ndarray, fov, rel_tol: float = 1e-10) -> np.ndarray:
    """delta (T, 3): minimal-norm visibility correction for A's points w_A (T, m, 3)."""
    M, Lm, Np, scale, A_inv = _candidate_maps(fov.as_tuple())
    N = fov_normals(fov)
    # N delta >= b with b_k = max_i n_k . w_i  (the tightest point per side)
    b = (w_A @ N.T).max(axis=1)  # (T, 4)
    # x' = A_n delta:  N' x' >= b' with N' = N A_n^-1 (rows normalised), b' = b / scale
    bp = b / scale[None, :]
    T = bp.shape[0]
    X = (bp @ M.reshape(-1, 4).T).reshape(T, -1, 3)  # (T, 15, 3) candidate minimisers
    lam = (bp @ Lm.reshape(-1, 4).T).reshape(T, -1, 4)  # (T, 15, 4) their multipliers
    tol = rel_tol * max(1.0, float(np.abs(w_A[..., 2]).max()))
    slack = X @ Np.T - bp[:, None, :]  # >= 0 when primal feasible
    ok = (slack >= -tol).all(axis=2) & (lam >= -tol).all(axis=2)
    score = np.where(ok, (X * X).sum(axis=2), np.inf)
    best = np.argmin(score, axis=1)
    rows = np.arange(best.shape[0])
    bad = ~np.isfinite(score[rows, best])
    if bad.any():  # pragma: no cover - rounding only: take the least violating candidate
        viol = np.maximum(-slack, 0.0).max(axis=2) + np.maximum(-lam, 0.0).max(axis=2)
        best[bad] = np.argmin(viol[bad], axis=1)
    delta = X[rows, best] @ A_inv.T  # delta = A_n^-1 x'
    delta[best == 0] = 0.0  # empty active set: A is visible there, delta is exactly zero
    return delta


def plan_g(ctx: PlanContext) -> AlgorithmResult:
    return corrected_plan(ctx, correction_cmin)
