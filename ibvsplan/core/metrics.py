"""Numbers that judge a plan: image-space ones (no K) and camera-path ones (need K, e.g. synthetic scenes).

Camera path (frame 0): with w^0 = G(tau) w^tau + g(tau) (eq. 3 between frames 0 and tau) and
G = K R K^-1, g = K t, the camera centre of frame tau in frame 0 is ``C(tau) = K^-1 g(tau)`` (divided by
zeta to get metres) and its orientation ``R(tau) = K^-1 G(tau) K``.  Algorithm A's centre moves on the
straight segment C(0) = 0 -> C(1).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..types import Plan

__all__ = ["camera_path", "straight_line_deviation", "path_length", "plan_metrics"]


def camera_path(plan: Plan, K: np.ndarray, zeta: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(C (T, 3) camera centres in frame 0 [metres if zeta is the true scale], R (T, 3, 3) R_0_from_tau)."""
    K = np.asarray(K, dtype=np.float64)
    K_inv = np.linalg.inv(K)
    C = plan.g_0_from_tau @ K_inv.T / float(zeta)
    R = K_inv @ plan.G_0_from_tau @ K
    return C, R


def straight_line_deviation(C: np.ndarray) -> np.ndarray:
    """(T,) distance of each centre to the segment C[0] -> C[-1]."""
    a, b = C[0], C[-1]
    d = b - a
    L2 = float(d @ d)
    if L2 == 0.0:
        return np.linalg.norm(C - a, axis=1)
    s = np.clip((C - a) @ d / L2, 0.0, 1.0)
    return np.linalg.norm(C - (a + s[:, None] * d), axis=1)


def path_length(C: np.ndarray) -> float:
    """Polyline length of the centres."""
    return float(np.linalg.norm(np.diff(C, axis=0), axis=1).sum())


def plan_metrics(plan: Plan, K: np.ndarray | None = None, zeta: float = 1.0) -> dict[str, Any]:
    """visible, min clearance (px), max image step (px); with K also camera max deviation and path length (m)."""
    out: dict[str, Any] = {
        "algorithm": plan.algorithm,
        "visible": plan.visible,
        "min_clearance_px": plan.min_clearance_px,
        "max_image_step_px": plan.max_image_step_px,
        "endpoint_residual_px": plan.endpoint_residual_px,
    }
    if K is not None:
        C, _ = camera_path(plan, K, zeta)
        out["camera_max_deviation_m"] = float(straight_line_deviation(C).max())
        out["camera_path_length_m"] = path_length(C)
        out["camera_max_step_m"] = float(np.linalg.norm(np.diff(C, axis=0), axis=1).max()) if plan.T > 1 else 0.0
    return out
