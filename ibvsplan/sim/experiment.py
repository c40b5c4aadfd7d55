"""The simulation experiment behind ``ibvsplan simulate`` (no I/O): plan with each algorithm, track each
plan in closed loop, run the paper's Fig. 8 test, run the no-plan baseline, tabulate.

ζ (zeta) handling
-----------------
* ``cfg.zeta_error``: the depth scale the controller puts in L is off by ``1 + zeta_error`` (the paper's
  ~20 %).  Plans are ζ-invariant in the image, so this only changes the transient of the closed loop.
* A common scale error in the *geometry* changes nothing either: the image paths are ζ-invariant, and
  even depths whose scale disagrees with g's (Z times 1 + e, g exact) only give another feasible camera
  translation (the end-point residual is then the same vector for every point, a translation), so the
  Fig. 8 errors stay ~0.  What makes planned configurations infeasible is a *per-point* depth error:
  ``depth_noise`` multiplies each Z0_i, Z1_i by 1 + depth_noise * N(0, 1) (seeded) before planning, and the
  Fig. 8 errors grow with it (and the controller's L inherits those depths through the plan).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..types import Geometry, Margins
from .camera import SimWorld, perturb_depths
from .ibvs import ControllerConfig, FeasibilityResult, Summary, Trajectory, baseline, feasibility_test, summarize, track_plan

__all__ = ["AlgorithmRun", "Experiment", "run_experiment", "format_table", "summary_rows", "TABLE_COLUMNS"]


@dataclass(frozen=True)
class AlgorithmRun:
    name: str
    plan: Any  # ibvsplan.types.Plan
    track: Trajectory
    summary: Summary
    fig8: FeasibilityResult | None


@dataclass(frozen=True)
class Experiment:
    world: SimWorld
    geometry: Geometry
    cfg: ControllerConfig
    depth_noise: float
    runs: tuple[AlgorithmRun, ...]
    baseline: Trajectory | None
    baseline_summary: Summary | None
    warnings: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict)


def run_experiment(
    world: SimWorld,
    algorithms: Sequence[str] = ("a", "b", "c", "cmin"),
    cfg: ControllerConfig = ControllerConfig(),
    *,
    geometry: Geometry | None = None,
    depth_noise: float = 0.0,
    margin: "Margins | str | float | None" = None,
    samples: int = 101,
    fig8: bool = True,
    with_baseline: bool = True,
) -> Experiment:
    """Plan ``algorithms`` on ``geometry`` (default: the world's exact geometry), its depths perturbed by
    ``depth_noise`` (seeded by ``cfg.seed``), simulate each plan, run Fig. 8 and the baseline.

    ``margin``: the planner's margins (default: the world's margins).
    """
    from ..core.planner import plan as make_plan

    if geometry is None:
        geometry = world.geometry(depth_noise, cfg.seed)
    elif depth_noise:
        Z0, Z1 = perturb_depths(geometry.Z0_rel, geometry.Z1_rel, depth_noise, cfg.seed)
        geometry = dataclasses.replace(geometry, Z0_rel=Z0, Z1_rel=Z1)
    margins = world.margins if margin is None else Margins.parse(margin)
    runs = []
    warnings: list[str] = []
    for alg in algorithms:
        plan = make_plan(geometry, algorithm=alg, samples=samples, margin=margins)
        warnings.extend(f"{alg}: {w}" for w in plan.warnings)
        tr = track_plan(world, plan, cfg)
        f8 = feasibility_test(world, plan, cfg) if fig8 else None
        runs.append(AlgorithmRun(alg, plan, tr, summarize(alg, tr, world, plan.fov), f8))
    b = bs = None
    if with_baseline:
        b = baseline(world, cfg, p_goal_px=geometry.p1_px)  # the measured goal, as the plans end there
        bs = summarize("baseline", b, world)
    return Experiment(world, geometry, cfg, float(depth_noise), tuple(runs), b, bs, tuple(warnings))


TABLE_COLUMNS = ("run", "plan_visible", "plan_dev", "sim_visible", "sensor_clear_px", "fov_clear_px", "max_track_err_px",
                 "final_err_px", "path_len", "max_dev", "fig8_mean_px", "fig8_max_px", "failure")


def summary_rows(exp: Experiment) -> list[dict[str, Any]]:
    """One dict per run (algorithms, then the baseline); lengths in cm for metric worlds, else zeta units."""
    from ..core.metrics import camera_path, straight_line_deviation

    unit = 100.0 if exp.world.units == "m" else 1.0
    rows = []
    for r in exp.runs:
        s = r.summary
        C, _ = camera_path(r.plan, exp.world.K)
        rows.append({
            "run": r.name, "plan_visible": bool(r.plan.visible),
            "plan_dev": float(straight_line_deviation(C).max()) * unit, "sim_visible": s.visible,
            "sensor_clear_px": s.min_clearance_px, "fov_clear_px": s.min_clearance_margin_px,
            "max_track_err_px": s.max_error_px, "final_err_px": s.final_error_px,
            "path_len": s.path_length * unit, "max_dev": s.max_deviation * unit,
            "fig8_mean_px": float(np.nanmean(r.fig8.mean_px)) if r.fig8 is not None else None,
            "fig8_max_px": float(np.nanmax(r.fig8.max_px)) if r.fig8 is not None else None,
            "failure": s.failure or (r.fig8.failure if r.fig8 is not None else None) or "",
        })
    if exp.baseline_summary is not None:
        s = exp.baseline_summary
        rows.append({
            "run": "baseline", "plan_visible": None, "plan_dev": None, "sim_visible": s.visible,
            "sensor_clear_px": s.min_clearance_px, "fov_clear_px": s.min_clearance_margin_px,
            "max_track_err_px": None, "final_err_px": s.final_error_px,
            "path_len": s.path_length * unit, "max_dev": s.max_deviation * unit,
            "fig8_mean_px": None, "fig8_max_px": None,
            "failure": s.failure or ("" if s.converged else "did not converge"),
        })
    return rows


#: decimals per column (sub-pixel convergence errors need more than clearances and lengths)
_DECIMALS = {"final_err_px": 3, "fig8_mean_px": 3, "fig8_max_px": 3}


def _fmt(v: Any, decimals: int = 1) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        if not np.isfinite(v):
            return str(v)
        return f"{v:.{decimals}f}"
    return str(v)


def format_table(exp: Experiment) -> str:
    """A fixed-width text table (one row per algorithm + baseline) and a legend line."""
    rows = summary_rows(exp)
    lu = "cm" if exp.world.units == "m" else "zeta"
    head = {"run": "run", "plan_visible": "plan vis", "plan_dev": f"plan dev {lu}", "sim_visible": "sim vis", "sensor_clear_px": "sensor clr px",
            "fov_clear_px": "fov clr px", "max_track_err_px": "max err px", "final_err_px": "final px",
            "path_len": f"path {lu}", "max_dev": f"dev {lu}", "fig8_mean_px": "fig8 mean", "fig8_max_px": "fig8 max",
            "failure": "note"}
    cells = [[head[c] for c in TABLE_COLUMNS]] + [[_fmt(r[c], _DECIMALS.get(c, 1)) for c in TABLE_COLUMNS] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(TABLE_COLUMNS))]
    lines = ["  ".join(c.ljust(w) if i in (0, len(widths) - 1) else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))).rstrip()
             for row in cells]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)
