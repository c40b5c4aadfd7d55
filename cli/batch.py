"""``ibvsplan batch``: one plan per bag, a summary table, make-like skipping, sharding."""

from __future__ import annotations

import sys

import click

from ibvsplan.options import (ALGORITHM_NAMES, DEFAULT_ALGORITHM, DEFAULT_MARGIN_PX, DEFAULT_SAMPLES,
                              PLAN_OPTION_NAMES, PlanRequest)

from ._bag_options import bag_options, frame_bundle
from ._common import check_with, given_options, info, max_pixels_option, parse_with, run
from ._estimation_options import estimation_bundle, estimation_options
from ._help import BATCH, OUTPUT, PLANNING, GroupedCommand

PLAN_OPTS = PLAN_OPTION_NAMES


@click.command(
    "batch",
    cls=GroupedCommand,
    help_groups={OUTPUT: ("out_dir", "normalized", "camera_path", "write_bag"), BATCH: ("jobs", "keep_going", "force", "shard", "quiet"),
                 PLANNING: PLAN_OPTS},
    context_settings={"help_option_names": ["-h", "--help"]},
)
@click.argument("bags", nargs=-1, required=True, metavar="BAG...")
@click.option("--out-dir", "-o", required=True, metavar="DIR", help="Folder for BAGNAME.csv, BAGNAME.yaml and summary.csv (created).")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=1, show_default=True, help="Worker processes.")
@click.option(
    "--keep-going/--stop-on-error",
    "-k",
    default=True,
    show_default=True,
    help="Go on past a failing bag (it is reported in summary.csv), or stop at the first failure.",
)
@click.option("--force", is_flag=True, help="Redo bags whose outputs are newer than the bag (skipped otherwise, like make).")
@click.option(
    "--shard",
    metavar="K/N",
    callback=check_with("ibvsplan.batch:parse_shard"),
    default=None,
    help="Process only shard K of N (0-based): the sorted inputs i with i % N == K. "
    "The summary is then DIR/summary-K-of-N.csv.",
)
@click.option(
    "--write-bag",
    is_flag=True,
    help="Also write a copy of each bag with its plan on /ibvsplan/trajectory (trajectory_msgs/msg/JointTrajectory: "
    "joints <id>/u, <id>/v, <id>/Z with velocities and accelerations) and /ibvsplan/plan "
    "(ibvsplan_msgs/msg/ImagePointPlan): DIR/BAGNAME.plan.bag (ROS1) or DIR/BAGNAME_plan/ (ROS2).",
)
@click.option("--normalized", is_flag=True,
              help="Also write normalised coordinates x, y (and dx_dt, dy_dt with --duration) of the undistorted "
                   "pixels with each bag's K, as `ibvsplan plan --normalized`; a bag without any K fails.")
@click.option("--camera-path", "camera_path", is_flag=True,
              help="Also write DIR/BAGNAME.tum: the planned camera pose of every sample (TUM format, frame = "
                   "initial camera, translation up to scale), as `ibvsplan plan --camera-path`.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar and no per-bag messages on stderr.")
@click.option("--algorithm", "-a", type=click.Choice(ALGORITHM_NAMES), default=None,
              help=f"Planning algorithm, as in `ibvsplan plan`. [default: {DEFAULT_ALGORITHM}]")
@click.option("--samples", "-n", type=click.IntRange(min=2), default=None,
              help=f"Samples of tau, as in `ibvsplan plan`. [default: {DEFAULT_SAMPLES}]")
@click.option("--margin", default=None, callback=parse_with("ibvsplan.options:parse_margin"), metavar="PX|L,R,T,B",
              help=f"FOV safety margin in px, as in `ibvsplan plan`. [default: {DEFAULT_MARGIN_PX:g}]")
@click.option("--duration", type=click.FloatRange(min=0.0, min_open=True), default=None, metavar="S",
              help="Time each plan over S seconds (adds a t column), as in `ibvsplan plan`.")
@click.option("--select-point", default=None, metavar="I", help="Algorithm b: the point on a straight image line.")
@max_pixels_option
@bag_options
@estimation_options
def batch(**kw) -> None:
    """Plan for many ROS bags: one DIR/BAGNAME.csv and .yaml per bag, plus DIR/summary.csv.

    Each BAG is a ROS1 .bag, a ROS2 bag folder or a lone .db3/.mcap; a folder that is not
    a bag stands for the bags inside it.  Bag and estimation options apply to every bag.

    \b
    Example:
      ibvsplan batch datasets/bags --out-dir plans              # a folder of bags
      ibvsplan batch runs/*.bag --out-dir plans --jobs 2
      ibvsplan batch runs/ --out-dir plans --topic /camera/image_raw --goal-time 4.5
      ibvsplan batch runs/ --out-dir plans --duration 8 --normalized --camera-path --write-bag
      # Slurm array job, task K of 8:
      ibvsplan batch runs/ --out-dir plans --shard $SLURM_ARRAY_TASK_ID/8 -q

    DIR/summary.csv has one row per bag, sorted by path, with status ok, error, skipped or
    cancelled, and outputs new, current, stale (a failed bag keeps the plan of an earlier run)
    or none:

    \b
      bag,status,inliers,visible,min_clearance_px,endpoint_residual_px,error,outputs

    A progress bar is shown on a terminal (stderr), nothing with -q.

    Exit code 0 when every bag is ok or skipped, 1 when any bag failed (the others are
    still processed and written), 2 for a usage error, 3 when DIR cannot be created.
    """
    ctx = click.get_current_context()
    run(lambda: _batch(kw, ctx))


def _batch(kw: dict, ctx: click.Context) -> None:
    from ibvsplan.batch import run_batch
    from ibvsplan.options import check_usage

    est, frames = estimation_bundle(ctx, kw), frame_bundle(ctx, kw)
    req = PlanRequest(**{k: kw[k] for k in PLAN_OPTS if kw[k] is not None}, normalized=kw["normalized"],
                      given=given_options(ctx, PLAN_OPTS))
    check_usage(est, frames, bag=True)  # --probe (an image) and conflicting routes: a usage error, not N failures
    # the workers get the options in the CLI's spelling (the options fingerprint of each plan is over them)
    input_opts = {**est.as_kwargs(), **frames.as_kwargs()}
    plan_opts = req.as_kwargs(given_only=True)
    quiet = kw["quiet"]
    show_bar = not quiet and sys.stderr.isatty()
    errors: list[str] = []

    warnings: list[str] = []

    def on_result(row: dict) -> None:
        for w in row.get("warnings") or ():
            warnings.append(f"{row['bag']}: {w}")
            if not quiet and not show_bar:
                info(f"warning: {row['bag']}: {w}")
        if row["status"] == "error":
            errors.append(f"{row['bag']}: {row.get('error', '')}")
            if not quiet and not show_bar:
                info(f"failed: {row['bag']}: {row.get('error', '')}")

    from ibvsplan.batch import expand_inputs, parse_shard, shard_inputs

    try:
        n = len(shard_inputs(expand_inputs(kw["bags"]), parse_shard(kw["shard"])))
    except Exception:  # noqa: BLE001 - run_batch reports it properly below
        n = 0
    if show_bar and n:
        with click.progressbar(length=n, label="planning", file=sys.stderr, show_pos=True, item_show_func=lambda r: r) as bar:
            last = {"bag": ""}

            def tick(row: dict) -> None:
                on_result(row)
                last["bag"] = row["bag"]
                bar.update(1, row["bag"][-40:])

            res = run_batch(
                kw["bags"], kw["out_dir"], jobs=kw["jobs"], keep_going=kw["keep_going"], force=kw["force"],
                shard=kw["shard"], input_opts=input_opts, plan_opts=plan_opts, on_result=tick, write_bag=kw["write_bag"],
                normalized=kw["normalized"], camera_path=kw["camera_path"],
            )
        for w in warnings:
            info(f"warning: {w}")
        for e in errors:
            info(f"failed: {e}")
    else:
        res = run_batch(
            kw["bags"], kw["out_dir"], jobs=kw["jobs"], keep_going=kw["keep_going"], force=kw["force"],
            shard=kw["shard"], input_opts=input_opts, plan_opts=plan_opts, on_result=on_result, write_bag=kw["write_bag"],
            normalized=kw["normalized"], camera_path=kw["camera_path"],
        )
    c = res.counts
    if not quiet:
        for w in res.warnings:
            info(f"warning: {w}")
        cancelled = f", {c['cancelled']} cancelled" if c.get("cancelled") else ""
        info(f"batch: {c['ok']} ok, {c['error']} failed, {c['skipped']} skipped{cancelled} -> {res.summary_path}")
    sys.exit(res.exit_code)
