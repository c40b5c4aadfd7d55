"""A peer's controller tracks an ibvsplan plan: Machine Vision Toolbox for Python's IBVS servo on the paper replica.

Needs the optional extra ``interop`` (``pip install 'ibvsplan[interop]'``, or ``make interop``, which installs it in
its own ``.venv-interop``: the toolbox pulls opencv-python and opencv-contrib-python, which share the ``cv2``
package with ibvsplan's opencv-python-headless).

What it does: plan the paper replica with ``cmin`` over ``--duration`` seconds, then drive MVTB's
``machinevisiontoolbox.IBVS`` servo (its own image Jacobian ``CentralCamera.visjac_p``, pseudo-inverse law and
``SE3.Delta`` pose update, unmodified) with the plan as a *moving target*: at every control step k its target
``p_star`` is s*(t_k) plus a feed-forward lead and its depth is the plan's Z(tau(t_k)) (times 1 + zeta error)::

    MVTB's step:  v_k = -lambda J^+ (uv_k - p_star_k)     (a displacement per step; lambda = gain * dt)
    target:       p_star_k = s*(t_k) + ds*/dt(t_k) * dt / lambda
    so            v_k = -lambda J^+ (uv_k - s*(t_k)) + J^+ ds*/dt(t_k) dt      (IBVS + feed-forward)

with s*(t), ds*/dt from ``Plan.sample`` (exact velocities).  After the plan it holds the goal until every point
is within ``tol`` px.  The same plan is tracked by ibvsplan's own simulator (``ibvsplan.sim.track_plan``, same
gain, period and zeta error) and both runs are printed as one table.

Inputs: the built-in paper replica by default; ``--plan FILE`` (a YAML plan of ``ibvsplan plan``, with K, timed
with ``--duration``) and/or ``--geometry FILE`` (a geometry file with K, e.g. from ``ibvsplan estimate``): the
world is rebuilt in frame 0 from the geometry (``ibvsplan.sim.world_from_geometry``: X = Z0 K^-1 p0, the goal
pose from G, g; lengths in units of zeta), or from the plan's own end points when only ``--plan`` is given; a
geometry without ``--plan`` is planned here (``--algorithm``, ``--samples``, ``--duration``, ``--margin``).

Run:  .venv-interop/bin/python examples/mvtb_track.py [--plan plan.yaml] [--geometry geometry.yaml] [--gain 1]
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

import numpy as np

os.environ.setdefault("MPLBACKEND", "Agg")  # the toolbox imports matplotlib; never open a window


@dataclass(frozen=True)
class Run:
    name: str
    t_s: np.ndarray  # (N,)
    p_px: np.ndarray  # (N, m, 2) true projections at each step
    ref_px: np.ndarray  # (N, m, 2) the plan's s*(t) at each step (the goal while holding)
    centre_0: np.ndarray  # (N, 3) camera centres in frame 0 (m)
    failure: str | None = None

    @property
    def final_error_px(self) -> float:
        return float(np.linalg.norm(self.p_px[-1] - self.ref_px[-1], axis=-1).max())

    @property
    def max_tracking_error_px(self) -> float:
        return float(np.linalg.norm(self.p_px - self.ref_px, axis=-1).max())


def as_world(scene):  # noqa: ANN001, ANN201
    """An ``ibvsplan.sim.SimWorld`` as is, or the world of a synthetic scene (the paper replica)."""
    from ibvsplan.sim import SimWorld, world_from_scene

    return scene if isinstance(scene, SimWorld) else world_from_scene(scene)


def track_with_mvtb(scene, plan, *, gain: float = 1.0, dt: float = 0.05, zeta_error: float = 0.2,
                    settle_s: float = 10.0, tol_px: float = 1e-3) -> Run:
    """Drive ``machinevisiontoolbox.IBVS`` along ``plan`` (timed, pixels of the world's K) from the initial pose of
    ``scene`` (a synthetic scene or an ``ibvsplan.sim.SimWorld``)."""
    from machinevisiontoolbox import IBVS, CentralCamera
    from spatialmath import SE3

    if plan.t_s is None:
        raise ValueError("plan a duration first (plan(..., duration=S))")
    world = as_world(scene)
    K = world.K
    rho = 1e-5  # MVTB: focal length f (m) over pixel pitch rho (m)
    W, H = world.image_size
    cam = CentralCamera(f=[K[0, 0] * rho, K[1, 1] * rho], rho=rho, pp=(K[0, 2], K[1, 2]), imagesize=(W, H))
    P = np.ascontiguousarray(world.X_obj.T)  # (3, m) world (= object) points
    pose_0 = SE3(np.linalg.inv(world.cMo_0), check=False)  # camera in the world
    lam = gain * dt
    s0 = plan.sample(0.0)
    ibvs = IBVS(cam, P=P, p_d=s0.p_px.T, pose_0=pose_0, lmbda=lam, depth=s0.Z_rel * (1 + zeta_error),
                graphics=False, eterm=0.0)
    ibvs.init()
    D = float(plan.t_s[-1])
    n_plan = int(np.ceil(D / dt)) + 1
    n_hold = int(np.ceil(settle_s / dt))
    goal = plan.p_px[-1]
    ts, ps, refs, cs = [], [], [], []
    T0 = np.asarray(world.cMo_0)
    failure = None
    for k in range(n_plan + n_hold):
        t = k * dt
        if k < n_plan:
            s = plan.sample(min(t, D))
            ref, lead, Z = s.p_px, s.p_dot_px * (dt / lam), s.Z_rel
        else:
            ref, lead, Z = goal, 0.0, plan.Z_rel[-1]
        uv = cam.project_point(P)  # where the points are now (2, m)
        ts.append(t)
        ps.append(uv.T.copy())
        refs.append(ref)
        oMc = np.asarray(cam.pose.A)
        cs.append((T0 @ oMc)[:3, 3])  # camera centre in frame 0
        if not np.all(np.isfinite(uv)):
            failure = "a point went behind the camera"
            break
        if k >= n_plan and np.linalg.norm(uv.T - goal, axis=-1).max() < tol_px:
            break
        ibvs.p_star = (ref + lead).T
        ibvs.depth = Z * (1 + zeta_error)
        if ibvs.step(k) < 0:
            failure = "MVTB step failed"
            break
    return Run("MVTB IBVS", np.array(ts), np.array(ps), np.array(refs), np.array(cs), failure)


def track_with_ibvsplan(scene, plan, *, gain: float = 1.0, dt: float = 0.05, zeta_error: float = 0.2,
                        settle_s: float = 10.0, tol_px: float = 1e-3) -> Run:
    """The same job for ibvsplan's own simulator (``ibvsplan.sim.track_plan``)."""
    from ibvsplan.sim import ControllerConfig
    from ibvsplan.sim.ibvs import track_plan

    world = as_world(scene)
    cfg = ControllerConfig(gain=gain, dt=dt, zeta_error=zeta_error, settle_s=settle_s, tol_px=tol_px)
    tr = track_plan(world, plan, cfg)
    return Run("ibvsplan.sim", tr.t_s, tr.p_px, tr.p_ref_px, tr.centre_0, tr.failure)


def table_rows(scene, runs) -> list[dict]:
    """One row per run: final and max error, clearance to the sensor and to the reduced FOV, camera path."""
    from ibvsplan.sim.ibvs import line_deviation

    world = as_world(scene)
    sensor = world.fov_full
    reduced = world.fov
    k = 100.0 if world.units == "m" else 1.0  # cm, or units of zeta
    rows = []
    for r in runs:
        C = r.centre_0
        rows.append({
            "controller": r.name,
            "final error px": r.final_error_px,
            "max tracking error px": r.max_tracking_error_px,
            "visible (sensor)": bool(r.failure is None and sensor.clearance(r.p_px).min() >= 0),
            "min clearance sensor px": float(sensor.clearance(r.p_px).min()),
            "min clearance reduced FOV px": float(reduced.clearance(r.p_px).min()),
            f"camera path {_unit(world)}": k * float(np.linalg.norm(np.diff(C, axis=0), axis=1).sum()),
            f"max deviation {_unit(world)}": k * float(line_deviation(C, world.centre_0(world.cMo_0),
                                                                       world.goal_centre_0).max()),
            "steps": len(r.t_s),
        })
    return rows


def markdown(rows) -> str:
    keys = list(rows[0])
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        out.append("| " + " | ".join(f"{v:.3f}" if isinstance(v, float) else ("yes" if v is True else "no" if v is False else str(v))
                                     for v in r.values()) + " |")
    return "\n".join(out)


def _unit(world) -> str:  # noqa: ANN001
    return "cm" if world.units == "m" else "zeta"


def parser() -> argparse.ArgumentParser:
    """The command line (no import of the toolbox: ``--help`` works without the extra ``interop``)."""
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n")[0],
        epilog="Example: examples/mvtb_track.py --geometry out/geometry.yaml --duration 10   |   "
               "examples/mvtb_track.py --plan out/plan.yaml --geometry out/geometry.yaml")
    ap.add_argument("--plan", metavar="FILE", default=None,
                    help="YAML plan written by `ibvsplan plan ... --duration S -o plan.yaml` (timed; with K, or give "
                         "--geometry): tracked as it is.  Default: plan the replica or --geometry here.")
    ap.add_argument("--geometry", metavar="FILE", default=None,
                    help="geometry file with K (`ibvsplan estimate`): the world the controllers run in (object "
                         "points and goal pose rebuilt in frame 0, lengths in units of zeta).  Default: the plan's "
                         "own end points with --plan, else the built-in paper replica.")
    ap.add_argument("--algorithm", default="cmin", help="planner algorithm when planning here (a, b, c, cmin) [cmin]")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds to traverse a plan made here [10]")
    ap.add_argument("--samples", type=int, default=101, help="tau samples of a plan made here [101]")
    ap.add_argument("--margin", default=None, help="FOV margin px (N or L,R,T,B) of a plan made here "
                                                   "[the replica's 100,100,100,50; 20 for a geometry]")
    ap.add_argument("--gain", type=float, default=1.0, help="IBVS gain lambda (1/s) of both controllers [1]")
    ap.add_argument("--dt", type=float, default=0.05, help="control period (s) [0.05]")
    ap.add_argument("--zeta-error", type=float, default=0.2,
                    help="relative error of the depths given to both controllers' interaction matrix [0.2]")
    return ap


def load_inputs(a: argparse.Namespace):  # noqa: ANN201
    """(world, timed plan, description) from the command line (only ibvsplan, no toolbox)."""
    from ibvsplan.core.planner import plan as make_plan
    from ibvsplan.sim import world_from_geometry
    from ibvsplan.types import Margins

    geom = None
    if a.geometry is not None:
        from ibvsplan.io.geometry_file import load_geometry

        geom = load_geometry(a.geometry)
    if a.plan is not None:
        from ibvsplan.io.plan_file import read_plan

        p = read_plan(a.plan)
        if p.t_s is None:
            raise SystemExit(f"{a.plan}: the plan is not timed: plan it with --duration S")
        source = geom if geom is not None else _plan_end_points(p, a.plan)
        world = world_from_geometry(source, margins=p.margins)
        return world, p, f"plan {a.plan} ({p.algorithm}, {float(p.t_s[-1]):g} s) in the world of {a.geometry or a.plan}"
    if geom is not None:
        margins = Margins.parse(20 if a.margin is None else a.margin)
        p = make_plan(geom, a.algorithm, samples=a.samples, margin=margins, duration=a.duration)
        return world_from_geometry(geom, margins=margins), p, f"geometry {a.geometry}, {a.algorithm} plan over {a.duration:g} s"
    from ibvsplan.sim import world_from_scene
    from ibvsplan.synthetic import paper_replica

    scene = paper_replica()
    margins = scene.margins if a.margin is None else Margins.parse(a.margin)
    p = make_plan(scene.geometry(), a.algorithm, samples=a.samples, margin=margins, duration=a.duration)
    return world_from_scene(scene), p, f"paper replica, {a.algorithm} plan over {a.duration:g} s"


def _plan_end_points(p, where: str):  # noqa: ANN001, ANN202
    """The geometry of a plan's end points (tau = 0 and 1): its first and last samples, G(1), g(1), K."""
    from ibvsplan.types import Geometry

    K = p.info.get("K")
    if K is None or p.G_0_from_tau is None:
        raise SystemExit(f"{where}: the plan has no K (or no G(tau)): give --geometry FILE with K")
    return Geometry(p0_px=p.p_px[0], p1_px=p.p_px[-1], Z0_rel=p.Z_rel[0], Z1_rel=p.Z_rel[-1],
                    G_0_from_1=p.G_0_from_tau[-1], g_0_from_1=p.g_0_from_tau[-1], image_size=tuple(p.image_size),
                    K=np.asarray(K, float))


def main(argv: "list[str] | None" = None) -> None:
    a = parser().parse_args(argv)
    world, p, what = load_inputs(a)
    kw = dict(gain=a.gain, dt=a.dt, zeta_error=a.zeta_error)
    runs = [track_with_mvtb(world, p, **kw), track_with_ibvsplan(world, p, **kw)]
    print(f"{what}, gain {a.gain:g}/s, dt {a.dt:g} s, zeta error {a.zeta_error:+.0%}")
    print(markdown(table_rows(world, runs)))


if __name__ == "__main__":
    main()
