"""Options shared by `estimate`, `plan` and `batch` for the image front end (owned by the estimation stage).

Only click and ``ibvsplan.options`` (standard library only) may be imported at module level (CLI start-up
time).  The defaults and the parsers are those of :class:`ibvsplan.options.EstimationOptions`; the callbacks
pass the parsed values on, and :func:`estimation_bundle` makes the bundle of a command's keywords:
camera, focal, principal_point, features, matches, roi, mask, points, homography_solution, undistorted_output,
ransac_px, motion, probe, infinity_roi, infinity_mask, strict (and max_pixels, ``cli._common.max_pixels_option``).
"""

from __future__ import annotations

import click

from ibvsplan.options import (DEFAULT_FEATURES, DEFAULT_POINTS, DEFAULT_RANSAC_PX, ESTIMATION_OPTION_NAMES,
                              HOMOGRAPHY_SOLUTIONS, MOTION_MODES, EstimationOptions)

from ._common import given_options, parse_with
from ._help import ESTIMATION, in_group


def estimation_options(f):
    """Decorator adding --camera, --focal, --principal-point, --features, --matches, --roi, --mask,
    --points, --homography-solution, --undistorted-output, --ransac-px, --motion, --probe, --infinity-roi,
    --infinity-mask, --strict."""
    opts = [
        click.option("--camera", type=click.Path(dir_okay=False), default=None, metavar="FILE",
                     help="Calibration: ROS camera_info YAML, OpenCV FileStorage YAML/XML (camera_matrix, "
                          "distortion_coefficients) or ViSP camera.xml / cam.json.  Default: a bag's CameraInfo, else "
                          "self-calibrate the focal length from the two views (coarse guess if that fails)."),
        click.option("--focal", type=click.FloatRange(min=0.0, min_open=True), default=None, metavar="PX",
                     help="Focal length in pixels (overrides the calibration's fx, fy)."),
        click.option("--principal-point", default=None, metavar="U,V",
                     callback=parse_with("ibvsplan.options:parse_principal_point"),
                     help="Principal point in pixels (OpenCV origin). [default: calibration, else the image centre]"),
        click.option("--features", default=DEFAULT_FEATURES, show_default=True, metavar="KIND",
                     callback=parse_with("ibvsplan.options:parse_features"),
                     help="auto (a target seen in both views: a chessboard of any size, AprilTag 36h11/25h9/16h5 or "
                          "ArUco markers, a ChArUco board; else sift) | sift | orb | chessboard:COLSxROWS (inner "
                          "corners, e.g. chessboard:9x6) | aruco:DICT (e.g. aruco:DICT_4X4_50) | apriltag:FAMILY "
                          "(e.g. apriltag:36h11) | charuco:COLSxROWS:DICT (squares).  With a calibration, a target's "
                          "motion comes from its geometry (route target)."),
        click.option("--matches", type=click.Path(dir_okay=False), default=None, metavar="FILE",
                     help="CSV of correspondences (header u0,v0,u1,v1[,u2,v2][,id]; raw pixels; u2,v2 = the probe "
                          "image, for --probe); skips detection."),
        click.option("--roi", multiple=True, metavar="X,Y,W,H", callback=parse_with("ibvsplan.options:parse_roi"),
                     help="Region of interest (pixels) for detection; once = both images, twice = initial then goal."),
        click.option("--mask", multiple=True, type=click.Path(dir_okay=False), metavar="FILE",
                     help="Mask image (non-zero = use) for detection; once = both images, twice = initial then goal."),
        click.option("--points", type=click.STRING, default=DEFAULT_POINTS, show_default=True, metavar="N|all",
                     callback=parse_with("ibvsplan.options:parse_points"),
                     help="Number of well-spread inlier points to plan for, or 'all'."),
        click.option("--homography-solution", default="auto", show_default=True, metavar="auto|1|2",
                     type=click.Choice(HOMOGRAPHY_SOLUTIONS),
                     help="Planar scenes: which of the two valid homography decompositions to use "
                          "(auto = 1 = the goal camera faces the plane most directly; see the report)."),
        click.option("--undistorted-output", is_flag=True, default=False,
                     help="With lens distortion: write plans in undistorted pixels instead of raw (re-distorted) pixels."),
        click.option("--ransac-px", type=click.FloatRange(min=0.0, min_open=True), default=None, metavar="PX",
                     help=f"RANSAC inlier threshold in pixels. [default: {DEFAULT_RANSAC_PX:g}; 3 for targets]"),
        click.option("--motion", default="auto", show_default=True, type=click.Choice(MOTION_MODES),
                     help="Which matches to plan for: all = one rigid motion for every match (camera moving in a "
                          "static world); moving = ignore matches that do not move (fixed camera, moving object); "
                          "auto = moving when a static background and one moving set are both found, refuse when "
                          "motions compete (use --roi).  With --probe: applies to the initial-goal pair of the "
                          "tracks; with points at infinity: all."),
        click.option("--probe", type=click.Path(dir_okay=False), default=None, metavar="PROBE",
                     help="Translation probe image: the initial camera translated without rotating (a pure "
                          "translation of the robot flange).  G, g and the depths then come from the three views "
                          "without any K (a --camera/--focal only undistorts and gives the camera path).  Images "
                          "only; for a bag use --probe-index / --probe-time."),
        click.option("--infinity-roi", default=None, metavar="X,Y,W,H",
                     callback=parse_with("ibvsplan.options:parse_infinity_roi"),
                     help="Region of the initial image (pixels) showing far structure (sky, a far wall): its "
                          "matches are points at infinity, their homography is G (no K needed); they are not "
                          "planned (no finite depth).  Warns when they show parallax."),
        click.option("--infinity-mask", type=click.Path(dir_okay=False), default=None, metavar="MASK.png",
                     help="Like --infinity-roi, as a mask of the initial image (non-zero = far)."),
        click.option("--strict", is_flag=True, default=False,
                     help="Refuse (exit 5) an estimate that carries any warning (a guessed focal, near-identical "
                          "views, an ambiguous board orientation, a focal the views contradict, ...) instead of "
                          "planning with it: for unattended runs where a doubtful plan is worse than none."),
    ]
    return in_group(ESTIMATION, *opts)(f)  # --help heading (cli/_help.py)


def estimation_bundle(ctx: click.Context, kwargs: dict) -> EstimationOptions:
    """The EstimationOptions of a command's keywords (its estimation options and ``max_pixels``), with the names
    of those the command line gave."""
    names = (*ESTIMATION_OPTION_NAMES, "max_pixels")
    return EstimationOptions(**{n: kwargs[n] for n in names}, given=given_options(ctx, names))


def input_files(kwargs: dict) -> tuple:
    """The files a command's estimation options name (an output must not replace one of them)."""
    return (kwargs.get("camera"), kwargs.get("matches"), *(kwargs.get("mask") or ()), kwargs.get("probe"),
            kwargs.get("infinity_mask"))
