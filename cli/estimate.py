"""``ibvsplan estimate``: two images (or one bag) -> geometry file (G, g, depths up to scale + report)."""

from __future__ import annotations

from pathlib import Path

import click

from ._bag_options import bag_options, frame_bundle
from ._common import check_output_not_input, info, input_label, max_pixels_option, run, warn
from ._estimation_options import estimation_bundle, estimation_options, input_files
from ._help import OUTPUT, GroupedCommand


@click.command("estimate", cls=GroupedCommand, help_groups={OUTPUT: ("output",)})
@click.argument("inputs", nargs=-1, required=True, type=click.Path(allow_dash=False))
@click.option("--output", "-o", required=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Geometry YAML to write ('-' = stdout).")
@max_pixels_option
@estimation_options
@bag_options
def estimate(inputs, output, **opts):
    """Estimate G, g and depths (up to one scale) from INITIAL GOAL images, or one bag.

    Matches target corners (--features auto, the default: a chessboard, markers
    or a ChArUco board seen in both views) or natural features (SIFT otherwise),
    calibrates (file, bag CameraInfo, options, or focal self-calibration; make a
    camera file with `ibvsplan calibrate`), estimates the two-view geometry (a
    calibrated target: from its pose in each view) and keeps a well-spread
    subset of inliers.  Writes the geometry file read by
    `ibvsplan plan --geometry`, with the K used and the estimation report as
    metadata.  The report summary and warnings go to stderr, each line naming the
    input (estimate[INPUTS]: ..., warning: estimate[INPUTS]: ...).  Nothing is written
    on error (exit 3: bad input file, 5: estimation failed, 6: bag error).

    \b
    Example:
      ibvsplan estimate initial.png goal.png -o geometry.yaml
      ibvsplan estimate a.png b.png --camera camera.yaml -o geometry.yaml   # a target seen in both (auto), else SIFT
      ibvsplan estimate a.png b.png --camera camera.yaml --features sift -o geometry.yaml   # name the detector
      ibvsplan estimate run.bag --initial-index 0 --goal-index -1 -o geometry.yaml
      ibvsplan estimate initial.png goal.png --probe probe.png -o geometry.yaml     # no K: translation probe
      ibvsplan estimate run.bag --probe-index 1 -o geometry.yaml
      ibvsplan estimate initial.png goal.png --infinity-roi 0,0,640,200 -o geometry.yaml   # far region: G
    """

    label = input_label("estimate", inputs)
    ctx = click.get_current_context()

    def work():
        from ibvsplan.io.geometry_file import check_geometry_path, save_geometry
        from ibvsplan.pipeline import geometry_from_inputs

        if len(inputs) not in (1, 2):
            raise click.UsageError(f"give INITIAL GOAL (two images) or one bag, got {len(inputs)} inputs")
        check_geometry_path(output)  # before any work
        parent = Path(output).parent
        if output != "-" and not (parent if str(parent) else Path(".")).is_dir():
            from ibvsplan.errors import InputError

            raise InputError(f"output directory {str(parent)!r} does not exist", where=output, hint="create it first")
        check_output_not_input(output, *inputs, *input_files(opts))
        geom, report = geometry_from_inputs(list(inputs), estimation_bundle(ctx, opts), frame_bundle(ctx, opts))
        save_geometry(geom, output)
        for w in report.warnings:
            warn(w, label)
        info(summary_line(report, label, output))

    run(work, label)


def summary_line(r, label: str = "estimate", output: str | None = None) -> str:
    """One stderr line summarising an estimation report (an ``EstimationReport``, or its ``to_dict()``; ``label``:
    e.g. ``estimate[a.png b.png]``); it ends with the route that found G: for the calibrated route the model it
    used (``route essential | homography | rotation (calibrated | self-calibrated | coarse-guess)``), a calibrated
    target's pose ``route target (calibrated)``, else
    ``route probe``, ``route infinity``.  The numbers are those of the report's file record (rounded)."""
    if hasattr(r, "to_dict"):
        r = r.to_dict()
    method = r.get("method", "")
    probe, inf = r.get("probe") or {}, r.get("infinity") or {}
    what = f"{r['matches']} tracks in 3 views" if method == "probe" else f"{r['matches']} matches"
    s = (f"{label}: {r['features']}, {what}, {r['inliers']} inliers ({r['model']}), "
         f"{r['points']} points; theta {r['theta_deg']:.1f} deg; residual median {r['residual_median_px']:.2f} px; ")
    if method == "probe":
        std = probe.get("G_rel_std")
        s += ("route probe (G without K: the probe is a pure translation"
              + ("" if std is None else f", G uncertainty {100 * std:.2g} %") + ")")
    elif method == "infinity":
        s += (f"route infinity (G without K from {inf.get('far_inliers', '?')} of {inf.get('far_matches', '?')} far "
              f"matches, not planned; far rms {inf.get('far_rms_px', float('nan')):.2f} px)")
    else:
        # the calibrated route fits an essential matrix, a homography or a pure rotation: name the one used
        route = r.get("route", "essential")
        if route == "essential" and r.get("model") in ("essential", "homography", "rotation"):
            route = r["model"]
        s += f"f {r['focal_px']:.1f} px ({r['focal_source']}); route {route} ({method})"
    if method in ("probe", "infinity"):
        s += "; no K" if r.get("focal_px") is None else f"; K for the camera path: f {r['focal_px']:.1f} px ({r['focal_source']})"
    return s if output is None else s + f" -> {'stdout' if output == '-' else output}"
