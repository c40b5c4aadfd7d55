"""Registry of planning algorithms (paper sec. III): they differ only in how they plan g(tau).

Every algorithm has one signature::

    fn(ctx: PlanContext) -> AlgorithmResult

``ctx`` holds everything the planner has prepared (tau, G(tau), G(tau)^-1, w0 = Z0 p0, w1 = Z1 p1, g,
the planning FOV, the end-point blend weights, the selected point).  The algorithm returns the planned
translation ``g(tau)`` (T, 3), the visibility correction ``delta_g`` (T, 3) of eq. (7) (zeros for a, b)
and a dict of extra numbers.  The planner (:mod:`ibvsplan.core.planner`) does the rest in one place:
``w_i(tau) = G(tau)^-1 (w_i^0 - g(tau))`` plus the end-point blend, the split into pixels and depth
(Remark 1), validation and warnings.

==== ==========================================================================================
name algorithm
==== ==========================================================================================
a    straight line for the camera centre, g = tau g (eq. 5)
b    straight line in the image for one selected point (eq. 6)
c    the paper's algorithm C (sec. III-B): a + cone-apex correction where a leaves the FOV
cmin a + the smallest correction (FOV-normalised metric) that makes every point visible: continuous
==== ==========================================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ...types import FOV

__all__ = ["ALGORITHMS", "PlanContext", "AlgorithmResult", "DEFAULT_ALGORITHM", "points_for", "model_points", "apply_G", "clearance", "corrected_plan"]

DEFAULT_ALGORITHM = "cmin"


@dataclass(frozen=True)
class PlanContext:
    """Inputs of an algorithm (all float64; T samples, m points)."""

    tau: np.ndarray  # (T,)
    G_tau: np.ndarray  # (T, 3, 3)
    G_inv_tau: np.ndarray  # (T, 3, 3)
    w0: np.ndarray  # (m, 3) Z0 [u0, v0, 1]
    w1: np.ndarray  # (m, 3) Z1 [u1, v1, 1]
    g: np.ndarray  # (3,)
    fov: FOV  # planning FOV (after margins, relaxed to contain the end points)
    blend: np.ndarray  # (T,) end-point residual weight, 0 at tau = 0, 1 at tau = 1
    p0_px: np.ndarray  # (m, 2)
    p1_px: np.ndarray  # (m, 2)
    Z0_rel: np.ndarray  # (m,)
    Z1_rel: np.ndarray  # (m,)
    select_point: int | None = None
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def T(self) -> int:
        return int(self.tau.shape[0])

    @property
    def m(self) -> int:
        return int(self.w0.shape[0])


@dataclass(frozen=True)
class AlgorithmResult:
    g_tau: np.ndarray  # (T, 3)
    delta_g: np.ndarray  # (T, 3)
    info: dict[str, Any] = field(default_factory=dict)
    #: optional planned points (T, m, 3) when the algorithm has them already (must equal
    #: ``points_for(ctx, g_tau)``; saves the planner one pass)
    w: np.ndarray | None = None


def model_points(G_inv_tau: np.ndarray, w0: np.ndarray, g_tau: np.ndarray) -> np.ndarray:
    """``G(tau)^-1 (w0 - g(tau))`` for all samples and points: (T, m, 3) (batched matmul, no einsum: speed)."""
    return (w0[None, :, :] - g_tau[:, None, :]) @ np.swapaxes(G_inv_tau, 1, 2)


def apply_G(G_tau: np.ndarray, x_tau: np.ndarray) -> np.ndarray:
    """``G(tau) x(tau)`` for (T, 3, 3) and (T, 3): (T, 3)."""
    return (G_tau @ x_tau[:, :, None])[:, :, 0]


def points_for(ctx: PlanContext, g_tau: np.ndarray) -> np.ndarray:
    """Planned points w (T, m, 3) for a translation plan g(tau), with the end-point residual blended in.

    ``w(tau) = G(tau)^-1 (w0 - g(tau)) + s(tau) (w1 - G(1)^-1 (w0 - g(1)))``: the model path, plus the
    difference between the measured goal and the model goal weighted by ``s`` (0 -> 1).  With exact data
    the residual is zero and this is the paper's path.
    """
    w = model_points(ctx.G_inv_tau, ctx.w0, g_tau)
    r = ctx.w1 - w[-1]
    return w + ctx.blend[:, None, None] * r[None, :, :]


def clearance(fov: FOV, p_px: np.ndarray) -> np.ndarray:
    """Signed distance (px) to the nearest FOV border (``FOV.clearance``)."""
    return fov.clearance(p_px)


def corrected_plan(ctx: PlanContext, correction: Callable[[np.ndarray, FOV], np.ndarray]) -> AlgorithmResult:
    """Algorithm A plus a visibility correction (eq. 7): ``g = g_A + G(tau) delta``, ``w = w_A - delta``.

    ``correction(w_A (T, m, 3), fov) -> delta (T, 3)`` is what distinguishes c from cmin.
    """
    from .a import g_straight

    g_A = g_straight(ctx)
    w_A = points_for(ctx, g_A)
    delta = correction(w_A, ctx.fov)
    g_tau = g_A + apply_G(ctx.G_tau, delta)
    corrected = np.any(delta != 0.0, axis=1)
    return AlgorithmResult(g_tau=g_tau, delta_g=delta, info={"corrected_samples": int(corrected.sum())},
                           w=w_A - delta[:, None, :])


def _registry() -> dict[str, Callable[[PlanContext], AlgorithmResult]]:
    from . import a, b, c, cmin

    return {"a": a.plan_g, "b": b.plan_g, "c": c.plan_g, "cmin": cmin.plan_g}


ALGORITHMS: dict[str, Callable[[PlanContext], AlgorithmResult]] = _registry()
