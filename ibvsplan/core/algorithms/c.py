"""Algorithm C (paper sec. III-B), the geometrically consistent reading of the typeset formulas.

Start from algorithm A's points ``w_A(tau)`` and translate the camera by ``delta_g`` (in the affine
coordinates w = Z [u, v, 1] of frame tau): ``w = w_A - delta_g`` (eq. 7, g^C = g^A + G(tau) delta_g).
Where A is visible, ``delta_g = 0`` and C == A.  Elsewhere:

1. In the plane Pi_uz (coordinates (w1, w3)) each point's view cone is bounded by the lines
   (8) ``x - u_min z = d_umin,i`` and ``u_max z - x = d_umax,i`` with ``d`` evaluated at the point;
   the intersection of all cones (9a) is bounded by the tightest lines (9b, 9c: smallest d) and its
   apex ^u w = (x_u, z_u) is their intersection (9d).  Likewise in Pi_vz: apex (y_v, z_v).
2. The two roofs (wedges along e_v and e_u) are combined on the ridge of the apex that lies further
   back (smaller z).  Paper (10a)/(10b) intersect the boundary lines with the lines ``[0 1 z_u]`` and
   ``[1 0 z_v]``.  **Typeset error 1:** ``[0 1 z_u]`` is the line y = -z_u; the ridge height needs the
   horizontal line z = z_u, i.e. ``[0 1 -z_u]``.  **Typeset error 2:** ``[1 0 z_v]`` is a vertical line
   (x = -z_v); the geometry needs the horizontal line at height z_v, ``[0 1 -z_v]``.  Of the two
   intersections with the other plane's boundary lines, the one nearer the origin is kept (eq. 11).
3. The correction is the combined point.  **Typeset error 3:** the paper writes ``-delta_g := point``,
   but with eq. (7) (w = w_A - delta_g) the camera must move *to* the point: ``delta_g = +point``.

This is faithful to the paper and therefore discontinuous: when A first leaves the FOV, delta_g jumps
from 0 to a cone apex (points touching opposite borders).  See ``cmin`` for the continuous variant.
"""

from __future__ import annotations

import numpy as np

from . import AlgorithmResult, PlanContext, clearance, corrected_plan

NAME = "c"


def correction_c(w_A: np.ndarray, fov, tol_px: float = 1e-9) -> np.ndarray:
    """delta_g (T, 3) of algorithm C for A's points w_A (T, m, 3); zero where A is visible."""
    x, y, z = w_A[..., 0], w_A[..., 1], w_A[..., 2]
    u0, u1, v0, v1 = fov.u_min, fov.u_max, fov.v_min, fov.v_max
    # (8)-(9c): tightest boundary lines of the intersected view cones, in each plane
    D1 = (x - u0 * z).min(axis=1)
    D2 = (u1 * z - x).min(axis=1)
    E1 = (y - v0 * z).min(axis=1)
    E2 = (v1 * z - y).min(axis=1)
    # (9d): apexes (x_u, z_u) in Pi_uz and (y_v, z_v) in Pi_vz
    z_u = (D1 + D2) / (u1 - u0)
    x_u = D1 + u0 * z_u
    z_v = (E1 + E2) / (v1 - v0)
    y_v = E1 + v0 * z_v
    # (10a) with the horizontal line z = z_u (typeset [0 1 z_u] is wrong, see module doc):
    # the v boundary lines y - v0 z = E1 and v1 z - y = E2 at z = z_u
    y_lo = E1 + v0 * z_u
    y_hi = v1 * z_u - E2
    y_g = np.where(np.abs(y_lo) < np.abs(y_hi), y_lo, y_hi)  # (11a): nearer the origin
    # (10b) with the horizontal line z = z_v (typeset [1 0 z_v] is a vertical line, see module doc)
    x_lo = D1 + u0 * z_v
    x_hi = u1 * z_v - D2
    x_g = np.where(np.abs(x_lo) < np.abs(x_hi), x_lo, x_hi)  # (11b)
    # last step: the apex further back (smaller z) with the other plane's roof coordinate;
    # delta_g = +point (typeset "-delta_g :=" contradicts eq. 7, see module doc)
    use_u = z_u < z_v
    delta = np.where(use_u[:, None], np.stack([x_u, y_g, z_u], axis=1), np.stack([x_g, y_v, z_v], axis=1))
    # Delta g = 0 wherever A is visible (pixel clearance >= -tol)
    p = w_A[..., :2] / z[..., None]
    visible = (clearance(fov, p) >= -tol_px).all(axis=1) & (z > 0).all(axis=1)
    delta[visible] = 0.0
    return delta


def plan_g(ctx: PlanContext) -> AlgorithmResult:
    return corrected_plan(ctx, correction_c)
