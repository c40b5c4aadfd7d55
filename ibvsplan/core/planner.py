"""The planner: Geometry -> Plan, shared by every algorithm (paper sec. III).

Steps (one place for all algorithms):

1. Interpolate G on its geodesic (:mod:`.interpolation`; normalises scale/sign, refuses G not similar
   to a rotation or turning more than 175 deg, warns from 170 deg).
2. Field of view: ``geometry.fov`` or the whole image (pixel centres 0..W-1, 0..H-1), shrunk by the
   margins (default ``DEFAULT_MARGIN_PX`` = 20 px per side; ``0`` = none; one value or
   ``left,right,top,bottom``).  End points outside the *full* FOV are refused (GeometryError).  End
   points inside the full FOV but inside the margin band: the planning FOV is relaxed just enough to
   contain them (a plan must start and end there) and a warning says so.  With lens distortion
   (undistorted geometry, raw output: ``Geometry.pixels`` / ``output_pixels`` / ``camera``) the margins are
   taken in raw pixels and the planning FOV is the largest undistorted rectangle whose re-distortion
   keeps them (:mod:`.lens`); :func:`ibvsplan.core.pixels.plan_to_output_pixels` writes the plan in raw pixels.
3. Sample tau (uniform, or uniform in time with a quintic profile when a duration is given).
4. The algorithm plans g(tau) (and delta_g for c/cmin).
5. ``w_i(tau) = G(tau)^-1 (w_i^0 - g(tau))`` (eq. 5-7).  With estimated data the model goal
   ``G^-1 (w^0 - g)`` misses the measured goal ``w^1``; the difference is blended in with the weight
   ``smoothstep(tau)`` = 3 tau^2 - 2 tau^3 *before* the visibility correction of c/cmin, so the plan
   starts at (p0, Z0) and ends at (p1, Z1) exactly and c/cmin still guarantee visibility.  Its size
   (max over points, px) is ``Plan.endpoint_residual_px``; a warning is added above
   ``RESIDUAL_WARN_PX`` = 2 px.
6. Split w into pixels and depth (Remark 1); depths must stay positive (PlanningError otherwise).
7. Rates (``derivatives`` >= 1): the exact tau-derivatives of w (``L = log G``: ``dG^-1/dtau = -L G^-1``;
   g'(tau) of each algorithm; for c/cmin ``delta' = J b'`` with the correction's own Jacobian) give
   ``p' = (w_uv' - p w_3') / w_3`` and ``Z' = w_3'`` (and second derivatives with ``derivatives=2``).
   With a duration they are chained through the quintic time law (``d/dt = tau'(t) d/dtau``), so the
   plan's rates are along its own clock: px/s with ``t_s``, px per unit tau without.
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from ..errors import GeometryError, PlanningError, UsageError
from ..types import FOV, Camera, Geometry, Margins, Plan
from .algorithms import ALGORITHMS, DEFAULT_ALGORITHM, PlanContext, clearance, point_paths
from .interpolation import interpolate_G
from .lens import raw_output_camera
from .timing import sample_tau, smoothstep, smoothstep_rates, time_law

__all__ = ["plan", "planning_fov", "raw_fovs", "plan_memory_bytes", "check_plan_memory", "DEFAULT_MARGIN_PX",
           "DEFAULT_SAMPLES", "RESIDUAL_WARN_PX", "ZETA_NOTE", "RATES_NOTE"]

DEFAULT_MARGIN_PX = 20.0
DEFAULT_SAMPLES = 101
RESIDUAL_WARN_PX = 2.0
ENDPOINT_TOL_PX = 1e-6
ZETA_NOTE = (
    "Z and g are known up to one unknown positive scale zeta (that of the geometry's Z0, Z1, g); "
    "the pixel paths do not depend on zeta"
)

RATES_NOTE = (
    "velocities are exact derivatives of the planned path (not differences of the samples) along the plan's "
    "clock: d/dt in 1/s with a duration (quintic time law), else d/dtau; c: undefined where it jumps; "
    "cmin: continuous path, the velocity may have a kink where the correction starts or its active set changes"
)


def planning_fov(geometry: Geometry, margins: Margins) -> tuple[FOV, FOV, list[str]]:
    """(full FOV, planning FOV, warnings): check and relax for the end points (see module doc).

    With lens distortion (a geometry in undistorted pixels whose plans are written in raw pixels,
    :func:`ibvsplan.core.lens.raw_output_camera`) the margins are promised in the raw pixels: the planning FOV
    is the largest undistorted rectangle whose re-distortion stays inside the raw sensor shrunk by the margins
    (:meth:`Camera.ideal_fov`), relaxed to contain the end points; :func:`raw_fovs` gives its raw counterpart."""
    full = geometry.full_fov
    ends = np.concatenate([geometry.p0_px, geometry.p1_px], axis=0)
    lens = raw_output_camera(geometry)
    if lens is None:
        _check_end_points(full, geometry.p0_px, geometry.p1_px)
        reduced = full.shrink(margins)
        relaxed = _relaxed(reduced, ends)
        warnings = [] if relaxed is reduced else [_relax_warning(ends, reduced, margins, relaxed)]
        return full, relaxed, warnings
    folded = ~lens.on_valid_sheet(ends)
    if folded.any():
        i = int(np.argmax(folded))
        name, j = ("p0", i) if i < geometry.m else ("p1", i - geometry.m)
        raise GeometryError(f"end point {name}[{j}] = ({ends[i, 0]:.2f}, {ends[i, 1]:.2f}) undistorted px lies beyond the fold "
                            "of the lens distortion model (camera dist): no raw pixel images it",
                            hint="check the distortion coefficients, or re-run ibvsplan estimate")
    raw_ends = lens.distort_px(ends)
    _check_end_points(lens.sensor_fov, raw_ends[: geometry.m], raw_ends[geometry.m:], " (re-distorted to raw pixels)")
    fit = lens.ideal_fov(lens.sensor_fov.shrink(margins))
    try:
        fit = FOV(max(fit.u_min, full.u_min), min(fit.u_max, full.u_max), max(fit.v_min, full.v_min), min(fit.v_max, full.v_max))
    except GeometryError:
        pass  # the stored fov does not overlap: keep the lens's own rectangle
    # End points the rectangle misses lie inside the raw margin band, or in a corner that the axis-aligned
    # sides cut off (a distorted image border is curved): relax as without a lens, and say what it costs in raw pixels.
    relaxed = _relaxed(fit, ends)
    warnings = []
    sensor, raw = raw_fovs(lens, margins, relaxed)
    if raw != sensor.shrink(margins):
        n_out = int((fit.clearance(ends) < 0).sum())
        warnings.append(
            f"{n_out} of {ends.shape[0]} end points lie outside the largest undistorted rectangle that keeps the "
            f"{margins.as_tuple()} px safety margin in raw pixels (inside the margin, or in a corner of the curved "
            f"distorted border): planning FOV relaxed to raw u [{raw.u_min:.1f}, {raw.u_max:.1f}], v [{raw.v_min:.1f}, {raw.v_max:.1f}]"
        )
    return full, relaxed, warnings


def raw_fovs(lens: Camera, margins: Margins, planning_fov: FOV) -> tuple[FOV, FOV]:
    """(raw sensor, raw FOV after margins) of a plan planned inside the undistorted ``planning_fov``
    (:func:`planning_fov` with a lens): the sensor shrunk by the margins, grown to the bounding box of the
    re-distorted planning rectangle where that was relaxed for end points, clipped to the sensor.  A plan
    inside ``planning_fov`` re-distorts inside it."""
    sensor = lens.sensor_fov
    reduced = sensor.shrink(margins)
    n = 256
    su, sv = np.linspace(planning_fov.u_min, planning_fov.u_max, n), np.linspace(planning_fov.v_min, planning_fov.v_max, n)
    border = lens.distort_px(np.concatenate([np.c_[su, np.full(n, planning_fov.v_min)], np.c_[su, np.full(n, planning_fov.v_max)],
                                             np.c_[np.full(n, planning_fov.u_min), sv], np.c_[np.full(n, planning_fov.u_max), sv]]))
    if reduced.clearance(border).min() >= 0:
        return sensor, reduced
    grown = FOV(max(sensor.u_min, min(reduced.u_min, float(border[:, 0].min()))), min(sensor.u_max, max(reduced.u_max, float(border[:, 0].max()))),
                max(sensor.v_min, min(reduced.v_min, float(border[:, 1].min()))), min(sensor.v_max, max(reduced.v_max, float(border[:, 1].max()))))
    return sensor, grown


def _check_end_points(full: FOV, p0: np.ndarray, p1: np.ndarray, note: str = "") -> None:
    for name, p in (("p0", p0), ("p1", p1)):
        c = full.clearance(p)
        if (c < -ENDPOINT_TOL_PX).any():
            i = int(np.argmin(c))
            raise GeometryError(
                f"end point {name}[{i}] = ({p[i, 0]:.2f}, {p[i, 1]:.2f}) px{note} is outside the field of view "
                f"u [{full.u_min:g}, {full.u_max:g}], v [{full.v_min:g}, {full.v_max:g}]",
                hint="every point must be visible in both images (check image_size / fov)",
            )


def _relaxed(reduced: FOV, ends: np.ndarray) -> FOV:
    """``reduced`` grown just enough to contain the end points ``ends`` (2m, 2); ``reduced`` itself if it does."""
    if not (reduced.clearance(ends) < 0).any():
        return reduced
    return FOV(
        min(reduced.u_min, float(ends[:, 0].min())),
        max(reduced.u_max, float(ends[:, 0].max())),
        min(reduced.v_min, float(ends[:, 1].min())),
        max(reduced.v_max, float(ends[:, 1].max())),
    )


def _relax_warning(ends: np.ndarray, reduced: FOV, margins: Margins, relaxed: FOV) -> str:
    n_in = int((reduced.clearance(ends) < 0).sum())
    return (
        f"{n_in} of {ends.shape[0]} end points lie inside the {margins.as_tuple()} px safety margin: "
        f"planning FOV relaxed to u [{relaxed.u_min:.1f}, {relaxed.u_max:.1f}], "
        f"v [{relaxed.v_min:.1f}, {relaxed.v_max:.1f}]"
    )


def plan_memory_bytes(samples: int, m: int) -> int:
    """Peak memory (bytes) of planning ``samples`` x ``m`` points and writing the plan, an upper bound.

    Measured peaks (benchmarks/memory notes in docs/planner.md): 2.9 kB per sample at m = 8 (cmin, YAML),
    17 kB per sample at m = 100; the bound 2 kB + 0.2 kB x m per sample covers every algorithm and format.
    """
    return int(samples) * (2000 + 200 * int(m))


def _memory_limit_bytes() -> int:
    """Half the physical memory (or of the cgroup's limit when smaller)."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        total = 8 * 2**30
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            raw = f.read().strip()
        if raw.isdigit():
            total = min(total, int(raw))
    except OSError:
        pass
    return total // 2


def check_plan_memory(samples: int, m: int) -> None:
    """UsageError (exit 2) before any work when ``samples`` x ``m`` would need more than half the memory."""
    need, limit = plan_memory_bytes(samples, m), _memory_limit_bytes()
    if need > limit:
        raise UsageError(
            f"{samples} samples x {m} points would need about {need / 1e9:.1f} GB of memory, more than "
            f"{limit / 1e9:.1f} GB (half of this machine's)",
            hint=f"use fewer samples (at most about {max(2, limit // (2000 + 200 * m))}); a controller interpolates "
                 "between samples, 101-1001 is typical")


def _resolve_point(select_point: "int | str | None", geometry: Geometry) -> int | None:
    if select_point is None:
        return None
    ids = geometry.point_ids
    if isinstance(select_point, str) and geometry.ids is not None and select_point in ids:
        return ids.index(select_point)
    # the ids a user can pick from (estimate keeps a subset of the detections: their ids are not 0..m-1)
    shown = ", ".join(ids[:12]) + (", ..." if len(ids) > 12 else "")
    hint = f"give a point index 0..{geometry.m - 1} or one of the planned ids: {shown}"
    try:
        i = int(select_point)
    except (TypeError, ValueError):
        raise GeometryError(f"select point {select_point!r} is neither a point index nor a point id", hint=hint) from None
    if not 0 <= i < geometry.m:
        raise GeometryError(f"select point {i} is out of range (the geometry has {geometry.m} points, 0..{geometry.m - 1})",
                            hint=hint)
    return i


def plan(
    geometry: Geometry,
    algorithm: str = DEFAULT_ALGORITHM,
    samples: int = DEFAULT_SAMPLES,
    margin: "None | float | str | Sequence[float] | Margins" = None,
    duration: float | None = None,
    select_point: "int | str | None" = None,
    derivatives: int = 1,
) -> Plan:
    """Plan image-point paths for ``geometry`` with ``algorithm`` (``a``, ``b``, ``c``, ``cmin``).

    ``margin``: None = ``DEFAULT_MARGIN_PX`` (20 px) per side; a number; ``"L,R,T,B"``; or Margins.
    ``duration``: seconds; samples become uniform in time with a quintic tau(t) and ``Plan.t_s`` is set.
    ``select_point``: algorithm b's straight-line point (index in input order, or an id).
    ``derivatives``: 0 = positions only, 1 = + velocities (``Plan.p_dot_px``, ``Z_dot_rel``; default),
    2 = + accelerations (``p_ddot_px``, ``Z_ddot_rel``), all exact, along the plan's clock (module doc, step 7).
    Raises GeometryError (invalid geometry/FOV/G) and PlanningError (a depth would become <= 0).
    """
    if algorithm not in ALGORITHMS:
        raise GeometryError(f"unknown algorithm {algorithm!r}", hint="choose one of " + ", ".join(ALGORITHMS))
    check_plan_memory(samples, geometry.m)
    if derivatives not in (0, 1, 2):
        raise ValueError(f"derivatives must be 0, 1 or 2, got {derivatives!r}")
    margins = Margins.parse(DEFAULT_MARGIN_PX if margin is None else margin)
    warnings: list[str] = []

    interp = interpolate_G(geometry.G_0_from_1)
    warnings += interp.warnings
    full, fov, w_fov = planning_fov(geometry, margins)
    warnings += w_fov
    s_point = _resolve_point(select_point, geometry)
    if s_point is not None and algorithm != "b":
        warnings.append(f"select point is used by algorithm b only (ignored for {algorithm})")

    tau, t_s = sample_tau(samples, duration)
    G_tau = interp.G(tau)
    G_inv = interp.G_inv(tau)
    m = geometry.m
    T = tau.shape[0]
    ones = np.ones((m, 1))
    w0 = geometry.Z0_rel[:, None] * np.concatenate([geometry.p0_px, ones], axis=1)
    w1 = geometry.Z1_rel[:, None] * np.concatenate([geometry.p1_px, ones], axis=1)
    ctx = PlanContext(
        tau=tau, G_tau=G_tau, G_inv_tau=G_inv, w0=w0, w1=w1, g=np.asarray(geometry.g_0_from_1, float), fov=fov,
        blend=smoothstep(tau), p0_px=geometry.p0_px, p1_px=geometry.p1_px, Z0_rel=geometry.Z0_rel,
        Z1_rel=geometry.Z1_rel, select_point=s_point if algorithm == "b" else None,
        L=interp.log_G if derivatives else None, blend_d=smoothstep_rates(tau) if derivatives else None,
        order=int(derivatives),
        clock_rates=np.stack(time_law(t_s, float(duration))[1:]) if (derivatives and t_s is not None) else None,
    )
    res = ALGORITHMS[algorithm](ctx)
    g_tau = np.asarray(res.g_tau, dtype=np.float64)
    delta = np.asarray(res.delta_g, dtype=np.float64)

    # eqs. 5-7 + the end-point blend (see algorithms.point_paths): component-major (3, T, m)
    end_model = (w0 - g_tau[-1]) @ G_inv[-1].T  # the model goal G^-1 (w0 - g(1))
    paths = res.paths
    if paths is None and res.w is None:
        paths = point_paths(ctx, g_tau, res.dg_tau, res.d2g_tau, sides=True)
    if paths is None:  # an algorithm that computed its points itself (positions only)
        w_ = np.asarray(res.w, np.float64)
        Z = np.array(w_[..., 2])
        with np.errstate(divide="ignore", invalid="ignore"):
            p = w_[..., :2] / Z[..., None]
        rates, z_row_min = (None, None, None, None), Z.min(axis=1)
    else:
        p, Z, rates, z_row_min = paths.pixels()  # fresh arrays owned here
    z_scale = float(np.concatenate([geometry.Z0_rel, geometry.Z1_rel]).min())
    if (z_row_min <= 1e-9 * z_scale).any():
        k = int(np.flatnonzero(z_row_min <= 1e-9 * z_scale)[0])
        i = int(np.argmin(Z[k]))
        raise PlanningError(
            f"algorithm {algorithm} puts point {i} at or behind the camera (Z = {Z[k, i]:.3g}) at tau = {tau[k]:.3f}",
            hint=("the straight motion passes through the object" if algorithm in ("a", "b") else
                  "the cone apex of algorithm c lies on a point (e.g. with a single point)" if algorithm == "c" else
                  "a point is behind the camera on the straight motion")
            + "; try another algorithm (cmin) or an intermediate goal view",
        )
    # Def. 3.1: exact end points (the formulas give them up to rounding)
    p[0], Z[0] = geometry.p0_px, geometry.Z0_rel
    p[-1], Z[-1] = geometry.p1_px, geometry.Z1_rel

    with np.errstate(divide="ignore", invalid="ignore"):
        p_end = end_model[:, :2] / end_model[:, 2:3]
    resid = np.linalg.norm(p_end - geometry.p1_px, axis=1)
    resid_px = float(resid.max()) if np.all(np.isfinite(resid)) and np.all(end_model[:, 2] > 0) else float("inf")
    resid_Z = float(np.abs(end_model[:, 2] / geometry.Z1_rel - 1.0).max())
    if not np.isfinite(resid_px):
        raise PlanningError("the model goal (G^-1 (w0 - g)) puts a point behind the camera", hint="check G, g and the depths")
    if resid_px > RESIDUAL_WARN_PX:
        warnings.append(
            f"model end point misses the measured goal by up to {resid_px:.2f} px (point {int(np.argmax(resid))}); "
            "blended in smoothly, but G, g or the depths are inaccurate"
        )

    info: dict[str, Any] = {
        "theta_deg": interp.theta_deg,
        "interpolation": interp.route,
        "endpoint_residual_Z_rel": resid_Z,
        "default_margin": margin is None,
        "zeta_note": ZETA_NOTE,
        "margins_effective": {"left": fov.u_min - full.u_min, "right": full.u_max - fov.u_max,
                              "top": fov.v_min - full.v_min, "bottom": full.v_max - fov.v_max},
    }
    if duration is not None:
        info["time_law"] = "quintic"
    info.update(res.info)
    if geometry.K is not None:
        info["K"] = geometry.K  # metadata only (never used for planning)
    for a in (p, Z) + tuple(r for r in rates if r is not None):
        a.setflags(write=False)  # owned here: Plan keeps them without a copy
    out = Plan(
        tau=tau, p_px=p, Z_rel=Z, G_0_from_tau=G_tau, g_0_from_tau=g_tau, delta_g=delta, algorithm=algorithm,
        fov=fov, fov_full=full, margins=margins, ids=geometry.point_ids, image_size=geometry.image_size, t_s=t_s,
        endpoint_residual_px=resid_px, warnings=tuple(warnings), info=info,
        p_dot_px=rates[0], Z_dot_rel=rates[1], p_ddot_px=rates[2], Z_ddot_rel=rates[3],
        # finite: the geometry is validated finite, G(tau), g(tau), delta are checked below, depths are > 0
        finite_by_construction=paths is not None and _small_finite(
            G_inv, g_tau, delta, *(d for d in (paths.delta, paths.ddelta, paths.d2delta) if d is not None)),
    )
    # visibility (Def. 3.3): the tightest constraint value per side bounds every point's violation, so the
    # pixel clearances are computed only for samples that may leave the FOV
    if paths is not None and paths.side_max is not None:
        suspect = np.flatnonzero(paths.side_max.max(axis=0) > 1e-6 * z_row_min)
    else:
        suspect = np.arange(T)
    if suspect.size:
        cl = clearance(fov, p[suspect])
        if cl.min() < -1e-6:  # Plan.visible
            kk, i = np.unravel_index(int(np.argmin(cl)), cl.shape)
            k = int(suspect[kk])
            out = _with_warning(
                out,
                f"plan is not visible: point {int(i)} leaves the FOV by {-cl[kk, i]:.1f} px at tau = {tau[k]:.3f}"
                + ("" if algorithm in ("a", "b") else " (unexpected for this algorithm; please report it)"),
            )
    return out


def _small_finite(*arrays: np.ndarray) -> bool:
    """All of the (T, 3[, 3]) planning arrays are finite: then every planned point is (finite X, Z > 0)."""
    return all(bool(np.isfinite(a).all()) for a in arrays)


def _with_warning(p: Plan, msg: str) -> Plan:
    from dataclasses import replace

    return replace(p, warnings=tuple(p.warnings) + (msg,))
