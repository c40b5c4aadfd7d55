"""Sampling a plan at any time: ``Plan.sample`` (s*(t), ds*/dt and Z), exact at the plan's samples.

A leaf module (numpy, :mod:`ibvsplan.errors`, :mod:`.timing`; nothing from :mod:`ibvsplan.types`) so that
:meth:`ibvsplan.types.Plan.sample` can delegate here without an import circle; the plan is read by its
fields only.  Re-exported by :mod:`.kinematics`.

Between the samples: the piecewise cubic Hermite interpolant of the positions and their exact rates (C^1,
error O(h^4), ~1e-7 px at 101 samples on the paper replica).  "clock" = the variable of a plan's rates: t
(seconds) when the plan has a duration, tau otherwise (:attr:`ibvsplan.types.Plan.clock`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import GeometryError
from .timing import time_law

__all__ = ["PlanSample", "sample_plan", "hermite"]


@dataclass(frozen=True)
class PlanSample:
    """A plan evaluated at N query times (leading axis N; dropped for a scalar query).

    t : the query (seconds, or tau for an untimed plan sampled without ``duration_s``), clipped to the plan.
    tau : (N,) the planning parameter at t.
    p_px, p_dot_px : (N, m, 2) s*(t) in pixels and its rate along ``clock`` (px/s, or px per unit tau).
    Z_rel, Z_dot_rel : (N, m) planned depth (up to zeta) and its rate.
    xy_n, xy_dot_n : (N, m, 2) normalised coordinates and rates, when the plan has them (else None).
    clock : ``"t"`` or ``"tau"``; exact_rates : False when the plan had no rates (read from an old file):
        they are then second-order finite differences of the samples.
    """

    t: np.ndarray
    tau: np.ndarray
    p_px: np.ndarray
    p_dot_px: np.ndarray
    Z_rel: np.ndarray
    Z_dot_rel: np.ndarray
    clock: str
    exact_rates: bool = True
    xy_n: np.ndarray | None = None
    xy_dot_n: np.ndarray | None = None


def hermite(knots: np.ndarray, y: np.ndarray, dy: np.ndarray, xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise cubic Hermite interpolation of values ``y`` (T, ...) with slopes ``dy`` on increasing
    ``knots`` (T,) at ``xq`` (N,) (clipped to the knots): (value (N, ...), slope (N, ...)).

    Exact at the knots (values and slopes, bit for bit)."""
    knots = np.asarray(knots, dtype=np.float64)
    x = np.clip(np.asarray(xq, dtype=np.float64), knots[0], knots[-1])
    T = knots.shape[0]
    j = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, T - 2)
    h = knots[j + 1] - knots[j]
    s = (x - knots[j]) / h
    shape = (-1,) + (1,) * (y.ndim - 1)
    s = s.reshape(shape)
    hh = h.reshape(shape)
    u = 1.0 - s
    h00, h10, h01, h11 = (1.0 + 2.0 * s) * u * u, s * u * u, s * s * (3.0 - 2.0 * s), s * s * (s - 1.0)
    y0, y1, m0, m1 = y[j], y[j + 1], dy[j], dy[j + 1]
    val = h00 * y0 + h01 * y1 + (h10 * hh) * m0 + (h11 * hh) * m1
    d00, d10, d01, d11 = 6.0 * s * (s - 1.0), u * (1.0 - 3.0 * s), 6.0 * s * u, s * (3.0 * s - 2.0)
    slope = (d00 * y0 + d01 * y1) / hh + d10 * m0 + d11 * m1
    return val, slope


def _rates_or_gradient(plan: Any, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    if plan.has_rates:
        return plan.p_dot_px, plan.Z_dot_rel, True
    edge = 2 if plan.T >= 3 else 1
    return (np.gradient(plan.p_px, knots, axis=0, edge_order=edge),
            np.gradient(plan.Z_rel, knots, axis=0, edge_order=edge), False)


def sample_plan(plan: Any, t: Any, *, duration_s: float | None = None) -> PlanSample:
    """``Plan.sample`` of ``plan`` (a :class:`ibvsplan.types.Plan`): see :meth:`ibvsplan.types.Plan.sample`."""
    q = np.asarray(t, dtype=np.float64)
    scalar = q.ndim == 0
    q = q.reshape(-1)
    if not np.all(np.isfinite(q)):
        raise GeometryError("sample times must be finite numbers")
    chain = None
    if plan.t_s is not None:
        if duration_s is not None:
            raise GeometryError(f"the plan is already timed ({float(plan.t_s[-1] - plan.t_s[0]):g} s)",
                                hint="sample it in seconds without duration_s")
        knots = plan.t_s
        x = np.clip(q, knots[0], knots[-1])
        tau = time_law(x - knots[0], float(knots[-1] - knots[0]))[0]
        clock = "t"
    else:
        knots = plan.tau
        if duration_s is not None:
            if not (np.isfinite(duration_s) and duration_s > 0):
                raise GeometryError(f"duration_s must be a positive number of seconds, got {duration_s!r}")
            tq, r1, _ = time_law(q, float(duration_s))
            x, tau, chain, clock = tq, tq, r1, "t"
        else:
            x = np.clip(q, 0.0, 1.0)
            tau, clock = x, "tau"
    dp, dZ, exact = _rates_or_gradient(plan, knots)
    p, p_dot = hermite(knots, plan.p_px, dp, x)
    Z, Z_dot = hermite(knots, plan.Z_rel, dZ, x)
    xy = xy_dot = None
    if plan.xy_n is not None:
        dxy = plan.xy_dot_n if plan.xy_dot_n is not None else np.gradient(plan.xy_n, knots, axis=0)
        xy, xy_dot = hermite(knots, plan.xy_n, dxy, x)
    # outside the plan the reference holds still
    outside = (q < knots[0]) | (q > knots[-1]) if chain is None else (q < 0.0) | (q > float(duration_s))
    rates = [p_dot, Z_dot] + ([xy_dot] if xy_dot is not None else [])
    for r in rates:
        if chain is not None:
            r *= chain.reshape((-1,) + (1,) * (r.ndim - 1))
        if outside.any():
            r[outside] = 0.0
    out = dict(t=q, tau=np.asarray(tau, dtype=np.float64), p_px=p, p_dot_px=p_dot, Z_rel=Z, Z_dot_rel=Z_dot,
               xy_n=xy, xy_dot_n=xy_dot)
    if scalar:
        out = {k: (v[0] if isinstance(v, np.ndarray) else v) for k, v in out.items()}
    return PlanSample(clock=clock, exact_rates=exact, **out)
