"""``ibvsplan plan``: geometry (file, image pair or bag) -> planned image-point paths (CSV/YAML).

Only click (and cli._common) at module level: planning from a geometry file must not import cv2,
pycolmap, scipy.optimize or rosbags.
"""

from __future__ import annotations

import click

from ibvsplan.options import (ALGORITHM_NAMES, BAG_OPTION_NAMES, DEFAULT_ALGORITHM, DEFAULT_MARGIN_PX, DEFAULT_SAMPLES,
                              PlanRequest)

from ._bag_options import bag_options, frame_bundle
from ._common import check_output_not_input, given_options, info, input_label, max_pixels_option, parse_with, run, warn
from ._estimation_options import estimation_bundle, estimation_options, input_files
from ._help import INPUT, OUTPUT, PLANNING, GroupedCommand

#: the planning and output options of `plan` (ibvsplan.options.PlanRequest)
REQUEST_OPTIONS = ("algorithm", "samples", "margin", "duration", "select_point", "normalized", "camera_path",
                   "write_bag", "output")


def summary_line(plan, label: str = "plan", output: str | None = None) -> str:
    """One stderr line: algorithm, visible or not, min FOV clearance, endpoint residual (-> output)."""
    clear = plan.min_clearance_px
    clear = 0.0 if abs(clear) < 5e-3 else clear
    return (
        f"{label}: algorithm {plan.algorithm}, {plan.T} samples x {plan.m} points, "
        f"{'visible' if plan.visible else 'NOT visible'}, min FOV clearance {clear:.2f} px, "
        f"endpoint residual {plan.endpoint_residual_px:.3f} px"
        + ("" if output is None else f" -> {'stdout' if output == '-' else output}")
    )


@click.command("plan", cls=GroupedCommand, help_groups={
    INPUT: ("geometry_path",), PLANNING: ("algorithm", "samples", "margin", "duration", "select_point"),
    OUTPUT: ("output", "normalized", "camera_path", "write_bag", "force")})
@click.argument("inputs", nargs=-1, type=click.Path(allow_dash=False))
@click.option("--geometry", "geometry_path", type=click.Path(dir_okay=False, allow_dash=True),
              help="Geometry YAML (p0, p1, Z0, Z1, G, g, image_size[, fov]); '-' = stdin.  "
                   "Without it, INPUTS (two images or one bag) are estimated first.")
@click.option("--algorithm", "-a", type=click.Choice(ALGORITHM_NAMES), default=DEFAULT_ALGORITHM, show_default=True,
              help="a: straight camera line (eq. 5); b: straight image line for one point (eq. 6); "
                   "c: the paper's algorithm C; cmin: continuous minimal visibility correction.")
@click.option("--samples", "-n", type=click.IntRange(min=2), default=DEFAULT_SAMPLES, show_default=True,
              help="Number of tau samples (including tau = 0 and 1).")
@click.option("--margin", default=None, callback=parse_with("ibvsplan.options:parse_margin"), metavar="PX|L,R,T,B",
              help="Safety margin inside the FOV, one value or left,right,top,bottom px (paper: 100,100,100,50); "
                   f"0 = none.  [default: {DEFAULT_MARGIN_PX:g}]")
@click.option("--duration", type=click.FloatRange(min=0.0, min_open=True), default=None, metavar="S",
              help="Time the plan over S seconds (quintic profile, zero velocity at both ends); adds a t column "
                   "and the exact velocities du_dt, dv_dt, dZ_dt (px/s; of the written pixels).")
@click.option("--select-point", default=None, metavar="I",
              help="Algorithm b: the point moved on a straight image line (index or id; default: nearest the centroid).")
@click.option("--output", "-o", default=None, type=click.Path(dir_okay=False, allow_dash=True),
              help="The plan: *.csv, *.yaml, or - (CSV on stdout).  Needed unless --camera-path or --write-bag "
                   "names the output wanted.  An existing file is replaced.")
@click.option("--normalized", is_flag=True,
              help="Also write normalised image coordinates x, y = K^-1 [u, v, 1] of the undistorted pixels "
                   "(ViSP's vpFeaturePoint x, y), and dx_dt, dy_dt with --duration.  Needs K (--camera, a bag's "
                   "CameraInfo, --focal, self-calibration, or K in the geometry file).")
@click.option("--camera-path", "camera_path", type=click.Path(dir_okay=False), default=None, metavar="FILE",
              help="Also write the planned camera pose of every sample as a TUM trajectory "
                   "(timestamp tx ty tz qx qy qz qw; initial camera frame, translation up to zeta; timestamp = t "
                   "with --duration, else tau).  Needs K.")
@click.option("--write-bag", "write_bag", type=click.Path(), default=None, metavar="BAG",
              help="Also write the plan into a new bag: trajectory_msgs/msg/JointTrajectory on /ibvsplan/trajectory "
                   "(joints <id>/u, <id>/v, <id>/Z with velocities and accelerations) and ibvsplan_msgs/msg/ImagePointPlan "
                   "on /ibvsplan/plan.  *.bag = ROS1, *.mcap = ROS2 mcap, else a ROS2 sqlite3 bag folder.  An "
                   "existing BAG is refused (see --force).")
@click.option("--force", is_flag=True,
              help="Replace an existing --write-bag BAG, if ibvsplan wrote it (it holds the ImagePointPlan topic, and "
                   "its folder nothing but the bag's own files); anything else is never replaced.  All outputs are "
                   "written to temporaries and renamed together once every one is complete.")
@max_pixels_option
@estimation_options
@bag_options
def plan(inputs, geometry_path, algorithm, samples, margin, duration, select_point, output, normalized, camera_path,
         write_bag, force, **input_opts):
    """Plan image-point paths from a geometry file, two images or a bag.

    Writes one row per point per sample (CSV) or the data plus metadata (YAML);
    a one-line summary and any warnings go to stderr, each line naming the input
    (plan[INPUT]: ..., warning: plan[INPUT]: ...).

    \b
    Example:
      ibvsplan plan --geometry geometry.yaml -o plan.csv
      ibvsplan plan --geometry geometry.yaml --algorithm c --margin 100,100,100,50 -o plan.yaml
      ibvsplan plan --geometry geometry.yaml --duration 10 -o - | head
      ibvsplan plan --geometry geometry.yaml --duration 10 --normalized --camera-path cam.tum --write-bag plan.bag -o plan.csv
      ibvsplan plan --geometry geometry.yaml --duration 10 --write-bag plan.bag --force     # the bag only (no -o), replaced
      ibvsplan plan initial.png goal.png --camera camera_info.yaml -o plan.csv
      ibvsplan plan run.bag --topic /camera/image_raw --goal-time 12.5 -o plan.yaml
      ibvsplan plan initial.png goal.png --probe probe.png -o plan.csv      # no K: translation probe
      ibvsplan plan run.bag --probe-index 1 -o plan.csv
    """

    label = input_label("plan", [geometry_path] if geometry_path is not None else inputs)
    ctx = click.get_current_context()
    given = given_options(ctx, REQUEST_OPTIONS)

    def work():
        from ibvsplan.io.plan_file import plan_format
        from ibvsplan.outputs import needs_K, output_set, plan_outputs

        if geometry_path is not None and inputs:
            raise click.UsageError("give either --geometry FILE or INPUTS (two images or one bag), not both")
        if geometry_path is None and not inputs:
            raise click.UsageError("give --geometry FILE, or INPUTS (two images or one bag)")
        if geometry_path is not None:
            _refuse_input_options(ctx, input_opts)
        if output is None and not camera_path and not write_bag:
            raise click.UsageError("no output named: give -o FILE (the plan), --camera-path FILE or --write-bag BAG")
        if output is not None:
            plan_format(output)  # unknown suffix -> error before any work
        req = PlanRequest(algorithm=algorithm, samples=samples, margin=margin, duration=duration,
                          select_point=select_point, normalized=normalized, camera_path=camera_path,
                          write_bag=write_bag, output=output, force=force, given=given)
        ins = (geometry_path, *inputs, *input_files(input_opts))
        for o in (req.output, req.camera_path, req.write_bag):
            check_output_not_input(o, *ins)
        output_set(req)  # every output checked before the work (ibvsplan.outputs, rule 0)
        est = estimation_bundle(ctx, input_opts)
        need = needs_K(req)
        kfree = est.probe is not None or est.far_given
        if need and geometry_path is None and len(inputs) == 2 and kfree and est.camera is None and est.focal is None:
            # a calibration-free route on images without --camera/--focal has no K at all: refuse before the work
            from ibvsplan.core.kinematics import known_K

            known_K(None, need)  # no camera
        geom, report = _geometry(ctx, geometry_path, inputs, input_opts, est, label)
        res = plan_outputs(geom, req, report=report)
        for w in res.plan.warnings:
            warn(w, label)
        info(summary_line(res.plan, label, res.written[0]))  # clearance in the pixels that are written

    run(work, label)


def _geometry(ctx: click.Context, geometry_path: str | None, inputs: tuple, input_opts: dict, est, label: str):  # noqa: ANN001
    """(geometry, report): the geometry file loaded (report None), or the INPUTS estimated (warnings and the
    estimate's summary line printed)."""
    if geometry_path is not None:
        from ibvsplan.io.geometry_file import load_geometry

        return load_geometry(geometry_path), None
    from ibvsplan.pipeline import geometry_from_inputs

    from .estimate import summary_line as estimate_summary

    geom, report = geometry_from_inputs(list(inputs), est, frame_bundle(ctx, input_opts))
    for w in report.warnings:
        warn(w, label)
    info(estimate_summary(report, label=f"{label}: estimate"))
    return geom, report


def _refuse_input_options(ctx: click.Context, input_opts: dict) -> None:
    """Estimation and bag options given with ``--geometry`` (the geometry is estimated already): a usage error, not
    options accepted and ignored (``--undistorted-output`` would not change the plan's pixels)."""
    est, frames = estimation_bundle(ctx, input_opts), frame_bundle(ctx, input_opts)
    given = (*est.estimation_given, *(n for n in BAG_OPTION_NAMES if n in frames.given))  # in the --help order
    if given:
        names = ", ".join("--" + n.replace("_", "-") for n in given)
        raise click.UsageError(f"{names}: estimation or bag option(s), for INPUTS (two images or one bag); a --geometry "
                               "FILE is estimated already: drop them, or give the INPUTS instead of --geometry")
