"""``ibvsplan calibrate``: views of a target (images, folders, or a bag) -> ROS camera_info YAML for ``--camera``."""

from __future__ import annotations

from pathlib import Path

import click

from ibvsplan.options import AUTO_FEATURES, DEFAULT_MAX_VIEWS

from ._common import check_output_not_input, info, input_label, max_pixels_option, parse_with, run, warn
from ._help import INPUT, OUTPUT, GroupedCommand, option

TARGET = "Target options"


@click.command("calibrate", cls=GroupedCommand, help_groups={OUTPUT: ("output", "camera_name")})
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...", type=click.Path(allow_dash=False))
@click.option("--output", "-o", required=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="camera_info YAML to write ('-' = stdout); written atomically, nothing on error.")
@option("--camera-name", group=OUTPUT, default="camera", show_default=True, metavar="NAME",
        help="camera_name written in the file.")
@option("--features", group=TARGET, default=AUTO_FEATURES, show_default=True, metavar="TARGET",
        callback=parse_with("ibvsplan.estimation.intrinsics:check_calibration_target"),
        help="auto (a chessboard of any size, or a ChArUco board) | chessboard:COLSxROWS (inner corners) | "
             "charuco:COLSxROWS:DICT (squares, e.g. charuco:5x7:DICT_4X4_50).  Markers alone do not calibrate.")
@option("--square", group=TARGET, type=click.FloatRange(min=0.0, min_open=True), default=None, metavar="M",
        help="Square side in metres.  Optional: it scales the board's poses, not K or the distortion (the file is "
             "the same with or without it).")
@option("--rational", group=TARGET, is_flag=True, default=False,
        help="The 8-coefficient rational_polynomial model (wide-angle lenses) instead of plumb_bob (k1, k2).")
@option("--topic", group=INPUT, default=None, metavar="TOPIC",
        help="A bag's image topic. [default: its only image topic]")
@option("--max-views", group=INPUT, type=click.IntRange(min=4), default=DEFAULT_MAX_VIEWS, show_default=True, metavar="N",
        help="Frames taken from a bag, spread evenly over the topic.")
@max_pixels_option
def calibrate(inputs, output, camera_name, features, square, rational, topic, max_views, max_pixels):
    """Calibrate the camera from views of a target and write the camera file that --camera reads.

    INPUT: image files, folders of images (read in name order), or one bag
    (ROS1 .bag, ROS2 folder, .db3/.mcap) whose image topic holds the views.  The
    target is found in each view as --features auto does (a chessboard of any
    size, a ChArUco board), or named with --features.  OpenCV's calibration
    (plumb_bob: k1, k2; --rational: 8 coefficients) gives K and the distortion;
    the file is ROS camera_info YAML (camera_matrix, distortion_coefficients,
    projection_matrix).  The square size does not change K: --square is optional.

    Prints the views used, the RMS reprojection error and the focal (stderr).
    Refuses (exit 5, nothing written) with fewer than 4 usable views, an RMS
    above 1 px, or views that do not determine the focal (a board that barely
    tilts); the message lists the views dropped and why.  Exit 2: bad option;
    3: missing or unreadable input; 6: bag error.

    \b
    Example:
      ibvsplan calibrate calib_images/ -o camera.yaml
      ibvsplan calibrate view*.png --features chessboard:9x6 --square 0.025 -o camera.yaml
      ibvsplan calibrate run.bag --topic /camera/image_raw -o camera.yaml
      ibvsplan plan initial.png goal.png --camera camera.yaml -o plan.csv
    """
    label = input_label("calibrate", inputs)

    def work():
        from ibvsplan.errors import InputError
        from ibvsplan.estimation.intrinsics import calibrate_views
        from ibvsplan.io.camera_file import write_camera_info
        from ibvsplan.io.views import load_views

        parent = Path(output).parent
        if output != "-" and not (parent if str(parent) else Path(".")).is_dir():
            raise InputError(f"output directory {str(parent)!r} does not exist", where=output, hint="create it first")
        check_output_not_input(output, *inputs)
        views = load_views(list(inputs), topic, max_views, max_pixels)
        cal = calibrate_views(views, features, square, rational)
        for v in cal.dropped:
            warn(f"view {v.name} not used: {v.reason}", label)
        write_camera_info(output, cal.K, cal.dist, cal.image_size, cal.model, camera_name,
                          comment=f"ibvsplan calibrate: {len(cal.used)} of {len(cal.views)} views of {cal.target}, "
                                  f"RMS {cal.rms_px:.3f} px, {cal.model}")
        info(summary_line(cal, label, output))

    run(work, label)


def summary_line(cal, label: str, output: str) -> str:
    """``calibrate[...]: 8 of 8 views (chessboard:9x6), RMS 0.32 px, f 600.8 x 600.6 px (+- 0.2 %), ... -> out``."""
    K = cal.K
    pct = 100.0 * max(cal.focal_std_px[0] / K[0, 0], cal.focal_std_px[1] / K[1, 1])
    return (f"{label}: {len(cal.used)} of {len(cal.views)} views ({cal.target}), RMS {cal.rms_px:.2f} px, "
            f"f {K[0, 0]:.1f} x {K[1, 1]:.1f} px (+-{pct:.1f} %), principal point {K[0, 2]:.1f},{K[1, 2]:.1f}, "
            f"{cal.model} -> {'stdout' if output == '-' else output}")
