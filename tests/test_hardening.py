"""The bad-input and fault campaign (issue 11), kept as a test corpus.

Every case builds its inputs in its own folder (from the project's generators: ibvsplan.synthetic,
ibvsplan.synthetic_images, tests/_bagkit.py), runs one command and asserts:

* the documented exit code (README "Exit codes") and exactly one ``error: ...`` line naming the problem;
* no traceback, and no library noise on stderr: nothing but our own ``error:``/``warning:`` lines, and
  nothing at all written to file descriptor 2 by C libraries (libpng, libjpeg, OpenCV) -- ``capfd``;
* the folder unchanged: no output, no half-written or temporary file, the inputs untouched.

Cases run in-process (click's runner) unless the process boundary is the point (closed stdout, a full
device, ``ulimit -f``, ``python -m``, kill -9): those are at the end, as subprocesses.
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from _bagkit import DT, T0, gray_frames, truncate_copy, write_image_bag

# ---------------------------------------------------------------------------------------------
# inputs made once per module


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_bytes(w: int, h: int, *, depth: int = 8, color: int = 0, idat: bytes = b"") -> bytes:
    """A PNG with any IHDR (a decompression bomb's header claims a huge size over a tiny IDAT)."""
    ihdr = struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")


def jpeg_bomb(w: int, h: int) -> bytes:
    """SOI, a baseline SOF0 claiming w x h (one component), EOI."""
    sof = b"\x08" + struct.pack(">HH", h, w) + b"\x01\x01\x11\x00"
    return b"\xff\xd8" + b"\xff\xc0" + struct.pack(">H", len(sof) + 2) + sof + b"\xff\xd9"


BILLION_LAUGHS = "\n".join(
    [f"a0: &a0 [{', '.join(['lol'] * 9)}]"]
    + [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 10)]
) + "\n"


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    """Good inputs: a geometry file, two plans, an image pair, a bag, a camera file (read-only use)."""
    import cv2

    from ibvsplan.core.planner import plan
    from ibvsplan.io.geometry_file import geometry_to_dict, save_geometry
    from ibvsplan.io.plan_file import write_plan
    from ibvsplan.io.yamlio import dump_yaml
    from ibvsplan.synthetic import paper_replica
    from ibvsplan.synthetic_images import render_pair

    d = tmp_path_factory.mktemp("kit")
    geom = paper_replica().geometry(zeta=1.0)
    save_geometry(geom, d / "g.yaml")
    p = plan(geom, samples=11)
    write_plan(p, d / "plan.yaml")
    write_plan(p, d / "plan.csv")
    pair = render_pair("two_plane", "general", size=(320, 240))
    cv2.imwrite(str(d / "a.png"), pair.img0)
    cv2.imwrite(str(d / "b.png"), pair.img1)
    cv2.imwrite(str(d / "small.png"), pair.img1[:120, :160])
    write_image_bag(d / "run.bag", [pair.img0, pair.img1], camera_info=False)
    (d / "cam.yaml").write_text(dump_yaml({"camera_matrix": {"rows": 3, "cols": 3, "data": pair.K.ravel()},
                                           "image_width": 320, "image_height": 240}))
    return {"dir": d, "geom": geom, "geom_dict": geometry_to_dict(geom), "pair": pair}


def _geometry_yaml(kit, **change) -> str:
    from ibvsplan.io.yamlio import dump_yaml

    d = dict(kit["geom_dict"])
    d.update(change)
    return dump_yaml(d)


def _copy(kit, case_dir: Path, *names: str) -> None:
    for n in names:
        (case_dir / n).write_bytes((kit["dir"] / n).read_bytes())


def _bag_with(case_dir: Path, name: str, write) -> Path:  # noqa: ANN001
    from ibvsplan.io.bag_writer import BagWriter

    p = case_dir / name
    with BagWriter(p) as w:
        write(w)
    return p


def _raw_image_msg_bomb(w) -> None:  # noqa: ANN001
    """Two sensor_msgs/Image messages whose header says 20000 x 20000 over 64 bytes of data."""
    for i in range(2):
        msg = w.ts.types["sensor_msgs/msg/Image"](
            header=w.header("/cam/image_raw", T0 + i * DT), height=20000, width=20000, encoding="mono8",
            is_bigendian=0, step=20000, data=np.zeros(64, np.uint8))
        w.write_msg("/cam/image_raw", T0 + i * DT, msg)


def _compressed_bomb(w) -> None:  # noqa: ANN001
    for i in range(2):
        w.compressed("/cam/image_raw/compressed", T0 + i * DT, png_bytes(20000, 20000), "png")


# ---------------------------------------------------------------------------------------------
# the in-process cases: (id, setup(kit, case_dir) -> args, exit code, text expected in the error line)

OUT = "out.csv"


def _plan(*extra: str):
    return lambda kit, d: (_copy(kit, d, "g.yaml"), ["plan", "--geometry", "g.yaml", *extra, "-o", OUT])[1]


def _geom(text: "str | bytes", *extra: str):
    def setup(kit, d):  # noqa: ANN001, ANN202
        (d / "geom.yaml").write_bytes(text.encode() if isinstance(text, str) else text)
        return ["plan", "--geometry", "geom.yaml", *extra, "-o", OUT]

    return setup


def _geom_kit(**change):
    return lambda kit, d: _geom(_geometry_yaml(kit, **change))(kit, d)


def _images(data0: "bytes | None", data1: "bytes | None" = None, *extra: str, cmd: str = "plan"):
    def setup(kit, d):  # noqa: ANN001, ANN202
        _copy(kit, d, "a.png", "b.png")
        if data0 is not None:
            (d / "a.png").write_bytes(data0)
        if data1 is not None:
            (d / "b.png").write_bytes(data1)
        out = OUT if cmd == "plan" else "geometry.yaml"
        return [cmd, "a.png", "b.png", *extra, "-o", out]

    return setup


def _est(*extra: str, files: dict | None = None, cmd: str = "estimate", extra_after: tuple = ()):
    def setup(kit, d):  # noqa: ANN001, ANN202
        _copy(kit, d, "a.png", "b.png", "cam.yaml")
        for name, data in (files or {}).items():
            (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())
        return [cmd, "a.png", "b.png", *extra, "-o", "geometry.yaml" if cmd == "estimate" else OUT, *extra_after]

    return setup


def _bag(make, *extra: str):  # noqa: ANN001
    def setup(kit, d):  # noqa: ANN001, ANN202
        p = make(kit, d)
        return ["plan", p.name, *extra, "-o", OUT]

    return setup


def _good_bag(kit, d):  # noqa: ANN001, ANN202
    _copy(kit, d, "run.bag")
    return d / "run.bag"


def _zeroed_mcap(kit, d):  # noqa: ANN001, ANN202
    src = write_image_bag(d / "src_mcap", gray_frames(4, size=(64, 48)), kind="mcap")
    f = next(src.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    n = len(data)
    data[n // 3 : 2 * n // 3] = bytes(2 * n // 3 - n // 3)
    import shutil

    shutil.rmtree(src)
    (d / "zeroed.mcap").write_bytes(bytes(data))
    return d / "zeroed.mcap"


def _truncated_bag(kit, d):  # noqa: ANN001, ANN202
    _copy(kit, d, "run.bag")
    p = truncate_copy(d / "run.bag", d / "cut", 0.6)
    (d / "run.bag").unlink()
    return p


def _render(plan_name: str, text: "str | bytes | None" = None, *extra: str):
    def setup(kit, d):  # noqa: ANN001, ANN202
        if text is None:
            _copy(kit, d, plan_name)
        else:
            (d / plan_name).write_bytes(text.encode() if isinstance(text, str) else text)
        return ["render", plan_name, *extra, "-o", "fig.png"]

    return setup


def _batch(make, *extra: str):  # noqa: ANN001
    def setup(kit, d):  # noqa: ANN001, ANN202
        args = make(kit, d)
        return ["batch", *args, *extra]

    return setup


CASES = [
    # --- usage errors (2): option values, command lines that cannot work
    ("samples_1", _plan("--samples", "1"), 2, "--samples"),
    ("samples_10M_memory", _plan("--samples", "10000000"), 2, "GB of memory"),
    ("duration_nan", _plan("--duration", "nan"), 2, "not a finite number"),
    ("duration_inf", _plan("--duration", "inf"), 2, "not a finite number"),
    ("duration_negative", _plan("--duration", "-1"), 2, "--duration"),
    ("margin_empty", _plan("--margin", ""), 2, "the value is empty"),
    ("margin_negative", _plan("--margin", "-5"), 2, "--margin"),
    ("margin_two_values", _plan("--margin", "1,2"), 2, "--margin"),
    ("margin_nan", _plan("--margin", "nan"), 2, "--margin"),
    ("algorithm_unknown", _plan("--algorithm", "zzz"), 2, "--algorithm"),
    ("select_point_range", _plan("--algorithm", "b", "--select-point", "99"), 4, "select point 99"),
    ("max_pixels_zero", _plan("--max-pixels", "0"), 2, "--max-pixels"),
    ("output_is_the_geometry", lambda kit, d: (_copy(kit, d, "g.yaml"), ["plan", "--geometry", "g.yaml", "-o", "g.yaml"])[1],
     2, "also an input"),
    ("one_image_only", lambda kit, d: (_copy(kit, d, "a.png"), ["plan", "a.png", "-o", OUT])[1], 2, "give two images"),
    ("three_images", lambda kit, d: (_copy(kit, d, "a.png", "b.png"), ["plan", "a.png", "b.png", "a.png", "-o", OUT])[1],
     2, "3 inputs"),
    ("no_inputs", lambda kit, d: ["plan", "-o", OUT], 2, "give --geometry FILE"),
    ("bag_and_image", lambda kit, d: (_copy(kit, d, "run.bag", "a.png"), ["plan", "run.bag", "a.png", "-o", OUT])[1],
     2, "run.bag is a bag; give two images or one bag"),
    ("image_and_bag", lambda kit, d: (_copy(kit, d, "run.bag", "a.png"), ["estimate", "a.png", "run.bag", "-o", "g.yaml"])[1],
     2, "run.bag is a bag; give two images or one bag"),
    ("two_bags", lambda kit, d: (_copy(kit, d, "run.bag"), ["plan", "run.bag", "run.bag", "-o", OUT])[1],
     2, "both inputs are bags; give two images or one bag"),
    ("geometry_with_estimation_option", _plan("--undistorted-output"), 2,
     "--undistorted-output: estimation or bag option(s), for INPUTS"),
    ("geometry_with_options", _plan("--camera", "cam.yaml", "--points", "all", "--topic", "/cam"), 2,
     "--camera, --points, --topic: estimation or bag option(s)"),
    # --- calibrate (issue 16): no target, an empty folder, a marker target, not an image
    ("calibrate_no_target", lambda kit, d: (_copy(kit, d, "a.png", "b.png"), ["calibrate", "a.png", "b.png", "-o", "cam.yaml"])[1],
     5, "no chessboard or ChArUco board found"),
    ("calibrate_empty_folder", lambda kit, d: ((d / "views").mkdir(), ["calibrate", "views", "-o", "cam.yaml"])[1], 3,
     "holds no image files"),
    ("calibrate_marker_target", lambda kit, d: (_copy(kit, d, "a.png"), ["calibrate", "a.png", "--features", "aruco:DICT_4X4_50",
                                                                          "-o", "cam.yaml"])[1], 2, "markers alone"),
    ("calibrate_not_an_image", lambda kit, d: ((d / "v.png").write_text("not an image"), ["calibrate", "v.png", "-o", "cam.yaml"])[1],
     3, "not a readable image"),
    ("calibrate_features_empty", lambda kit, d: (_copy(kit, d, "a.png"), ["calibrate", "a.png", "--features", "", "-o",
                                                                           "cam.yaml"])[1], 2, "--features': the value is empty"),
    ("calibrate_camera_name_empty", lambda kit, d: (_copy(kit, d, "a.png"), ["calibrate", "a.png", "--camera-name", "",
                                                                              "-o", "cam.yaml"])[1], 2, "the value is empty"),
    ("geometry_and_inputs", lambda kit, d: (_copy(kit, d, "g.yaml", "a.png", "b.png"),
                                            ["plan", "a.png", "b.png", "--geometry", "g.yaml", "-o", OUT])[1], 2, "not both"),
    ("focal_nan", _est("--focal", "nan"), 2, "not a finite number"),
    ("focal_inf", _est("--focal", "inf"), 2, "not a finite number"),
    ("focal_zero", _est("--focal", "0"), 2, "--focal"),
    ("ransac_nan", _est("--ransac-px", "nan"), 2, "not a finite number"),
    ("features_unknown", _est("--features", "surf"), 2, "unknown feature detector"),
    ("roi_malformed", _est("--roi", "1,2,3"), 2, "bad ROI"),
    ("points_too_few", _est("--points", "2"), 2, "too few"),
    ("roi_nan", _est("--roi", "nan,0,10,10"), 2, "bad ROI"),
    # an empty value is a usage error: never dropped as "not given", never a path (the current folder)
    ("infinity_roi_empty", _est("--infinity-roi", ""), 2, "--infinity-roi': the value is empty"),
    ("roi_empty", _est("--roi", "0,0,10,10", "--roi", " "), 2, "--roi': the value is empty"),
    ("principal_point_empty", _est("--principal-point", ""), 2, "--principal-point': the value is empty"),
    ("camera_empty", _est("--camera", ""), 2, "--camera': the value is empty"),
    ("probe_empty", _est("--probe", ""), 2, "--probe': the value is empty"),
    ("camera_path_empty", _plan("--camera-path", ""), 2, "--camera-path': the value is empty"),
    ("topic_empty", _bag(_good_bag, "--topic", ""), 2, "--topic': the value is empty"),
    ("batch_out_dir_empty", _batch(lambda kit, d: (_copy(kit, d, "run.bag"), ["run.bag", "-o", ""])[1]), 2,
     "the value is empty"),
    # --- the calibration-free routes (issue 9): probe and points-at-infinity options
    ("probe_with_a_bag", _bag(_good_bag, "--probe", "a.png"), 2, "the input is a bag"),
    ("probe_index_with_images", _est("--probe-index", "1"), 2, "the inputs are images"),
    ("probe_and_infinity", _est("--probe", "a.png", "--infinity-roi", "0,0,10,10"), 2, "two routes to G"),
    ("infinity_roi_and_mask", _est("--infinity-roi", "0,0,10,10", "--infinity-mask", "a.png"), 2, "both --infinity-roi"),
    ("infinity_roi_malformed", _est("--infinity-roi", "1,2,3"), 2, "bad --infinity-roi"),
    ("infinity_roi_nan", _est("--infinity-roi", "nan,0,10,10"), 2, "bad --infinity-roi"),
    ("infinity_motion_moving", _est("--infinity-roi", "0,0,10,10", "--motion", "moving"), 2, "--motion moving"),
    ("probe_homography_solution", _est("--probe", "a.png", "--homography-solution", "2"), 2, "--homography-solution"),
    ("probe_time_nan", _bag(_good_bag, "--probe-time", "nan"), 2, "not a finite number"),
    ("batch_probe_image", _batch(lambda kit, d: (_copy(kit, d, "run.bag"), ["run.bag", "-o", "o", "--probe", "a.png"])[1]),
     2, "--probe-index I or --probe-time S"),
    ("estimate_output_is_camera", lambda kit, d: (_copy(kit, d, "a.png", "b.png", "cam.yaml"),
                                                  ["estimate", "a.png", "b.png", "--camera", "cam.yaml", "-o", "cam.yaml"])[1],
     2, "also an input"),
    ("initial_time_nan", _bag(_good_bag, "--initial-time", "nan"), 2, "not a finite number"),
    ("frames_malformed", _bag(_good_bag, "--frames", "1-2"), 2, "--frames"),
    ("render_size_malformed", _render("plan.csv", None, "--size", "640by480"), 2, "--size"),
    ("render_zeta_nan", _render("plan.yaml", None, "--zeta", "nan"), 2, "not a finite number"),
    ("batch_shard_range", _batch(lambda kit, d: (_copy(kit, d, "run.bag"), ["run.bag", "-o", "o", "--shard", "3/2"])[1]),
     2, "out of range"),
    ("simulate_gain_nan", lambda kit, d: ["simulate", "--gain", "nan", "--out", "sim"], 2, "not a finite number"),
    # --- input errors (3): files missing, unreadable, malformed, too big, bombs
    ("geometry_missing", lambda kit, d: ["plan", "--geometry", "nope.yaml", "-o", OUT], 3, "geometry file not found"),
    ("geometry_is_a_directory", lambda kit, d: ((d / "gdir.yaml").mkdir(), ["plan", "--geometry", "gdir.yaml", "-o", OUT])[1],
     3, "is a directory"),
    ("geometry_billion_laughs", _geom(BILLION_LAUGHS), 3, "aliases"),
    ("geometry_aliases_over_the_bound", lambda kit, d: _geom(_geometry_yaml(kit) + "x: &x [" + ", ".join(["1"] * 1000) + "]\n"
                                                             + "y: [" + ", ".join(["*x"] * 1200) + "]\n")(kit, d),
     3, "aliases that expand to more than 1,000,000 nodes"),
    ("geometry_recursive_alias", lambda kit, d: _geom(_geometry_yaml(kit) + "x: &x [1, *x]\n")(kit, d), 3, "recursive YAML alias"),
    ("geometry_nested_10000", _geom("p0: " + "[" * 10000 + "]" * 10000 + "\n"), 3, "not valid YAML"),
    ("geometry_binary_garbage", _geom(bytes(range(256)) * 4), 3, "not UTF-8"),
    ("geometry_empty", _geom(""), 3, "must be a YAML mapping"),
    ("geometry_a_list", _geom("- 1\n- 2\n"), 3, "must be a YAML mapping"),
    ("geometry_tab_garbage", _geom("p0: [1, 2\n\t: ]]\n"), 3, "not valid YAML"),
    ("geometry_lacks_keys", _geom("p0: [[1, 2]]\n"), 3, "lacks key"),
    ("output_suffix", lambda kit, d: (_copy(kit, d, "g.yaml"), ["plan", "--geometry", "g.yaml", "-o", "plan.txt"])[1],
     3, "unknown plan format"),
    ("output_dir_missing", lambda kit, d: (_copy(kit, d, "g.yaml"), ["plan", "--geometry", "g.yaml", "-o", "no/such/x.csv"])[1],
     3, "does not exist"),
    ("output_is_a_directory", lambda kit, d: (_copy(kit, d, "g.yaml"), (d / "o.csv").mkdir(),
                                              ["plan", "--geometry", "g.yaml", "-o", "o.csv"])[2], 3, "is a directory"),
    ("image_missing", lambda kit, d: (_copy(kit, d, "a.png"), ["plan", "a.png", "nope.png", "-o", OUT])[1], 3, "not found"),
    ("image_garbage", _images(b"this is not an image at all" * 10), 3, "not a readable image"),
    ("image_empty_file", _images(b""), 3, "not a readable image"),
    ("png_signature_only", _images(b"\x89PNG\r\n\x1a\n"), 3, "(IHDR chunk shall be first"),
    ("png_zero_width", _images(png_bytes(0, 10)), 3, "Invalid IHDR"),
    ("png_bad_bit_depth", _images(png_bytes(10, 10, depth=7)), 3, "Invalid IHDR"),
    ("png_no_image_data", _images(png_bytes(10, 10)), 3, "Not enough image data"),
    ("png_truncated", lambda kit, d: _images((kit["dir"] / "a.png").read_bytes()[:3000])(kit, d), 3, "a.png"),
    ("png_bomb_20000x20000", _images(png_bytes(20000, 20000, idat=zlib.compress(b"\0" * 20001 * 50))), 3, "400.0 megapixels"),
    ("png_bomb_goal_image", _images(None, png_bytes(12000, 9000)), 3, "goal image is 12000x9000"),
    ("png_over_max_pixels_option", _images(None, None, "--max-pixels", "1000"), 3, "limit of 0.001 megapixels"),
    ("jpeg_bomb_30000x30000", _images(jpeg_bomb(30000, 30000)), 3, "900.0 megapixels"),
    ("estimate_png_bomb", _images(png_bytes(2**31 - 1, 2), cmd="estimate"), 3, "megapixels"),
    ("mask_bomb", _est("--mask", "m.png", files={"m.png": png_bytes(20000, 20000)}), 3, "mask image is 20000x20000"),
    ("camera_missing", _est("--camera", "nope.yaml"), 3, "camera file not found"),
    ("camera_garbage_xml", _est("--camera", "c.xml", files={"c.xml": "<opencv_storage><camera_matrix>\x01\x02 ]]>"}), 3,
     "camera"),
    ("camera_garbage_filestorage", _est("--camera", "c.yaml", files={"c.yaml": "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: [[["}),
     3, "camera"),
    ("camera_yaml_alias_bomb", _est("--camera", "c.yaml", files={"c.yaml": BILLION_LAUGHS}), 3, "aliases"),
    ("camera_no_matrix", _est("--camera", "c.yaml", files={"c.yaml": "foo: 1\n"}), 3, "no camera_matrix"),
    ("camera_is_a_directory", lambda kit, d: ((d / "cdir").mkdir(), _est("--camera", "cdir")(kit, d))[1], 3,
     "is a directory"),
    ("matches_missing", _est("--matches", "nope.csv"), 3, "matches file not found"),
    ("matches_malformed", _est("--matches", "m.csv", files={"m.csv": "u0,v0,u1,v1\n1,2,x,4\n"}), 3, "is not 4 numbers"),
    ("probe_missing", _est("--probe", "nope.png"), 3, "probe image not found"),
    ("probe_other_size", lambda kit, d: (_est("--probe", "p.png")(kit, d), (d / "p.png").write_bytes((kit["dir"] / "small.png").read_bytes()))[0],
     3, "the probe image is 160x120, the initial image 320x240"),
    ("probe_bomb", _est("--probe", "p.png", files={"p.png": png_bytes(20000, 20000)}), 3, "probe image is 20000x20000"),
    ("probe_matches_without_u2v2", _est("--probe", "a.png", "--matches", "m.csv", files={"m.csv": "u0,v0,u1,v1\n1,2,3,4\n"}),
     3, "no u2,v2 columns"),
    ("probe_matches_outside", _est("--probe", "a.png", "--matches", "m.csv",
                                   files={"m.csv": "u0,v0,u1,v1,u2,v2\n1,2,3,4,900,4\n"}), 3, "outside the probe image"),
    ("infinity_mask_missing", _est("--infinity-mask", "nope.png"), 3, "infinity mask not found"),
    ("infinity_mask_bomb", _est("--infinity-mask", "m.png", files={"m.png": png_bytes(20000, 20000)}), 3,
     "infinity mask is 20000x20000"),
    ("infinity_roi_outside", _est("--infinity-roi", "900,0,10,10"), 3, "does not overlap"),
    ("camera_path_without_K", _est("--probe", "a.png", cmd="plan", extra_after=("--camera-path", "c.tum")), 3,
     "needs the camera intrinsics K"),
    ("render_plan_missing", lambda kit, d: ["render", "nope.yaml", "-o", "fig.png"], 3, "plan file not found"),
    ("render_plan_garbage", _render("p.yaml", "format: ibvsplan-plan\ntau: [0, 1\n"), 3, "not valid YAML"),
    ("render_plan_alias_bomb", _render("p.yaml", "format: ibvsplan-plan\n" + BILLION_LAUGHS), 3, "aliases"),
    ("render_csv_malformed", _render("p.csv", "tau,point,u,v,Z\n0,0,x,1,1\n"), 3, "malformed CSV plan"),
    ("render_image_bomb", lambda kit, d: (_copy(kit, d, "plan.yaml"), (d / "bg.png").write_bytes(png_bytes(20000, 20000)),
                                          ["render", "plan.yaml", "--image", "bg.png", "-o", "fig.png"])[2], 3, "megapixels"),
    ("batch_out_dir_is_a_file", _batch(lambda kit, d: (_copy(kit, d, "run.bag"), (d / "o").write_text("x"), ["run.bag", "-o", "o"])[2]),
     3, "output directory"),
    ("batch_summary_is_a_directory", _batch(lambda kit, d: (_copy(kit, d, "run.bag"), (d / "o" / "summary.csv").mkdir(parents=True),
                                                            ["run.bag", "-o", "o"])[2]), 3, "summary path is a folder"),
    # --- geometry errors (4)
    ("geometry_negative_depth", lambda kit, d: _geom_kit(Z0=[-1.0] + list(kit["geom_dict"]["Z0"])[1:])(kit, d), 4, "depth(s) <= 0"),
    ("geometry_nan", _geom("p0: [[.nan, 1]]\np1: [[1, 1]]\nZ0: [1]\nZ1: [1]\nG: [[1,0,0],[0,1,0],[0,0,1]]\n"
                            "g: [0, 0, 0]\nimage_size: [640, 480]\n"), 4, "NaN or inf"),
    ("geometry_G_zero", _geom_kit(G=[[0, 0, 0], [0, 0, 0], [0, 0, 0]]), 4, "G is singular"),
    ("geometry_G_shape", _geom_kit(G=[[1, 0], [0, 1]]), 4, "G has shape 2x2"),
    ("geometry_Z_count", lambda kit, d: _geom_kit(Z1=list(kit["geom_dict"]["Z1"])[:-1])(kit, d), 4, "Z1 has shape"),
    ("geometry_point_outside", lambda kit, d: _geom_kit(image_size=[200, 200])(kit, d), 4, "outside the field of view"),
    ("geometry_fractional_size", _geom_kit(image_size=[640.5, 480]), 4, "must be two integers"),
    ("geometry_fov_keys", _geom_kit(fov={"u_min": 0, "u_max": 10}), 4, "fov must be a mapping"),
    # the typed lens fields (Geometry.pixels / output_pixels / camera) are checked on loading
    ("geometry_pixels_value", _geom_kit(pixels="distorted"), 4, "pixels is 'distorted', expected one of raw, undistorted"),
    ("geometry_camera_not_a_mapping", _geom_kit(pixels="raw", camera=[1, 2, 3]), 4, "camera must be a mapping"),
    ("geometry_camera_K_differs", _geom_kit(pixels="raw", camera={"K": [[500, 0, 320], [0, 500, 240], [0, 0, 1]]}), 4,
     "K and camera.K differ"),
    ("geometry_camera_focal_negative", _geom_kit(K=None, pixels="raw", camera={"K": [[-5, 0, 1], [0, 5, 1], [0, 0, 1]]}), 4,
     "non-positive focal length"),
    ("geometry_undistorted_without_camera", _geom_kit(pixels="undistorted"), 4, "the camera (K, dist, image_size) is missing"),
    ("simulate_geometry_alias_bomb", lambda kit, d: ((d / "b.yaml").write_text(BILLION_LAUGHS),
                                                     ["simulate", "--geometry", "b.yaml", "--out", "sim"])[1], 3, "aliases"),
    ("estimate_one_text_file", lambda kit, d: ((d / "notes.txt").write_text("x"),
                                               ["estimate", "notes.txt", "-o", "g.yaml"])[1], 2, "not a bag"),
    # --- bag errors (6)
    ("bag_truncated", _bag(_truncated_bag), 6, "corrupt or truncated"),
    ("bag_zeroed_middle_mcap", _bag(_zeroed_mcap), 6, "corrupt or truncated"),
    ("bag_empty_file", _bag(lambda kit, d: ((d / "e.bag").touch(), d / "e.bag")[1]), 6, "bag file is empty"),
    ("bag_goal_index", _bag(_good_bag, "--goal-index", "99"), 6, "out of range"),
    ("bag_topic_typo", _bag(_good_bag, "--topic", "/cam/imag_raw"), 6, "not found in the bag"),
    ("bag_one_frame", _bag(lambda kit, d: write_image_bag(d / "one.bag", gray_frames(1))), 6, "one frame only"),
    ("bag_raw_image_bomb", _bag(lambda kit, d: _bag_with(d, "bomb.bag", _raw_image_msg_bomb)), 6,
     "image message is 20000x20000"),
    ("bag_compressed_bomb", _bag(lambda kit, d: _bag_with(d, "cbomb.bag", _compressed_bomb)), 6,
     "CompressedImage is 20000x20000"),
    ("bag_same_frame_twice", _bag(_good_bag, "--initial-index", "1", "--goal-index", "-1"), 6, "the same frame"),
    ("bag_probe_is_the_goal", _bag(_good_bag, "--probe-index", "1"), 6, "the probe is the same frame as the goal"),
    ("bag_probe_index_range", _bag(_good_bag, "--probe-index", "5"), 6, "probe index 5 is out of range"),
    ("bag_frame_range_empty", _bag(_good_bag, "--frames", "1:1"), 6, "selects 0"),
    ("bag_goal_time_far", _bag(_good_bag, "--goal-time", "999"), 6, "outside the topic"),
    ("bag_folder_without_bag", _bag(lambda kit, d: ((d / "notabag").mkdir(), d / "notabag")[1]), 6, "not a ROS2 bag"),
    # --- info (one input: its own code)
    ("info_missing", lambda kit, d: ["info", "nothere.bag"], 3, "input not found"),
    ("info_not_a_bag_image_or_camera", lambda kit, d: ((d / "notes.txt").write_text("x"), ["info", "notes.txt"])[1], 3,
     "not a bag, an image or a camera file"),
    ("info_truncated_bag", lambda kit, d: ["info", _truncated_bag(kit, d).name], 6, "corrupt or truncated"),
    ("info_output_folder_missing", lambda kit, d: (_copy(kit, d, "run.bag"), ["info", "run.bag", "-o", "no/x.yaml"])[1], 3,
     "does not exist"),
]


# issue 20: outputs of render --animate, simulate --out (before the work)
CASES += [
    ("render_animation_is_the_picture", _render("plan.yaml", None, "--animate", "fig.png"), 3,
     "--animate names the same file as the picture"),
    ("render_animation_is_the_plan", _render("plan.yaml", None, "--animate", "plan.yaml"), 3, "unknown animation format"),
    ("render_animation_too_many_frames", _render("plan.yaml", None, "--animate", "a.mp4", "--seconds", "100000",
                                                 "--fps", "120"), 2, "12,000,121 frames"),
    ("render_gif_too_big_for_memory", _render("plan.yaml", None, "--animate", "a.gif", "--seconds", "600"), 2,
     "GiB of memory"),
    ("simulate_out_is_a_file", lambda kit, d: ((d / "sim").write_text("x"), ["simulate", "--out", "sim"])[1], 3,
     "--out names a file, not a folder"),
    ("simulate_out_under_a_file", lambda kit, d: ((d / "f").write_text("x"), ["simulate", "--out", "f/sim"])[1], 3,
     "cannot create the output folder"),
]


# issue 20: a command that fails changes none of its outputs (an earlier out.csv stays as it was)
def _old_output(*extra: str, setup=None):  # noqa: ANN001, ANN202
    def make(kit, d):  # noqa: ANN001, ANN202
        _copy(kit, d, "g.yaml")
        (d / OUT).write_text("the earlier plan\n")
        if setup is not None:
            setup(d)
        return ["plan", "--geometry", "g.yaml", *extra, "-o", OUT]

    return make


CASES += [
    ("camera_path_full_disk_keeps_the_plan", _old_output("--camera-path", "/dev/full"), 3, "No space left on device"),
    ("camera_path_is_a_folder_keeps_the_plan", _old_output("--camera-path", "cdir", setup=lambda d: (d / "cdir").mkdir()),
     3, "--camera-path: output path is a directory [cdir]"),
    ("camera_path_folder_missing_keeps_the_plan", _old_output("--camera-path", "no/cam.tum"), 3,
     "--camera-path: output directory 'no' does not exist"),
]



# issue 20: --write-bag never deletes or replaces what the user did not name as an output to replace
def _user_folder(d: Path) -> None:
    (d / "mydata" / "sub").mkdir(parents=True)
    (d / "mydata" / "notes.txt").write_text("my notes")
    (d / "mydata" / "sub" / "a.txt").write_text("a")


def _our_bag_with_a_user_file(kit, d: Path) -> None:  # noqa: ANN001
    from ibvsplan.io.bag_writer import write_plan_bag
    from ibvsplan.io.plan_file import read_plan

    write_plan_bag(read_plan(kit["dir"] / "plan.yaml"), d / "planbag")
    (d / "planbag" / "extra.txt").write_text("mine")


def _bag_target(*extra: str, setup=None, bag: str = "mydata"):  # noqa: ANN001, ANN202
    def make(kit, d):  # noqa: ANN001, ANN202
        _copy(kit, d, "g.yaml")
        if setup is not None:
            setup(kit, d)
        return ["plan", "--geometry", "g.yaml", "--write-bag", bag, *extra, "-o", OUT]

    return make


CASES += [
    ("write_bag_user_folder", _bag_target(setup=lambda kit, d: _user_folder(d)), 3,
     "--write-bag: the bag exists already (a new bag is written) [mydata]; give --force"),
    ("write_bag_user_folder_force", _bag_target("--force", setup=lambda kit, d: _user_folder(d)), 3,
     "not replaced, not a bag that ibvsplan wrote (a folder without metadata.yaml) [mydata]"),
    ("write_bag_recorded_ros2_folder", _bag_target(setup=lambda kit, d: write_image_bag(d / "rec", gray_frames(2), kind="sqlite3"),
                                                   bag="rec"), 3, "the bag exists already"),
    ("write_bag_recorded_ros2_folder_force", _bag_target("--force", bag="rec", setup=lambda kit, d: write_image_bag(
        d / "rec", gray_frames(2), kind="sqlite3")), 3, "(it has no ibvsplan_msgs/msg/ImagePointPlan topic) [rec]"),
    ("write_bag_recorded_ros1_file", _bag_target(setup=lambda kit, d: _copy(kit, d, "run.bag"), bag="run.bag"), 3,
     "the bag exists already"),
    ("write_bag_recorded_ros1_file_force", _bag_target("--force", setup=lambda kit, d: _copy(kit, d, "run.bag"),
                                                       bag="run.bag"), 3, "(it has no ibvsplan_msgs/msg/ImagePointPlan topic)"),
    ("write_bag_our_folder_with_a_user_file_force", _bag_target("--force", setup=_our_bag_with_a_user_file, bag="planbag"),
     3, "(it holds other files: extra.txt) [planbag]"),
    ("write_bag_current_folder", _bag_target(bag="."), 3, "--write-bag: output names an existing folder ('.')"),
    ("write_bag_current_folder_force", _bag_target("--force", bag="."), 3, "--write-bag: output names an existing folder"),
    ("write_bag_parent_folder_force", _bag_target("--force", setup=lambda kit, d: (d / "sub").mkdir(), bag="sub/.."), 3,
     "--write-bag: output names an existing folder ('sub/..')"),
]


# issue 20: -o is needed only when no other output is named
CASES += [
    ("no_output_named", lambda kit, d: (_copy(kit, d, "g.yaml"), ["plan", "--geometry", "g.yaml", "--duration", "5"])[1], 2,
     "no output named: give -o FILE (the plan), --camera-path FILE or --write-bag BAG"),
]



# cases that succeed (exit 0) and must not print any library noise either
OK_CASES = [
    ("G_times_1e-6", lambda kit, d: _geom_kit(G=(np.asarray(kit["geom_dict"]["G"]) * 1e-6).tolist())(kit, d)),
    ("G_times_1e150", lambda kit, d: _geom_kit(G=(np.asarray(kit["geom_dict"]["G"]) * 1e150).tolist())(kit, d)),
    ("G_times_-3", lambda kit, d: _geom_kit(G=(np.asarray(kit["geom_dict"]["G"]) * -3).tolist())(kit, d)),
    ("stdout_csv", lambda kit, d: (_copy(kit, d, "g.yaml"), ["plan", "--geometry", "g.yaml", "-o", "-"])[1]),
    ("render_csv_without_size", _render("plan.csv")),
    # issue 20: files written by PyYAML's own yaml.safe_dump from shared lists carry aliases (&id001 / *id001)
    ("geometry_safe_dump_aliases", lambda kit, d: _geom(_safe_dump_shared(kit["geom_dict"], "image_size"))(kit, d)),
    ("plan_safe_dump_aliases", lambda kit, d: _render("p.yaml", _safe_dump_shared(_plan_dict(kit), "fov"))(kit, d)),
]


def _safe_dump_shared(d: dict, key: str) -> str:
    """``yaml.safe_dump`` of ``d`` with ``d[key]`` also under another key (the same list object): an alias."""
    import yaml

    from ibvsplan.io.yamlio import to_plain

    plain = to_plain(d)
    plain[f"{key}_again"] = plain[key]
    text = yaml.safe_dump(plain, sort_keys=False)
    assert "&id001" in text and "*id001" in text
    return text


def _plan_dict(kit) -> dict:  # noqa: ANN001
    import yaml

    return yaml.safe_load((kit["dir"] / "plan.yaml").read_text())


def snapshot(d: Path) -> dict:
    """Every file and folder under ``d`` with its size, mtime and content hash (hidden temp files included)."""
    snap = {}
    for p in sorted(d.rglob("*")):
        st = p.lstat()
        h = hashlib.sha1(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        snap[str(p.relative_to(d))] = (st.st_size if p.is_file() else 0, st.st_mtime_ns, h)
    return snap


def invoke(args: list[str], cwd: Path):
    from ibvsplan.cli.main import cli

    old = os.getcwd()
    os.chdir(cwd)
    try:
        return CliRunner().invoke(cli, args, catch_exceptions=False)
    finally:
        os.chdir(old)


#: our stderr lines: error/warning lines, batch progress, and summary lines that name their input
#: (``plan[geom.yaml]: ...``, issue 12)
OUR_LINE = re.compile(r"^(error: |warning: |failed: |(plan|estimate|render|batch|simulate|demo|calibrate)(\[[^\]]*\])?: )")


def assert_clean_stderr(stderr: str, fd_err: str) -> None:
    assert "Traceback" not in stderr and "Warning:" not in stderr, stderr
    for ln in stderr.splitlines():
        assert OUR_LINE.match(ln), f"foreign line on stderr: {ln!r}"
    assert fd_err == "", f"a C library wrote to fd 2: {fd_err!r}"


@pytest.mark.parametrize("cid,setup,code,text", CASES, ids=[c[0] for c in CASES])
def test_bad_input(kit, tmp_path, capfd, cid, setup, code, text):
    d = tmp_path / "case"
    d.mkdir()
    args = setup(kit, d)
    before = snapshot(d)
    capfd.readouterr()
    r = invoke(args, d)
    fd = capfd.readouterr()
    assert r.exit_code == code, (cid, r.exit_code, r.stderr)
    lines = r.stderr.splitlines()
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert len(errors) == 1, lines
    assert text in errors[0], errors[0]
    if args[0] != "batch":  # batch also prints its progress lines (failed: ..., batch: ...)
        assert all(ln.startswith(("error: ", "warning: ")) for ln in lines), lines
    assert_clean_stderr(r.stderr, fd.err)
    assert r.stdout == ""
    assert snapshot(d) == before, "the folder changed"


@pytest.mark.parametrize("cid,setup", OK_CASES, ids=[c[0] for c in OK_CASES])
def test_ok_without_noise(kit, tmp_path, capfd, cid, setup):
    d = tmp_path / "case"
    d.mkdir()
    args = setup(kit, d)
    capfd.readouterr()
    r = invoke(args, d)
    fd = capfd.readouterr()
    assert r.exit_code == 0, r.stderr
    assert not [ln for ln in r.stderr.splitlines() if ln.startswith("error: ")]
    assert_clean_stderr(r.stderr, fd.err)
    assert not [p for p in d.iterdir() if p.name.startswith(".")], "temporary files left"


def test_scaled_G_plans_the_same_paths(kit, tmp_path):
    """Any non-zero scale of G (1e-6, 1e150, negative) gives the very same image paths (README conventions)."""
    from ibvsplan.core.planner import plan
    from ibvsplan.io.geometry_file import geometry_from_dict

    base = plan(kit["geom"], samples=21)
    for s in (1e-6, 1e150, -3.0, 1e-100):
        d = dict(kit["geom_dict"])
        d["G"] = (np.asarray(d["G"]) * s).tolist()
        p = plan(geometry_from_dict(d), samples=21)
        np.testing.assert_allclose(p.p_px, base.p_px, atol=1e-6)


def test_header_sizes_match_the_decoder(tmp_path):
    """header_size reads what OpenCV decodes, for every format it parses (ground truth: cv2 itself)."""
    import cv2

    from ibvsplan.io.images import header_size

    img = np.random.default_rng(0).integers(0, 255, (37, 53, 3), np.uint8)
    for ext in (".png", ".jpg", ".bmp", ".tif", ".webp", ".pgm", ".ppm", ".pfm"):
        a = img.astype(np.float32) / 255 if ext == ".pfm" else (img[..., 0] if ext == ".pgm" else img)
        ok, buf = cv2.imencode(ext, a)
        assert ok, ext
        assert header_size(buf.tobytes()) == (53, 37), ext
    assert header_size(jpeg_bomb(30000, 20000)) == (30000, 20000)
    assert header_size(b"not an image") is None


def test_12bit_png_keeps_its_contrast(tmp_path):
    """12-bit data in a 16-bit PNG is scaled by its actual range (was >> 8: a nearly black image, 0 keypoints)."""
    import cv2

    from ibvsplan.io.images import read_gray

    img8 = np.random.default_rng(1).integers(0, 256, (48, 64), np.uint8)
    cv2.imwrite(str(tmp_path / "a.png"), img8.astype(np.uint16) << 4)  # 12-bit sensor, values 0..4080
    np.testing.assert_array_equal(read_gray(tmp_path / "a.png"), img8)
    cv2.imwrite(str(tmp_path / "b.png"), img8.astype(np.uint16) << 8)  # full 16-bit range: exact too
    np.testing.assert_array_equal(read_gray(tmp_path / "b.png"), img8)


def test_12bit_pair_estimates_like_the_8bit_pair(kit, tmp_path):
    import cv2

    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import geometry_from_inputs

    pair = kit["pair"]
    for i, im in enumerate((pair.img0, pair.img1)):
        cv2.imwrite(str(tmp_path / f"{i}.png"), im.astype(np.uint16) << 4)
    g12, r12 = geometry_from_inputs([str(tmp_path / "0.png"), str(tmp_path / "1.png")],
                                    EstimationOptions(camera=None, focal=float(pair.K[0, 0])))
    g8, r8 = geometry_from_inputs([str(kit["dir"] / "a.png"), str(kit["dir"] / "b.png")],
                                  EstimationOptions(focal=float(pair.K[0, 0])))
    assert r12.inliers == r8.inliers > 50
    np.testing.assert_allclose(g12.G_0_from_1, g8.G_0_from_1)


def test_yaml_size_cap_is_documented_and_overridable(kit, tmp_path, monkeypatch):
    from ibvsplan.errors import InputError
    from ibvsplan.io.geometry_file import load_geometry
    from ibvsplan.io.yamlio import DEFAULT_MAX_FILE_MB

    assert DEFAULT_MAX_FILE_MB == 16
    g = kit["dir"] / "g.yaml"
    monkeypatch.setenv("IBVSPLAN_MAX_FILE_MB", "0.0005")
    with pytest.raises(InputError, match="too big .* the limit is 0.0005 MB.*IBVSPLAN_MAX_FILE_MB"):
        load_geometry(g)
    monkeypatch.setenv("IBVSPLAN_MAX_FILE_MB", "1")
    assert load_geometry(g).m == kit["geom"].m
    monkeypatch.setenv("IBVSPLAN_MAX_FILE_MB", "lots")
    with pytest.raises(InputError, match="not a positive number"):
        load_geometry(g)


def test_plan_from_stdin_is_fast_path(kit, monkeypatch):
    """A YAML plan on stdin is parsed like one from a file (was the generic loader: 50x slower)."""
    import io

    from ibvsplan.io import plan_file

    text = (kit["dir"] / "plan.yaml").read_bytes()
    calls = []
    orig = plan_file._fast_yaml
    monkeypatch.setattr(plan_file, "_fast_yaml", lambda t: calls.append(1) or orig(t))
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(text)))
    p = plan_file.read_plan("-")
    assert calls and p.T == 11


def test_interrupt_turned_into_another_error_is_still_130(monkeypatch):
    """Ctrl-C during pycolmap's import surfaces as its own error ("Cannot import the C++ backend"): 130, not 70."""
    from ibvsplan import _signals
    from ibvsplan.cli._common import run

    monkeypatch.setattr(_signals, "_received", signal.SIGINT)

    def boom():
        raise ImportError("Cannot import the C++ backend pycolmap._core")

    with pytest.raises(SystemExit) as e:
        run(boom)
    assert e.value.code == 130


def test_bare_ibvsplan_prints_its_help(tmp_path):
    r = invoke([], tmp_path)
    assert r.exit_code == 0 and r.stdout.startswith("Usage: ") and "Commands:" in r.stdout and r.stderr == ""


# ---------------------------------------------------------------------------------------------
# cases where the process boundary matters (subprocesses)

PY = [sys.executable, "-m", "ibvsplan"]


def _run(args, cwd, **kw):  # noqa: ANN001, ANN202
    return subprocess.run(PY + args, cwd=cwd, capture_output=True, text=True, timeout=120, **kw)


def test_stdout_faults_exit_3_with_the_reason(kit, tmp_path):
    """`-o -` to a full disk, past `ulimit -f`, or with stdout closed: exit 3 and one line, never a silently
    truncated output with exit 0.  Also `python -m ibvsplan` works as the console script."""
    _copy(kit, tmp_path, "g.yaml")
    plan_args = ["plan", "--geometry", "g.yaml", "-o", "-"]
    ok = _run(plan_args, tmp_path)
    assert ok.returncode == 0 and ok.stdout.startswith("tau,point,id,u,v,Z\n") and len(ok.stdout) > 20000
    with open("/dev/full", "w") as full:
        r = subprocess.run(PY + plan_args, cwd=tmp_path, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert r.returncode == 3 and r.stderr.splitlines()[-1].startswith("error: plan[g.yaml]: cannot write to stdout (No space left")
    assert len([ln for ln in r.stderr.splitlines() if ln.startswith("error")]) == 1
    with open(tmp_path / "big.csv", "w") as f:
        r = subprocess.run(["bash", "-c", 'ulimit -f 8; exec "$@"', "-", *PY, *plan_args], cwd=tmp_path, stdout=f,
                           stderr=subprocess.PIPE, text=True, timeout=120)
    assert r.returncode == 3 and "error: plan[g.yaml]: cannot write to stdout (File too large)" in r.stderr, r.stderr
    r = subprocess.run(["bash", "-c", 'exec "$@" >&-', "-", *PY, *plan_args], cwd=tmp_path, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 3 and r.stderr.strip() == "error: plan[g.yaml]: stdout is closed [-]; give -o FILE, or redirect stdout to a file or a pipe"
    r = subprocess.run(["bash", "-c", '"$@" | head -c 10 > /dev/null', "-", *PY, *plan_args], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "error" not in r.stderr  # a reader that goes away is not an error
    # a device as -o FILE is written directly (never replaced by a renamed temp file)
    r = _run(["plan", "--geometry", "g.yaml", "-o", "/dev/full"], tmp_path)
    assert r.returncode == 3 and Path("/dev/full").is_char_device()


def test_kill_9_mid_write_then_resume(kit, tmp_path):
    """kill -9 while a plan is being written: the temp file is removed by the next write of the same target,
    and a resumed batch fills the skipped rows' metrics from the plans on disk (no summary was written)."""
    from ibvsplan import batch as B

    bags = tmp_path / "bags"
    bags.mkdir()
    for i in range(3):
        _copy(kit, bags, "run.bag")
        os.replace(bags / "run.bag", bags / f"b{i}.bag")
    out = tmp_path / "out"
    script = tmp_path / "hang.py"
    script.write_text(f"""
import sys, time
from pathlib import Path
from ibvsplan import batch as B
from ibvsplan.core.planner import plan
from ibvsplan.io.atomic import atomic_write
from ibvsplan.io.geometry_file import load_geometry
from ibvsplan.io.plan_file import write_plan

def worker(bag, out_dir, input_opts, plan_opts):
    p = plan(load_geometry({str(kit["dir"] / "g.yaml")!r}), samples=11)
    csv_path, yaml_path = B.outputs_for(bag, out_dir)
    if bag.endswith("b2.bag"):
        with atomic_write(csv_path) as f:
            f.write("tau,point")
            f.flush()
            print("hanging", flush=True)
            time.sleep(600)
    write_plan(p, csv_path)
    write_plan(p, yaml_path)
    return {{"inliers": 7, "visible": p.visible, "min_clearance_px": p.min_clearance_px, "endpoint_residual_px": 0.0}}

B.run_batch([{str(bags)!r}], {str(out)!r}, worker=worker)
""")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "hanging"
    proc.kill()
    proc.wait(timeout=30)
    temps = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert len(temps) == 1 and temps[0].startswith(f".b2.csv.{proc.pid}.") and not (out / "summary.csv").exists()

    import test_batch

    res = B.run_batch([bags], out, worker=test_batch.fake_worker)
    rows = {Path(r["bag"]).name: r for r in test_batch.read_summary(res.summary_path)}
    assert rows["b2.bag"]["status"] == "ok"
    for n in ("b0.bag", "b1.bag"):
        assert rows[n]["status"] == "skipped" and rows[n]["outputs"] == "current"
        assert rows[n]["visible"] == "true" and rows[n]["min_clearance_px"] != ""
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_sigint_during_start_up_is_130(kit, tmp_path):
    """Ctrl-C while the command module and its libraries are imported: one line, 130 (was 70 in 2 of 7 tries).

    The child says "ready" once Python itself has started (the interpreter's own start-up is not ours to
    handle), then imports and runs the CLI as the console script does."""
    _copy(kit, tmp_path, "a.png", "b.png")
    code = ("import sys; print('ready', flush=True); from ibvsplan._entry import main; "
            "sys.argv = ['ibvsplan', 'estimate', 'a.png', 'b.png', '-o', 'g.yaml']; main()")
    for delay in (0.05, 0.3, 0.8):
        p = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
        assert p.stdout.readline().strip() == "ready"
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _out, err = p.communicate(timeout=60)
        if (tmp_path / "g.yaml").exists():  # the work was done before the signal landed: nothing to check
            # (130 when it landed while exiting; -2 in the interpreter's own shutdown, after our code)
            assert p.returncode in (0, 130, -2), err
            (tmp_path / "g.yaml").unlink()
            continue
        assert p.returncode == 130, err
        # labelled once the command runs; during the imports before it, the console script prints it bare
        assert err.splitlines() in (["error: interrupted"], ["error: estimate[a.png b.png]: interrupted"]), err
        assert not (tmp_path / "g.yaml").exists()


def _can_drop_to_nobody() -> bool:
    import pwd
    import shutil

    try:
        pwd.getpwnam("nobody")
    except KeyError:
        return False
    return os.geteuid() == 0 and shutil.which("setpriv") is not None


@pytest.mark.skipif(not _can_drop_to_nobody(), reason="needs root and setpriv to run a command as an unprivileged user")
def test_permission_denied_bag_is_an_input_error(kit):
    """A .db3 that cannot be read is exit 3 "cannot read bag (Permission denied)" (was 6 "corrupt": sqlite's
    "unable to open database file"); as root nothing is denied, so the command runs as nobody."""
    import shutil
    import tempfile

    d = Path(tempfile.mkdtemp(prefix="ibvsplan-perm-"))
    try:
        os.chmod(d, 0o755)
        src = write_image_bag(d / "src_sqlite3", gray_frames(2), kind="sqlite3")
        shutil.copy(next(src.glob("*.db3")), d / "x.db3")
        os.chmod(d / "x.db3", 0)
        (d / "out").mkdir()
        os.chmod(d / "out", 0o777)  # the output can be written (outputs are checked before the work): the bag fails
        cmd = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable, "-m", "ibvsplan",
               "plan", "x.db3", "-o", "out/never.csv"]
        r = subprocess.run(cmd, cwd=d, capture_output=True, text=True, timeout=120)
        assert r.returncode == 3, r.stderr
        assert r.stderr.splitlines() == ["error: plan[x.db3]: cannot read bag (Permission denied) [x.db3]; check the file's permissions"]
    finally:
        shutil.rmtree(d, ignore_errors=True)


@pytest.mark.skipif(not _can_drop_to_nobody(), reason="needs root and setpriv to run a command as an unprivileged user")
def test_a_read_only_camera_path_keeps_the_plan(kit):
    """`--camera-path` in a folder the user may not write: exit 3 before the work, and `-o out.csv` (writable)
    is not replaced (issue 20: a new out.csv was left behind)."""
    import shutil
    import tempfile

    d = Path(tempfile.mkdtemp(prefix="ibvsplan-ro-"))
    try:
        os.chmod(d, 0o755)
        _copy(kit, d, "g.yaml")
        (d / "ro").mkdir(mode=0o555)
        (d / "out").mkdir()
        os.chmod(d / "out", 0o777)
        (d / "out" / "out.csv").write_text("the earlier plan\n")
        os.chmod(d / "out" / "out.csv", 0o666)
        cmd = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable, "-m", "ibvsplan",
               "plan", "--geometry", "g.yaml", "--camera-path", "ro/cam.tum", "-o", "out/out.csv"]
        r = subprocess.run(cmd, cwd=d, capture_output=True, text=True, timeout=120)
        assert r.returncode == 3, r.stderr
        assert r.stderr.splitlines() == ["error: plan[g.yaml]: --camera-path: output directory 'ro' is not writable "
                                         "[ro/cam.tum]; check its permissions, or write the output elsewhere"]
        assert (d / "out" / "out.csv").read_text() == "the earlier plan\n"
        assert sorted(p.name for p in (d / "out").iterdir()) == ["out.csv"] and not list((d / "ro").iterdir())
    finally:
        shutil.rmtree(d, ignore_errors=True)


@pytest.mark.parametrize("extra,written", [(("--camera-path", "cam.tum"), ["cam.tum"]),
                                           (("--write-bag", "plan.bag"), ["plan.bag"]),
                                           (("--camera-path", "cam.tum", "--write-bag", "b"), ["b", "cam.tum"])])
def test_the_plan_file_is_optional_when_another_output_is_named(kit, tmp_path, extra, written):
    """`plan --geometry G --camera-path F` (or `--write-bag B`) without -o: exit 0, only the outputs named are
    written, the summary line names the first (issue 20: -o was required, and -o /dev/null refused)."""
    _copy(kit, tmp_path, "g.yaml")  # with K (the camera path needs it)
    r = invoke(["plan", "--geometry", "g.yaml", *extra], tmp_path)
    assert r.exit_code == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["g.yaml", *written])
    assert r.stderr.splitlines()[-1].endswith(f" -> {extra[1]}"), r.stderr


@pytest.mark.parametrize("bag", ["plan.bag", "plan.mcap", "plan_db3", "plan.db3"])
def test_force_replaces_a_bag_that_ibvsplan_wrote(kit, tmp_path, bag):
    """`--write-bag B --force` replaces B when ibvsplan wrote it (a plan bag of 101 samples -> one of 11); without
    --force the earlier bag is refused and kept (issue 20)."""
    from ibvsplan.io.bag_writer import read_plan_bag

    _copy(kit, tmp_path, "g.yaml")
    args = ["plan", "--geometry", "g.yaml", "--write-bag", bag]
    assert invoke([*args, "-o", "a.csv"], tmp_path).exit_code == 0
    assert len(read_plan_bag(tmp_path / bag)["tau"]) == 101
    r = invoke([*args, "--samples", "11", "-o", "b.csv"], tmp_path)
    assert r.exit_code == 3 and "the bag exists already" in r.stderr and not (tmp_path / "b.csv").exists()
    r = invoke([*args, "--samples", "11", "--force", "-o", "b.csv"], tmp_path)
    assert r.exit_code == 0, r.stderr
    assert len(read_plan_bag(tmp_path / bag)["tau"]) == 11 and (tmp_path / "b.csv").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temporaries left"


@pytest.mark.parametrize("bag", ["plan.bag", "plan.mcap", "plan_db3"])
def test_write_bag_past_the_file_size_limit_keeps_every_output(kit, tmp_path, bag):
    """`--write-bag` on a full disk (here `ulimit -f`, between the CSV's size and the bag's): exit 3 with the bag
    as `[where]`, the earlier out.csv kept, no truncated bag and no temporary left (issue 20: out.csv replaced,
    the error line without `[where]`, a truncated .bag/.mcap renamed into place, sqlite's `disk I/O error` exit 70)."""
    _copy(kit, tmp_path, "g.yaml")
    (tmp_path / OUT).write_text("the earlier plan\n")
    args = ["plan", "--geometry", "g.yaml", "--write-bag", bag, "-o", OUT]
    r = subprocess.run(["bash", "-c", 'ulimit -f 60; exec "$@"', "-", *PY, *args], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 3, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: plan[g.yaml]: cannot write the bag ("), lines
    assert f"[{bag}]" in lines[0], lines
    assert (tmp_path / OUT).read_text() == "the earlier plan\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["g.yaml", OUT])
    ok = _run(args, tmp_path)  # the same command without the limit: both written (the CSV is below the limit)
    assert ok.returncode == 0 and (tmp_path / OUT).stat().st_size < 60 * 1024, ok.stderr


def test_simulate_out_file_is_refused_before_the_simulation(tmp_path, monkeypatch):
    """`simulate --out FILE` was refused only after the whole simulation ran (issue 20)."""
    import ibvsplan.sim.experiment as experiment

    def must_not_run(*a, **k):  # noqa: ANN002, ANN003, ANN202
        raise AssertionError("the simulation ran before --out was checked")

    monkeypatch.setattr(experiment, "run_experiment", must_not_run)
    (tmp_path / "sim").write_text("x")
    r = invoke(["simulate", "--out", "sim"], tmp_path)
    assert r.exit_code == 3, r.stderr
    assert r.stderr.startswith("error: simulate[replica]: --out names a file, not a folder [sim]"), r.stderr
    assert (tmp_path / "sim").read_text() == "x"


ANIMATION_UNDER_FSIZE = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # as Python does: a write past the limit fails with EFBIG
limit = int(sys.argv[3])
if limit:
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
from ibvsplan.viz import animate
if sys.argv[2] == "opencv":
    animate.h264_available = lambda: False
sys.argv = ["ibvsplan", "render", "plan.yaml", "--animate", sys.argv[1], "--fps", "10"]
from ibvsplan._entry import main
main()
"""


@pytest.mark.parametrize("out,writer", [("a.mp4", "pyav"), ("a.mp4", "opencv"), ("a.avi", "opencv"), ("a.gif", "opencv"),
                                        ("a.webp", "opencv"), ("a.png", "opencv")])
def test_animation_past_the_file_size_limit_is_exit_3_and_keeps_the_old_file(kit, tmp_path, out, writer):
    """`render --animate` past `ulimit -f` (what a full disk does too): the video writers do not report it,
    the file stopped at the limit and 2 of 126 frames decoded, exit 0 (issue 20).  Now exit 3, one line,
    the earlier file kept, no temporary left."""
    from ibvsplan.viz import animate

    if writer == "pyav" and not animate.h264_available():
        pytest.skip("needs PyAV with libx264 (the extra 'video')")
    if Path(out).suffix not in animate.animation_suffixes():
        pytest.skip(f"this OpenCV cannot write {out}")
    _copy(kit, tmp_path, "plan.yaml")
    script = tmp_path / "child.py"
    script.write_text(ANIMATION_UNDER_FSIZE)
    full = subprocess.run([sys.executable, str(script), out, writer, "0"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert full.returncode == 0, full.stderr
    size = (tmp_path / out).stat().st_size
    limit = size // 3
    assert limit > 4096, size  # the limit cuts the file: the case can fail
    (tmp_path / out).write_bytes(b"the earlier file")
    r = subprocess.run([sys.executable, str(script), out, writer, str(limit)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 3, (r.returncode, r.stderr)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: render[plan.yaml]: "), lines
    assert "(File too large)" in lines[0] or "was cut short" in lines[0], lines
    assert (tmp_path / out).read_bytes() == b"the earlier file"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["plan.yaml", "child.py", out])


def test_render_picture_and_animation_are_renamed_together(kit, tmp_path, monkeypatch):
    """`render -o x.png --animate x.mp4` whose video fails: exit 3 and the earlier x.png kept (issue 20: the new
    picture was already in place when the video failed); with a video that works, both are new."""
    from ibvsplan.errors import InputError
    from ibvsplan.viz import animate

    _copy(kit, tmp_path, "plan.yaml")
    (tmp_path / "x.png").write_bytes(b"the earlier picture")
    real = animate.write_animation_file

    def failing(path, frames, fps=25.0, webp_quality=90):  # noqa: ANN001, ANN202
        Path(path).write_bytes(b"half a video")
        raise InputError("the encoder failed", where=str(path))

    monkeypatch.setattr(animate, "write_animation_file", failing)
    args = ["render", "plan.yaml", "-o", "x.png", "--animate", "x.avi", "--fps", "5", "--seconds", "1"]
    r = invoke(args, tmp_path)
    assert r.exit_code == 3 and r.stderr.splitlines() == ["error: render[plan.yaml]: the encoder failed [x.avi]"], r.stderr
    assert (tmp_path / "x.png").read_bytes() == b"the earlier picture"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.yaml", "x.png"]
    monkeypatch.setattr(animate, "write_animation_file", real)
    r = invoke(args, tmp_path)
    assert r.exit_code == 0, r.stderr
    assert (tmp_path / "x.png").read_bytes().startswith(b"\x89PNG") and (tmp_path / "x.avi").stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.yaml", "x.avi", "x.png"]


def test_yaml_aliases_are_bounded_by_the_nodes_they_add():
    """Aliases are accepted (yaml.safe_dump writes them for shared lists) up to a bound on the nodes they add
    when expanded, counted on the parser's events before anything is built (issue 20)."""
    from ibvsplan.errors import InputError
    from ibvsplan.io.yamlio import MAX_ALIAS_NODES, alias_expansion, parse_yaml

    assert alias_expansion("a: [1, 2]\nb: '*x'\n") == 0
    assert alias_expansion("a: &x [1, 2, 3]\nb: *x\nc: *x\n") == 2 * 3  # a list of 4 nodes, twice for 1 alias node
    nested = "a: &x [1, 2]\nb: &y [*x, *x]\nc: *y\n"  # y is 7 nodes once expanded: 2 + 2 added, then c adds 6
    assert alias_expansion(nested, limit=10) == 10
    with pytest.raises(InputError, match="expand to more than 9 nodes"):
        alias_expansion(nested, limit=9)
    assert parse_yaml(nested, "n.yaml", allow_aliases=False) == {"a": [1, 2], "b": [[1, 2], [1, 2]],
                                                                 "c": [[1, 2], [1, 2]]}
    with pytest.raises(InputError, match=f"more than {MAX_ALIAS_NODES:,} nodes") as e:
        parse_yaml(BILLION_LAUGHS, "b.yaml", allow_aliases=False)
    assert e.value.where.startswith("b.yaml:")


# ---------------------------------------------------------------------------------------------
# issue 20: damaged bag files in every command that reads bags (plan, estimate, info, batch)


def _sqlite_zeroed_page(d: Path) -> Path:
    """A ROS2 sqlite3 bag folder with one page of frame 1's data zeroed, its schema and index intact: it opens,
    and reading frame 1 fails inside apsw (``CorruptError: database disk image is malformed``)."""
    import shutil

    frames = gray_frames(4, size=(320, 240))
    src = write_image_bag(d / "src_sqlite3", frames, kind="sqlite3")
    db3 = next(src.glob("*.db3"))
    data = db3.read_bytes()
    page = 4096
    pixels = frames[1].tobytes()
    # the pages holding frame 1 (an overflow chain); the first whose zeroed link breaks the read of frame 1 alone
    # (zeroed pixels go unnoticed, a zeroed page the opening reads fails earlier)
    for k in sorted({data.find(pixels[o : o + 1000]) // page for o in range(0, len(pixels) - 1000, 2000)}):
        bad = bytearray(data)
        bad[k * page : (k + 1) * page] = bytes(page)
        db3.write_bytes(bytes(bad))
        if _fails_in_apsw_reading_frame_1(src):
            break
    else:
        pytest.fail("no page of frame 1 fails in apsw when zeroed")
    shutil.move(str(src), str(d / "zeroed_sqlite3"))
    return d / "zeroed_sqlite3"


def _fails_in_apsw_reading_frame_1(bag: Path) -> bool:
    from rosbags.highlevel import AnyReader

    try:
        with AnyReader([bag]) as r:
            conns = [c for c in r.connections if c.topic == "/cam/image_raw"]
            for i, _ in enumerate(r.messages(connections=conns)):
                if i == 1:
                    return False
    except Exception as exc:  # noqa: BLE001 - looking for the one failure this case is about
        return type(exc).__module__ == "apsw"
    return False


def _sqlite_truncated(d: Path) -> Path:
    src = write_image_bag(d / "src_sqlite3", gray_frames(4, size=(64, 48)), kind="sqlite3")
    return truncate_copy(src, d / "cut", 0.5)


def _mcap_truncated(d: Path) -> Path:
    src = write_image_bag(d / "src_mcap", gray_frames(4, size=(64, 48)), kind="mcap")
    return truncate_copy(src, d / "cut", 0.6)


def _ros1_zeroed_frame(d: Path) -> Path:
    """A ROS1 bag whose second frame (of four, the middle of the file) and its record header are zeros."""
    frames = gray_frames(4, size=(64, 48))
    p = write_image_bag(d / "zeroed.bag", frames)
    data = bytearray(p.read_bytes())
    i = data.find(frames[1].tobytes())
    assert i > 256, "frame 1 not found in the bag's bytes"
    data[i - 256 : i + frames[1].size] = bytes(256 + frames[1].size)
    p.write_bytes(bytes(data))
    return p


DAMAGED_BAGS = {
    "sqlite3_zeroed_page": _sqlite_zeroed_page,
    "sqlite3_truncated": _sqlite_truncated,
    "mcap_truncated": _mcap_truncated,
    "mcap_zeroed_middle": lambda d: _zeroed_mcap(None, d),
    "ros1_truncated": lambda d: truncate_copy(write_image_bag(d / "src.bag", gray_frames(4, size=(64, 48))), d / "cut", 0.6),
    "ros1_zeroed_frame": _ros1_zeroed_frame,
}


# info lists a bag from its index and its first and last messages: a zeroed middle frame of a ROS1 bag (whose
# index is intact) is not read, and rightly not an error there
DAMAGED_RUNS = [(k, c) for k in sorted(DAMAGED_BAGS) for c in ("plan", "estimate", "info", "batch")
                if (k, c) != ("ros1_zeroed_frame", "info")]


@pytest.mark.parametrize("kind,cmd", DAMAGED_RUNS)
def test_damaged_bag_is_exit_6_in_every_command(kit, tmp_path, capfd, kind, cmd):
    """A damaged bag is one ``corrupt or truncated`` line and exit 6 from plan, estimate and info (a sqlite3
    page of zeros was ``internal error CorruptError`` exit 70); batch gives it an ``error`` row and goes on.
    ``--goal-index 1`` reads frames 0 and 1 (frame 1 is the zeroed one of the ROS1 and sqlite3 cases)."""
    import shutil

    d = tmp_path / "case"
    d.mkdir()
    bag = DAMAGED_BAGS[kind](d).name
    for src in d.glob("src*"):  # the good bag the damaged one was made from
        if src.is_dir():
            shutil.rmtree(src)
        else:
            src.unlink()
    args = {"plan": ["plan", bag, "--goal-index", "1", "-o", OUT],
            "estimate": ["estimate", bag, "--goal-index", "1", "-o", "g.yaml"],
            "info": ["info", bag],
            "batch": ["batch", bag, "good.bag", "--goal-index", "1", "-o", "plans", "-q"]}[cmd]
    if cmd == "batch":
        _copy(kit, d, "run.bag")
        os.replace(d / "run.bag", d / "good.bag")
    capfd.readouterr()
    r = invoke(args, d)
    fd = capfd.readouterr()
    assert_clean_stderr(r.stderr, fd.err)
    if cmd != "batch":
        assert r.exit_code == 6, (r.exit_code, r.stderr)
        assert len(r.stderr.splitlines()) == 1 and "corrupt or truncated" in r.stderr, r.stderr
        assert sorted(p.name for p in d.iterdir()) == [bag], "an output was written"
        return
    import test_batch

    assert r.exit_code == 1, r.stderr
    rows = {r_["bag"]: r_ for r_ in test_batch.read_summary(d / "plans" / "summary.csv")}
    assert rows["good.bag"]["status"] == "ok", rows
    assert rows[bag]["status"] == "error" and "corrupt or truncated" in rows[bag]["error"], rows[bag]


def _run_measured(args: list[str], cwd: Path, limit_bytes: "int | None" = None) -> tuple[int, str, float]:
    """Run ``ibvsplan ARGS`` as a child: (exit code, stderr, peak resident memory in MB of that child alone,
    from ``os.wait4``).  ``limit_bytes`` caps the child's address space (RLIMIT_AS, as ``ulimit -v``)."""
    import resource

    def cap() -> None:
        if limit_bytes is not None:
            resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    err_path = cwd / ".stderr"
    with open(err_path, "w") as err:
        p = subprocess.Popen(PY + args, cwd=cwd, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=cap)
        _pid, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)  # already reaped: tell Popen
    text = err_path.read_text()
    err_path.unlink()
    return p.returncode, text, usage.ru_maxrss / 1024


@pytest.mark.parametrize("name,cmd", [("zeros.bag", "plan"), ("zeros.bag", "estimate"), ("zeros.bag", "info"),
                                      ("zeros.bag", "batch"), ("zeros.db3", "plan"), ("zeros.mcap", "plan")])
def test_a_2gb_bag_of_zeros_is_refused_from_its_first_bytes(tmp_path, name, cmd):
    """A 2 GB .bag of zeros was exit 6 after the bag library read it whole (4.2 GB of memory, 10-40 s): the
    magic bytes are checked first.  The file is sparse (no disk used); the bound is on the child's peak memory."""
    p = tmp_path / name
    with open(p, "wb") as f:
        f.truncate(2 * 1024**3)
    args = {"plan": ["plan", name, "-o", "x.csv"], "estimate": ["estimate", name, "-o", "g.yaml"],
            "info": ["info", name], "batch": ["batch", name, "-o", "plans", "-q"]}[cmd]
    code, err, peak_mb = _run_measured(args, tmp_path)
    assert peak_mb < 500, f"{peak_mb:.0f} MB to refuse a file of zeros"
    kind = {".bag": "a ROS1 bag", ".db3": "a sqlite3 database", ".mcap": "an MCAP file"}[p.suffix]
    if cmd == "batch":
        assert code == 1, err
        assert f"not {kind}" in (tmp_path / "plans" / "summary.csv").read_text()
        return
    assert code == 6, err
    assert err.count("\n") == 1 and f"not {kind}" in err and "zero bytes" in err, err


@pytest.mark.parametrize("cmd", ["plan", "estimate", "info"])
def test_a_2gb_png_of_zeros_is_refused_from_its_first_bytes(kit, tmp_path, cmd):
    """A 2 GB .png of zeros was read whole (np.fromfile: 2.1 GB) before "cannot be decoded": the first bytes
    are checked first, and a file that starts like no format OpenCV reads is not read further."""
    _copy(kit, tmp_path, "b.png")
    with open(tmp_path / "zeros.png", "wb") as f:
        f.truncate(2 * 1024**3)
    args = {"plan": ["plan", "zeros.png", "b.png", "-o", "x.csv"],
            "estimate": ["estimate", "zeros.png", "b.png", "-o", "g.yaml"], "info": ["info", "zeros.png"]}[cmd]
    code, err, peak_mb = _run_measured(args, tmp_path)
    assert peak_mb < 500, f"{peak_mb:.0f} MB to refuse a file of zeros"
    assert code == 3, err
    assert err.count("\n") == 1 and ("not a readable image" in err or "not a bag, an image or a camera file" in err), err


def test_every_format_opencv_writes_is_recognised_from_its_first_bytes(tmp_path):
    """The first-bytes check must not refuse an image OpenCV reads: every format the installed OpenCV can
    encode is recognised from its first 64 KB, and still read whole."""
    import cv2

    from ibvsplan.io.images import looks_like_image, quiet_stderr, read_gray

    gray = (np.arange(48 * 64, dtype=np.uint32).reshape(48, 64) % 251).astype(np.uint8)
    written = []
    for ext in (".png", ".jpg", ".bmp", ".tif", ".webp", ".jp2", ".pgm", ".ppm", ".pbm", ".pam", ".pfm", ".ras", ".hdr",
                ".gif", ".avif", ".exr", ".pnm"):
        buf = None
        for img in (gray, cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)):  # some writers want colour (.ppm, .gif)
            src = img.astype(np.float32) / 255 if ext in (".pfm", ".hdr", ".exr") else img
            try:
                with quiet_stderr():
                    ok, enc = cv2.imencode(ext, src)
            except cv2.error:
                continue  # not built into this OpenCV (.exr)
            if ok:
                buf = enc
                break
        if buf is None:
            continue
        assert looks_like_image(buf.tobytes()[:65536]), ext
        (tmp_path / f"x{ext}").write_bytes(buf.tobytes())
        assert read_gray(tmp_path / f"x{ext}").shape == (48, 64), ext
        written.append(ext)
    assert {".png", ".jpg", ".bmp", ".tif", ".pgm", ".ppm", ".webp"} <= set(written), written
    assert not looks_like_image(bytes(4096)) and not looks_like_image(b"") and not looks_like_image(b"%PDF-1.7\n")


OOM_CHILD = '''
import contextlib, io, resource, sys
from ibvsplan._entry import main

HEADROOM_MB, ARGS = int(sys.argv[1]), sys.argv[2:]


def run(args):
    sys.argv = ["ibvsplan", *args]
    try:
        main()
    except SystemExit as exc:
        return exc.code
    return 0


with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    run([a.replace("BIG", "small") for a in ARGS])  # warm-up at full memory: the imports, the codecs' state
status = open("/proc/self/status").read()
vm = int(status.split("VmSize:")[1].split()[0]) * 1024
resource.setrlimit(resource.RLIMIT_AS, (vm + HEADROOM_MB * 1024**2, resource.RLIM_INFINITY))  # as ulimit -v
sys.exit(run([a.replace("BIG", "big") for a in ARGS]))
'''


@pytest.fixture(scope="module")
def oom_inputs(tmp_path_factory):
    """big.jpg / big2.jpg: an 8000x6000 colour gradient (0.8 MB as JPEG, 144 MB decoded), big.bag with it twice as
    CompressedImage; small.* the same at 160x120 (the child's warm-up)."""
    import cv2

    from ibvsplan.io.bag_writer import BagWriter

    d = tmp_path_factory.mktemp("oom")
    h, w = 6000, 8000
    x8 = (np.arange(w, dtype=np.uint32) * 255 // w).astype(np.uint8)
    y8 = (np.arange(h, dtype=np.uint32) * 255 // h).astype(np.uint8)
    big = np.empty((h, w, 3), np.uint8)
    big[:, :, 0] = x8[None, :]
    big[:, :, 1] = y8[:, None]
    big[:, :, 2] = x8[None, :] // 2 + y8[:, None] // 2
    for name, img in (("big", big), ("small", np.ascontiguousarray(big[::50, ::50]))):
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 50])
        (d / f"{name}.jpg").write_bytes(buf.tobytes())
        (d / f"{name}2.jpg").write_bytes(buf.tobytes())
        with BagWriter(d / f"{name}.bag") as bw:
            for i in range(2):
                bw.compressed("/cam/image_raw/compressed", T0 + i * DT, buf, "jpeg")
    return d


@pytest.mark.parametrize("case,headroom_mb", [("info_image", 64), ("plan_images", 64), ("plan_bag", 64), ("info_bag", 64),
                                               ("batch_bag", 64), ("plan_images_features", 700)])
def test_out_of_memory_is_said_so_not_a_corrupt_file(oom_inputs, tmp_path, case, headroom_mb):
    """Under ``ulimit -v`` a failed allocation while decoding was "image cannot be decoded (Insufficient memory ...);
    the file is corrupt" (exit 3), and one past the decoding (feature detection) an internal error (70): it is an
    out-of-memory error (exit 2, what, where, hint).  The child warms up on small inputs, then caps its address
    space (RLIMIT_AS) at what it uses plus ``headroom_mb`` and reads an 8000x6000 colour JPEG (a 144 MB decode),
    alone or as a bag's CompressedImage; 700 MB decode both images of a pair, not more."""
    import shutil

    for f in oom_inputs.iterdir():
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "child.py").write_text(OOM_CHILD)
    args = {"info_image": ["info", "BIG.jpg"], "plan_images": ["plan", "BIG.jpg", "BIG2.jpg", "-o", "p.csv"],
            "plan_bag": ["plan", "BIG.bag", "-o", "p.csv"], "info_bag": ["info", "BIG.bag"],
            "batch_bag": ["batch", "BIG.bag", "-o", "plans", "-q"],
            "plan_images_features": ["plan", "BIG.jpg", "BIG2.jpg", "-o", "p.csv"]}[case]
    r = subprocess.run([sys.executable, "child.py", str(headroom_mb), *args], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    if case == "batch_bag":
        assert r.returncode == 1, r.stderr
        row = (tmp_path / "plans" / "summary.csv").read_text()
        assert "out of memory while decoding" in row and "corrupt" not in row, row
        return
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.splitlines()) == 1, r.stderr
    assert "out of memory while" in r.stderr and "--max-pixels" in r.stderr and "corrupt" not in r.stderr, r.stderr
    if case != "plan_images_features":
        assert "out of memory while decoding" in r.stderr and "8000x6000" in r.stderr, r.stderr
