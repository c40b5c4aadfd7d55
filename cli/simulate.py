"""``ibvsplan simulate``: closed-loop IBVS simulation of plans (the paper replica by default).

Only click (and cli._common) at module level; numpy, the planner, the simulator and cv2 (pictures)
are imported inside the command.
"""

from __future__ import annotations

import click

from ibvsplan.options import ALGORITHM_NAMES

from ._common import check_with, info, input_label, run, warn


def _algorithms(ctx, param, value):  # noqa: ANN001 - click callback
    names: list[str] = []
    for v in value or ("a,b,c,cmin",):
        for n in str(v).split(","):
            n = n.strip().lower()
            if not n:
                continue
            if n not in ALGORITHM_NAMES:
                raise click.BadParameter(f"{n!r} is not one of {', '.join(ALGORITHM_NAMES)}")
            if n not in names:
                names.append(n)
    return tuple(names)


@click.command("simulate")
@click.option("--geometry", "geometry_path", type=click.Path(dir_okay=False, allow_dash=True), default=None,
              help="Geometry YAML with K (e.g. from `ibvsplan estimate`).  The object is reconstructed in frame 0 "
                   "as X = Z0 K^-1 p0 (up to zeta) and the goal pose from G, g.  Default: the built-in paper replica.")
@click.option("--algorithm", "-a", "algorithms", multiple=True, callback=_algorithms, metavar="A[,B..]",
              help="Algorithms to simulate (repeat or comma-separate; default a,b,c,cmin).")
@click.option("--zeta-error", type=float, default=0.2, show_default=True,
              help="Relative error of the depth scale in the interaction matrix (the paper had ~20 %).")
@click.option("--depth-noise", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
              help="Per-point relative depth error (std) of the geometry given to the planner: makes planned "
                   "configurations infeasible, like an imperfect reconstruction (Fig. 8 errors grow with it).")
@click.option("--noise", "noise_px", type=click.FloatRange(min=0.0), default=0.0, show_default=True, metavar="PX",
              help="Gaussian pixel noise (std) on the measured points.")
@click.option("--gain", type=click.FloatRange(min=0.0, min_open=True), default=1.0, show_default=True,
              help="IBVS gain lambda (1/s).")
@click.option("--dt", type=click.FloatRange(min=0.0, min_open=True), default=0.05, show_default=True,
              help="Control period (s).")
@click.option("--duration", type=click.FloatRange(min=0.0, min_open=True), default=10.0, show_default=True,
              help="Time to traverse a plan (s; quintic profile).")
@click.option("--interaction", type=click.Choice(["current", "desired", "mean"]), default="current", show_default=True,
              help="Where L is evaluated: measured points, reference points, or the mean of both.")
@click.option("--feed-forward/--no-feed-forward", default=True, show_default=True,
              help="Add L^+ ds*/dt of the moving reference.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of pixel and depth noise.")
@click.option("--margin", default=None, callback=check_with("ibvsplan.types:Margins.parse"), metavar="PX|L,R,T,B",
              help="Planner safety margin (default: the paper's 100,100,100,50 for the replica, 20 px for a geometry file).")
@click.option("--samples", "-n", type=click.IntRange(min=2), default=101, show_default=True, help="tau samples per plan.")
@click.option("--fig8/--no-fig8", default=True, show_default=True,
              help="Run the paper's Fig. 8 test (servo successively to tau_k = k/25).")
@click.option("--baseline/--no-baseline", "with_baseline", default=True, show_default=True,
              help="Also run plain IBVS straight to the goal (no plan).")
@click.option("--out", "out_dir", default=None, type=click.Path(file_okay=False),
              help="Write summary.csv, fig8.csv, track_<alg>.csv, camera.csv and PNG pictures here (created if missing).")
def simulate(geometry_path, algorithms, zeta_error, depth_noise, noise_px, gain, dt, duration, interaction,
             feed_forward, seed, margin, samples, fig8, with_baseline, out_dir):
    """Simulate an eye-in-hand camera tracking each plan with classic IBVS
    (v = -lambda L^+ (s - s*) + feed-forward, point interaction matrix with the
    planned depths), run the paper's Fig. 8 feasibility test, and plain IBVS with
    no plan as a baseline.  Prints one table row per run on stdout: plan visible,
    planned camera deviation, simulated visibility on the sensor, clearances, max
    tracking error, camera path length and deviation from the straight line
    (cm for the replica, zeta units for a geometry file), Fig. 8 mean/max error.

    \b
    Example:
      ibvsplan simulate
      ibvsplan simulate -a cmin,b --zeta-error 0.2 --noise 0.5 --out sim_out
      ibvsplan simulate --geometry geometry.yaml --out sim_out
    """

    # every stderr line names the input, as plan/estimate/render do: simulate[geometry.yaml] or simulate[replica]
    label = input_label("simulate", [geometry_path if geometry_path is not None else "replica"])

    def work():
        from ibvsplan.sim import ControllerConfig, world_from_geometry, world_from_scene
        from ibvsplan.sim.experiment import format_table, run_experiment

        cfg = ControllerConfig(gain=gain, dt=dt, interaction=interaction, feed_forward=feed_forward,
                               zeta_error=zeta_error, noise_px=noise_px, seed=seed, duration_s=duration)
        geom = None
        edges: tuple = ()
        if geometry_path is not None:
            from ibvsplan.core.planner import DEFAULT_MARGIN_PX
            from ibvsplan.io.geometry_file import load_geometry
            from ibvsplan.types import Margins

            geom = load_geometry(geometry_path)
            margins = Margins.parse(DEFAULT_MARGIN_PX if margin is None else margin)
            world = world_from_geometry(geom, margins=margins)
            what = f"geometry {geometry_path} (lengths in zeta units)"
        else:
            from ibvsplan.synthetic import paper_replica
            from ibvsplan.types import Margins

            sc = paper_replica()
            world = world_from_scene(sc)
            if margin is not None:
                import dataclasses

                world = dataclasses.replace(world, margins=Margins.parse(margin))
            edges = sc.edges
            what = f"paper replica ({sc.distance_m * 100:.1f} cm, {sc.rotation_deg:.1f} deg)"
        if out_dir is not None:  # a file, an unwritable folder: refused before the simulation, not after it
            _check_out_dir(out_dir)
        exp = run_experiment(world, algorithms, cfg, geometry=geom, depth_noise=depth_noise,
                             margin=world.margins, samples=samples, fig8=fig8, with_baseline=with_baseline)
        info(f"{label}: {what}, margins {world.margins.as_tuple()} px, gain {gain:g}/s, dt {dt:g} s, "
             f"zeta error {zeta_error:+.0%}, depth noise {depth_noise:g}, pixel noise {noise_px:g} px, seed {seed}")
        for w in exp.warnings:
            warn(w, label)
        if out_dir is not None:
            files = write_outputs(exp, out_dir, edges)
            info(f"{label}: wrote {len(files)} files to {out_dir}")
        click.echo(format_table(exp))

    run(work, label)


def _check_out_dir(out_dir: str) -> None:
    """InputError (exit 3) when --out cannot become the output folder: a file, or under a folder that cannot be
    written (nothing is created here: the folder is made when the outputs are written)."""
    import os
    from pathlib import Path

    from ibvsplan.errors import InputError

    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise InputError("--out names a file, not a folder", where=out_dir, hint="give a folder for the outputs")
    base = p if p.exists() else next((a for a in p.absolute().parents if a.exists()), Path("/"))
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise InputError(f"cannot create the output folder ({base} is not a writable folder)", where=out_dir,
                         hint="give a writable --out folder")


def write_outputs(exp, out_dir: str, edges=()) -> list[str]:  # noqa: ANN001 - Experiment
    """CSV tables and PNG pictures of an experiment into ``out_dir`` (created if missing)."""
    import csv
    import io
    from pathlib import Path

    import numpy as np

    from ibvsplan.io.atomic import ensure_dir, write_text_atomic
    from ibvsplan.sim.experiment import TABLE_COLUMNS, summary_rows

    out = ensure_dir(out_dir)
    files: list[str] = []

    def csv_text(header, rows) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
        return buf.getvalue()

    def cell(v):  # noqa: ANN001
        if v is None:
            return ""
        if isinstance(v, bool):
            return "1" if v else "0"
        if isinstance(v, float):
            return f"{v:.6g}"
        return str(v)

    rows = summary_rows(exp)
    f = out / "summary.csv"
    write_text_atomic(f, csv_text(TABLE_COLUMNS, [[cell(r[c]) for c in TABLE_COLUMNS] for r in rows]))
    files.append(str(f))
    if any(r.fig8 is not None for r in exp.runs):
        body = []
        for r in exp.runs:
            if r.fig8 is None:
                continue
            for k, tau in enumerate(r.fig8.tau):
                body.append([r.name, str(k), f"{tau:.6g}", cell(float(r.fig8.mean_px[k])), cell(float(r.fig8.max_px[k])),
                             cell(bool(r.fig8.converged[k]))])
        f = out / "fig8.csv"
        write_text_atomic(f, csv_text(["run", "k", "tau", "mean_px", "max_px", "converged"], body))
        files.append(str(f))
    cam_rows = []
    trajs = [(r.name, r.track) for r in exp.runs] + ([("baseline", exp.baseline)] if exp.baseline is not None else [])
    for name, tr in trajs:
        body = []
        for k in range(len(tr.t_s)):
            for i in range(tr.p_px.shape[1]):
                body.append([f"{tr.t_s[k]:.6g}", f"{tr.tau_ref[k]:.6g}", str(i), f"{tr.p_px[k, i, 0]:.6f}",
                             f"{tr.p_px[k, i, 1]:.6f}", f"{tr.p_ref_px[k, i, 0]:.6f}", f"{tr.p_ref_px[k, i, 1]:.6f}",
                             f"{tr.error_px[k, i]:.6f}"])
            c = tr.centre_0[k]
            cam_rows.append([name, f"{tr.t_s[k]:.6g}", f"{c[0]:.9g}", f"{c[1]:.9g}", f"{c[2]:.9g}"])
        f = out / f"track_{name}.csv"
        write_text_atomic(f, csv_text(["t", "tau_ref", "point", "u", "v", "u_ref", "v_ref", "err_px"], body))
        files.append(str(f))
    f = out / "camera.csv"
    write_text_atomic(f, csv_text(["run", "t", "x", "y", "z"], cam_rows))
    files.append(str(f))

    from ibvsplan.viz import figures as fg

    world = exp.world
    X0 = (world.cMo_0[:3, :3] @ world.X_obj.T).T + world.cMo_0[:3, 3]
    for r in exp.runs:
        img = fg.plan_figure(r.plan, K=world.K, edges=edges, X_obj_0=X0, sim_p_px=r.track.p_px,
                             sim_centre_0=r.track.centre_0, units=world.units)
        f = out / f"sim_{r.name}.png"
        fg.save_png(str(f), img)
        files.append(str(f))
    if exp.baseline is not None:
        b = exp.baseline
        left = fg.draw_image_paths(b.p_px, world.image_size, fov_full=world.fov_full, fov=world.fov, edges=edges,
                                   title="plain IBVS to the goal (no plan)", path_label="simulated path",
                                   lines=[f"final error {b.final_error_px:.3f} px, "
                                          f"sensor clearance {world.fov_full.clearance(b.p_px).min():.1f} px"])
        goal = world.goal_centre_0
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(b.centre_0, axis=0), axis=1))])
        arc = arc / max(arc[-1], 1e-12)
        unit, ustr = (100.0, "cm") if world.units == "m" else (1.0, "zeta units")
        from ibvsplan.sim import line_deviation

        right = fg.draw_camera_paths(
            [fg.CameraPath("straight line", np.stack([np.zeros(3), goal]), colour=fg.COLOURS["a"], dashed=True),
             fg.CameraPath("plain IBVS camera centre", b.centre_0, world.R_0_from(b.cMo), arc,
                           colour=fg.COLOURS["baseline"])],
            size=(left.shape[1], max(380, left.shape[1] * 9 // 20)), title="camera path: plain IBVS",
            X_obj=X0, edges=edges, K=world.K, image_size=world.image_size, units=world.units,
            lines=[f"max deviation from line {line_deviation(b.centre_0, np.zeros(3), goal).max() * unit:.1f} {ustr}"])
        f = out / "sim_baseline.png"
        fg.save_png(str(f), fg.vstack_images([left, right]))
        files.append(str(f))
    f8 = [(r.name, r.fig8.tau, r.fig8.mean_px, r.fig8.max_px) for r in exp.runs if r.fig8 is not None]
    if f8:
        f = out / "fig8.png"
        fg.save_png(str(f), fg.draw_fig8(f8))
        files.append(str(f))
    return files
