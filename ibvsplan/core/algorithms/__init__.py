"""Registry of planning algorithms (paper sec. III): they differ only in how they plan g(tau).

Every algorithm has one signature::

    fn(ctx: PlanContext) -> AlgorithmResult

``ctx`` holds everything the planner has prepared (tau, G(tau), G(tau)^-1, its logarithm L, w0 = Z0 p0,
w1 = Z1 p1, g, the planning FOV, the end-point blend weights, the selected point, how many tau-derivatives
are wanted).  The algorithm returns the planned translation ``g(tau)`` (T, 3) with its tau-derivatives,
the visibility correction ``delta_g`` (T, 3) of eq. (7) (zeros for a, b) and a dict of extra numbers;
c and cmin also return the point paths they computed.  The planner (:mod:`ibvsplan.core.planner`) does
the rest in one place: the split into pixels and depth (Remark 1), velocities, validation and warnings.

Point paths (:func:`point_paths`) are one matrix product.  With ``X_i = [w0_i; r_i; 1]`` (7,) (r the
end-point residual, see :func:`points_for`) the path of every point is linear in X_i::

    w_i(tau)      = [G^-1      | beta   I | -G^-1 g          ] X_i
    w_i'(tau)     = [-L G^-1   | beta'  I | -L c - G^-1 g'    ] X_i        (c = -G^-1 g, G^-1(tau) = expm(-tau L))
    w_i''(tau)    = [L^2 G^-1  | beta'' I | -L c' + L G^-1 g' - G^-1 g'']  X_i

so stacking those (T, 3, 7) blocks for every tau (plus the four FOV-side rows n_k^T of the first block
that c and cmin need) gives one (R T, 7) @ (7, m) GEMM whose result is component-major (R, T, m): no
(T, m, 3) temporaries, one pass.  The derivatives are exact (``dG^-1/dtau = -L G^-1``, L and G commute).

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

__all__ = ["ALGORITHMS", "PlanContext", "AlgorithmResult", "PointPaths", "DEFAULT_ALGORITHM", "points_for",
           "point_paths", "model_points", "apply_G", "clearance", "corrected_plan", "fov_normals"]

DEFAULT_ALGORITHM = "cmin"


def fov_normals(fov) -> np.ndarray:
    """Constraint normals N (4, 3), sides u_min, u_max, v_min, v_max: w = Z [u, v, 1] is inside side k iff
    ``n_k . w <= 0`` (for Z > 0); ``-n_k . w / Z`` is the pixel clearance to that side."""
    return np.array(
        [[-1.0, 0.0, fov.u_min], [1.0, 0.0, -fov.u_max], [0.0, -1.0, fov.v_min], [0.0, 1.0, -fov.v_max]]
    )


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
    #: L = log G (3, 3): G(tau) = expm(tau L); None = derivatives unavailable
    L: np.ndarray | None = None
    #: (2, T) d blend / d tau and d^2 blend / d tau^2
    blend_d: np.ndarray | None = None
    #: tau-derivatives wanted: 0 (positions only), 1 (+ velocities), 2 (+ accelerations)
    order: int = 0
    #: (2, T) d tau/dt and d^2 tau/dt^2 of the time law, or None: the rates of :func:`point_paths` are then
    #: along t instead of tau (the chain rule applied to the (T, 3, 7) blocks, before the products)
    clock_rates: np.ndarray | None = None

    @property
    def T(self) -> int:
        return int(self.tau.shape[0])

    @property
    def m(self) -> int:
        return int(self.w0.shape[0])


#: elements per chunk of the fused kernel of :meth:`PointPaths.pixels` (a chunk's planes stay in cache)
CHUNK_ELEMENTS = 16384


@dataclass(frozen=True)
class PointPaths:
    """Planned points as linear maps: sample k of component j of ``w^(d)`` (the d-th derivative of
    w = Z [u, v, 1]) is ``blocks[d][j, k] @ X`` (blocks (3, T, 7) component-major, X (7, m)).

    Derivatives are along tau, or along t when the context had ``clock_rates``.  Nothing of size (T, m) is
    made until :meth:`pixels` (the planner) or :attr:`w` (tests) asks.
    ``side_max`` (4, T): max over points of ``n_k . w`` (FOV sides u_min, u_max, v_min, v_max; > 0: some
    point is outside that side), after any correction (None when not computed).
    ``delta``, ``ddelta``, ``d2delta`` (T, 3): the correction of eq. (7) that was subtracted, and its rates.
    """

    blocks: tuple[np.ndarray, ...]
    X: np.ndarray
    side_max: np.ndarray | None = None
    delta: np.ndarray | None = None
    ddelta: np.ndarray | None = None
    d2delta: np.ndarray | None = None

    @property
    def order(self) -> int:
        return len(self.blocks) - 1

    @property
    def w(self) -> np.ndarray:
        """(3, T, m) the points, component-major (a full evaluation: for checks, not the hot path)."""
        return _gemm(self.blocks[0], self.X)

    def pixels(self) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray | None, ...], np.ndarray]:
        """Remark 1 and its derivatives: (p (T, m, 2), Z (T, m), (p', Z', p'', Z''), min Z per sample (T,)).

        ``p = w_uv / w3``, ``p' = (w_uv' - p w3') / w3``, ``p'' = (w_uv'' - 2 p' w3' - p w3'') / w3``.  One fused
        pass over chunks of samples: each chunk's products (3 rows per derivative) are made in cache and
        turned into pixels, depths and rates there, so every output is written once and nothing else of size
        (T, m) exists.  p, p', p'' are (T, m, 2) views of (2, T, m) buffers.  Where a depth is <= 0 the values
        are meaningless (no warning is raised): the caller checks the returned minimum depths first.
        """
        B = self.blocks
        X = self.X
        _, T, _ = B[0].shape
        m = X.shape[1]
        order = self.order
        P = np.empty((2, T, m))
        Z = np.empty((T, m))
        Pd = Zd = Pdd = Zdd = None
        if order >= 1:
            Pd, Zd = np.empty((2, T, m)), np.empty((T, m))
        if order >= 2:
            Pdd, Zdd = np.empty((2, T, m)), np.empty((T, m))
        rows = max(8, CHUNK_ELEMENTS // max(m, 1))
        tmp = np.empty((2, rows, m))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for k0 in range(0, T, rows):
                k1 = min(T, k0 + rows)
                c = slice(k0, k1)
                t = tmp[:, : k1 - k0]
                _products_into(B[0], X, c, P, Z)
                iz = 1.0 / Z[c]
                Pc = P[:, c]
                Pc *= iz
                if Pd is None:
                    continue
                _products_into(B[1], X, c, Pd, Zd)
                Pdc = Pd[:, c]
                np.multiply(Pc, Zd[c], out=t)
                Pdc -= t
                Pdc *= iz
                if Pdd is None:
                    continue
                _products_into(B[2], X, c, Pdd, Zdd)
                Pddc = Pdd[:, c]
                np.multiply(Pc, Zdd[c], out=t)
                Pddc -= t
                np.multiply(Pdc, Zd[c], out=t)
                t *= 2.0
                Pddc -= t
                Pddc *= iz
        view = lambda a: None if a is None else a.transpose(1, 2, 0)  # noqa: E731
        return view(P), Z, (view(Pd), Zd, view(Pdd), Zdd), Z.min(axis=1)


def _products_into(Bd: np.ndarray, X: np.ndarray, c: slice, P: np.ndarray, Z: np.ndarray) -> None:
    """Samples ``c`` of ``w^(d) = Bd @ X`` (Bd (3, T, 7), X (7, m)) written straight into the outputs: components
    u, v into P (2, T, m), the third into Z (T, m) (component by component, contiguous rows)."""
    for j, out in ((0, P[0, c]), (1, P[1, c]), (2, Z[c])):
        np.matmul(Bd[j, c], X, out=out)


@dataclass(frozen=True)
class AlgorithmResult:
    g_tau: np.ndarray  # (T, 3)
    delta_g: np.ndarray  # (T, 3)
    info: dict[str, Any] = field(default_factory=dict)
    #: optional planned points (T, m, 3) when the algorithm has them already (must equal
    #: ``points_for(ctx, g_tau)``; saves the planner one pass)
    w: np.ndarray | None = None
    #: tau-derivatives of the *base* translation (before the correction delta): (T, 3) or None
    dg_tau: np.ndarray | None = None
    d2g_tau: np.ndarray | None = None
    #: the point paths (corrected), when the algorithm computed them (c, cmin)
    paths: PointPaths | None = None


def model_points(G_inv_tau: np.ndarray, w0: np.ndarray, g_tau: np.ndarray) -> np.ndarray:
    """``G(tau)^-1 (w0 - g(tau))`` for all samples and points: (T, m, 3) (batched matmul, no einsum: speed)."""
    return (w0[None, :, :] - g_tau[:, None, :]) @ np.swapaxes(G_inv_tau, 1, 2)


def apply_G(G_tau: np.ndarray, x_tau: np.ndarray) -> np.ndarray:
    """``G(tau) x(tau)`` for (T, 3, 3) and (T, 3): (T, 3)."""
    return np.einsum("tij,tj->ti", G_tau, x_tau)


def _left(A: np.ndarray, G_tau: np.ndarray) -> np.ndarray:
    """``A G(tau)`` for a constant (3, 3) A and (T, 3, 3): one (3, 3) @ (3, 3 T) product."""
    T = G_tau.shape[0]
    return (A @ G_tau.transpose(1, 0, 2).reshape(3, 3 * T)).reshape(3, T, 3).transpose(1, 0, 2)


def _block(lin: np.ndarray, blend: np.ndarray, const: np.ndarray) -> np.ndarray:
    """(T, 3, 7) block ``[lin | blend I | const]`` acting on X = [w0; r; 1]."""
    T = lin.shape[0]
    B = np.zeros((T, 3, 7))
    B[:, :, :3] = lin
    for j in range(3):
        B[:, j, 3 + j] = blend
    B[:, :, 6] = const
    return B


def points_for(ctx: PlanContext, g_tau: np.ndarray) -> np.ndarray:
    """Planned points w (T, m, 3) for a translation plan g(tau), with the end-point residual blended in.

    ``w(tau) = G(tau)^-1 (w0 - g(tau)) + s(tau) (w1 - G(1)^-1 (w0 - g(1)))``: the model path, plus the
    difference between the measured goal and the model goal weighted by ``s`` (0 -> 1).  With exact data
    the residual is zero and this is the paper's path.
    """
    w = model_points(ctx.G_inv_tau, ctx.w0, g_tau)
    r = ctx.w1 - w[-1]
    return w + ctx.blend[:, None, None] * r[None, :, :]


def point_paths(ctx: PlanContext, g_tau: np.ndarray, dg_tau: np.ndarray | None = None,
                d2g_tau: np.ndarray | None = None, sides: bool = True,
                correction: "Correction | None" = None) -> PointPaths:
    """:func:`points_for` (and its tau-derivatives up to ``ctx.order``) as GEMMs (see module doc).

    ``sides``: also the max over points of each FOV side's constraint value ``n_k . w``.  ``correction``
    (c, cmin; see :data:`Correction`): the per-sample translation ``delta = J b`` is subtracted from every
    point (eq. 7) -- folded into the constant column of the blocks, so it costs no pass over the points --
    with ``delta' = J b'`` and ``delta'' = J b''`` from the rates of the tightest point of each side.
    """
    T, m = ctx.T, ctx.m
    order = ctx.order if ctx.L is not None else 0
    Gi = ctx.G_inv_tau
    c0 = -apply_G(Gi, g_tau)  # (T, 3)
    r = ctx.w1 - (ctx.w0 - g_tau[-1]) @ Gi[-1].T  # measured goal - model goal (m, 3)
    X = np.empty((7, m))
    X[0:3] = ctx.w0.T
    X[3:6] = r.T
    X[6] = 1.0
    B0 = _block(Gi, ctx.blend, c0)  # (T, 3, 7)
    blocks = [B0]
    if order >= 1:
        L = ctx.L
        LGi = _left(L, Gi)
        c1 = -(c0 @ L.T)
        if dg_tau is not None:
            c1 -= apply_G(Gi, dg_tau)
        blocks.append(_block(-LGi, ctx.blend_d[0], c1))
        if order >= 2:
            c2 = -(c1 @ L.T)
            if dg_tau is not None:
                c2 += apply_G(LGi, dg_tau)
            if d2g_tau is not None:
                c2 -= apply_G(Gi, d2g_tau)
            blocks.append(_block(_left(L, LGi), ctx.blend_d[1], c2))
    side_max = delta = ddelta = d2delta = None
    if sides or correction is not None:
        # phase 1: the four side rows n_k^T B0 (T, 4, 7) -> values (4, T, m), tightest point per side
        N = fov_normals(ctx.fov)
        b, arg = _side_max(np.ascontiguousarray((N @ B0).transpose(1, 0, 2)), X)  # (T, 4), (4, T)
        side_max = b.T
        if correction is not None:
            z_scale = float(max(1.0, ctx.Z0_rel.max(), ctx.Z1_rel.max()))
            J = correction(b, ctx.fov, z_scale)  # (T, 3, 4)
            delta = (J @ b[:, :, None])[:, :, 0]
            if np.any(delta != 0.0):
                Xa = X[:, arg]  # (7, 4, T): the tightest points' X
                rates = [(J @ np.einsum("kj,tjc,ckt->tk", N, B, Xa)[:, :, None])[:, :, 0] for B in blocks[1:]]
                ddelta = rates[0] if rates else None
                d2delta = rates[1] if len(rates) > 1 else None
                # eq. 7 folded into the constant column: w = B X - delta
                for B, d in zip(blocks, (delta, ddelta, d2delta)):
                    B[:, :, 6] -= d
                side_max = (b - delta @ N.T).T  # a common shift keeps each side's tightest point
    if ctx.clock_rates is not None and len(blocks) > 1:
        # d/dt = tau' d/dtau, d2/dt2 = tau'^2 d2/dtau2 + tau'' d/dtau: per-sample scalars, so applied to the blocks
        r1, r2 = ctx.clock_rates[0][:, None, None], ctx.clock_rates[1][:, None, None]
        if len(blocks) > 2:
            blocks[2] = blocks[2] * (r1 * r1) + blocks[1] * r2
            if d2delta is not None:
                d2delta = d2delta * (r1[:, :, 0] ** 2) + ddelta * r2[:, :, 0]
        blocks[1] = blocks[1] * r1
        if ddelta is not None:
            ddelta = ddelta * r1[:, :, 0]
    # the points themselves are made by PointPaths.pixels, chunk by chunk (the planner's Remark 1 step)
    return PointPaths(tuple(np.ascontiguousarray(B.transpose(1, 0, 2)) for B in blocks), X,
                      side_max, delta, ddelta, d2delta)


#: samples per chunk of the side-value products (4 x 64 x m values stay in cache)
_SIDE_CHUNK = 64


def _side_max(NB: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Max over points of the side values ``(N B_k) X_i`` for (4, T, 7) rows: (b (T, 4), argmax (4, T)).

    Chunked over tau so that the (4, chunk, m) values never leave the cache (no (4, T, m) array)."""
    T = NB.shape[1]
    b = np.empty((T, 4))
    arg = np.empty((4, T), dtype=np.intp)
    for k0 in range(0, T, _SIDE_CHUNK):
        k1 = min(T, k0 + _SIDE_CHUNK)
        S = _gemm(NB[:, k0:k1], X)  # (4, c, m)
        a = S.argmax(axis=2)
        arg[:, k0:k1] = a
        b[k0:k1] = np.take_along_axis(S, a[:, :, None], axis=2)[:, :, 0].T
    return b, arg


def _gemm(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(R, T, 7) @ (7, m) -> (R, T, m) as one matrix product."""
    R, T, _ = M.shape
    return (M.reshape(R * T, 7) @ X).reshape(R, T, -1)  # reshape copies a non-contiguous chunk (small)


def clearance(fov: FOV, p_px: np.ndarray) -> np.ndarray:
    """Signed distance (px) to the nearest FOV border (``FOV.clearance``)."""
    return fov.clearance(p_px)


#: A visibility correction: ``jacobian(b (T, 4), fov, z_scale) -> J (T, 3, 4)`` with ``delta = J b``, where
#: b_k = max_i n_k . w_A,i is the tightest constraint value of FOV side k (see :func:`fov_normals`).  Both
#: c and cmin are piecewise linear and homogeneous in b, so J is also the Jacobian of delta(b): the
#: derivatives are ``delta' = J b'``, ``delta'' = J b''`` (except where J switches: kinks, or c's jumps).
Correction = Callable[[np.ndarray, FOV, float], np.ndarray]


def corrected_plan(ctx: PlanContext, correction: Correction) -> AlgorithmResult:
    """Algorithm A plus a visibility correction (eq. 7): ``g = g_A + G(tau) delta``, ``w = w_A - delta``.

    ``correction`` (see :data:`Correction`) is what distinguishes c from cmin.
    """
    from .a import g_straight

    g_A = g_straight(ctx)
    dg_A = np.broadcast_to(ctx.g, g_A.shape)
    paths = point_paths(ctx, g_A, dg_A, None, correction=correction)
    delta = paths.delta if paths.delta is not None else np.zeros((ctx.T, 3))
    corrected = np.any(delta != 0.0, axis=1)
    g_tau = g_A + apply_G(ctx.G_tau, delta)
    return AlgorithmResult(g_tau=g_tau, delta_g=delta, info={"corrected_samples": int(corrected.sum())},
                           dg_tau=dg_A, paths=paths)


def _registry() -> dict[str, Callable[[PlanContext], AlgorithmResult]]:
    from . import a, b, c, cmin

    return {"a": a.plan_g, "b": b.plan_g, "c": c.plan_g, "cmin": cmin.plan_g}


ALGORITHMS: dict[str, Callable[[PlanContext], AlgorithmResult]] = _registry()
