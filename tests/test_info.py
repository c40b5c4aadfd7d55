"""``ibvsplan info``: the listing of bags (ROS1, ROS2 sqlite3/mcap), images and camera files (ibvsplan.io.info).

Bags are written by tests/_bagkit.py with known counts, rates (DT = 0.1 s: 10 Hz), encodings and sizes; the
default topic must be the one the planner's reader picks (``read_image_pair``), and a bag ``plan`` refuses for
ambiguity must say so.  Real bags in ../shared/data are checked against the facts their READMEs state.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from _bagkit import DT, K, KINDS, T0, bag_path, bayer_mosaic, color_frames, gray_frames, truncate_copy, write_image_bag
from conftest import run_cli
from ibvsplan.io.bag_writer import BagWriter
from ibvsplan.io.bags import read_image_pair
from ibvsplan.io.info import describe, expand, format_text


def invoke(*args, input=None):
    from ibvsplan.cli.main import cli

    return CliRunner().invoke(cli, ["info", *map(str, args)], input=input, catch_exceptions=False)


def _topic(d, name):
    return next(t for t in d["image_topics"] if t["topic"] == name)


@pytest.mark.parametrize("kind", KINDS)
def test_bag_counts_rates_sizes_and_calibration(tmp_path, kind):
    p = write_image_bag(bag_path(tmp_path, "run", kind), gray_frames(5, size=(64, 48)), kind=kind)
    d = describe(p)
    assert d["kind"] == "bag" and d["storage"] == kind
    assert d["messages"] == 10  # 5 images + 5 CameraInfo
    assert d["start_ns"] == T0 and d["end_ns"] == T0 + 4 * DT and d["duration_s"] == pytest.approx(0.4)
    t = _topic(d, "/cam/image_raw")
    assert (t["type"], t["count"], t["rate_hz"]) == ("sensor_msgs/msg/Image", 5, pytest.approx(10.0))
    assert t["encodings"] == ["mono8"] and (t["width"], t["height"], t["step"]) == (64, 48, 64)
    assert (t["channels"], t["bit_depth"], t["decodable"], t["decode_error"]) == (1, 8, True, None)
    assert t["frames"] == {"first_stamp_ns": T0, "last_stamp_ns": T0 + 4 * DT, "index_range": [0, 4],
                           "time_range_s": [0.0, pytest.approx(0.4)]}
    assert t["camera_info"] == "/cam/camera_info" and t["calibration"] == "bag:/cam/camera_info"
    assert d["default_topic"] == "/cam/image_raw" == read_image_pair(p).topic and t["default"]
    (ci,) = d["camera_info_topics"]
    assert ci["topic"] == "/cam/camera_info" and ci["count"] == 5 and ci["calibrated"] is True
    assert ci["distortion_model"] == "plumb_bob" and (ci["width"], ci["height"]) == (64, 48)
    assert np.allclose(ci["K"], K.ravel()) and ci["image_topics"] == ["/cam/image_raw"]
    assert d["other_topics"] == []
    text = format_text(d)
    assert "plan picks: /cam/image_raw" in text and "0..4 (or -5..-1)" in text and "10.00 Hz" in text


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_padded_bayer_rows_and_uncalibrated_info(tmp_path, kind):
    frames = [bayer_mosaic(f, "rggb") for f in color_frames(3, size=(64, 48))]
    p = write_image_bag(bag_path(tmp_path, "bayer", kind), frames, "bayer_rggb8", kind=kind, pad=6, K_=np.zeros((3, 3)),
                        dt=2 * DT)
    d = describe(p)
    t = _topic(d, "/cam/image_raw")
    assert t["encodings"] == ["bayer_rggb8"] and (t["width"], t["height"], t["step"]) == (64, 48, 70)
    assert t["rate_hz"] == pytest.approx(5.0) and t["decodable"] is True
    assert t["calibration"] is None and any("uncalibrated" in n for n in t["notes"])
    assert d["camera_info_topics"][0]["calibrated"] is False


def test_compressed_stream_without_camera_info_and_16bit(tmp_path):
    p = tmp_path / "c.bag"
    frames = gray_frames(4, size=(80, 60))
    with BagWriter(p) as w:
        for i, f in enumerate(frames):
            w.image("/cam/image_raw", T0 + i * DT, f.astype(np.uint16) << 4, "mono16", bigendian=True)
            w.compressed("/cam/image_raw/compressed", T0 + i * DT, cv2.imencode(".png", f)[1], "mono8; png compressed")
    d = describe(p)
    raw, comp = _topic(d, "/cam/image_raw"), _topic(d, "/cam/image_raw/compressed")
    assert raw["encodings"] == ["mono16"] and raw["bit_depth"] == 16 and raw["bigendian"] is True and raw["step"] == 160
    assert comp["encodings"] == ["mono8; png compressed"] and comp["codec"] == "png"
    assert (comp["width"], comp["height"]) == (80, 60)  # from the PNG header
    # X and X/compressed are one stream: plan takes the raw X
    assert d["default_topic"] == "/cam/image_raw" == read_image_pair(p).topic and raw["default"] and not comp["default"]
    assert d["camera_info_topics"] == [] and raw["camera_info"] is None and raw["calibration"] is None


def test_two_streams_are_ambiguous_as_plan_says(tmp_path):
    p = tmp_path / "two.bag"
    with BagWriter(p) as w:
        for i, f in enumerate(gray_frames(3)):
            w.image("/left/image_raw", T0 + i * DT, f, "mono8")
            w.image("/right/image_raw", T0 + i * DT, f, "mono8")
            w.camera_info("/left/camera_info", T0 + i * DT, K, (64, 48))
            w.camera_info("/right/camera_info", T0 + i * DT, K, (64, 48))
            w.write_msg("/chatter", T0 + i * DT, w.ts.types["std_msgs/msg/String"](data="x"))
    d = describe(p)
    assert d["default_topic"] is None and d["default_topic_note"] == "ambiguous: give --topic"
    assert not any(t["default"] for t in d["image_topics"])
    pairs = {c["topic"]: c["image_topics"] for c in d["camera_info_topics"]}
    assert pairs == {"/left/camera_info": ["/left/image_raw"], "/right/camera_info": ["/right/image_raw"]}
    assert d["other_topics"] == [{"topic": "/chatter", "type": "std_msgs/msg/String", "count": 3}]
    assert "plan picks: ambiguous: give --topic" in format_text(d)
    r = run_cli("plan", p, "-o", tmp_path / "x.csv")  # what plan actually does with that bag
    assert r.returncode == 6 and "--topic" in r.stderr


def test_undecodable_encodings_and_one_frame(tmp_path):
    p = tmp_path / "odd.bag"
    with BagWriter(p) as w:
        w.image("/a/image", T0, np.zeros((4, 8), np.uint8), "nv21")
        w.compressed("/b/image/qoi", T0, b"qoif" + bytes(20), "qoi; rgb8")
    d = describe(p)
    a, b = _topic(d, "/a/image"), _topic(d, "/b/image/qoi")
    assert a["decodable"] is False and "unsupported encoding" in a["decode_error"]
    assert b["decodable"] is False and "QOI" in b["decode_error"] and b["codec"] == "qoi"
    assert a["frames"]["index_range"] == [0, 0] and a["rate_hz"] is None
    assert any("one frame only" in n for n in a["notes"])
    one = write_image_bag(tmp_path / "one.bag", gray_frames(1))
    d1 = describe(one)
    assert d1["default_topic"] == "/cam/image_raw" and "1 frame only" in d1["default_topic_note"]


def test_image_and_camera_files(tmp_path):
    img = (np.arange(30 * 40 * 3, dtype=np.uint16).reshape(30, 40, 3) * 7)
    cv2.imwrite(str(tmp_path / "c16.png"), img)
    cv2.imwrite(str(tmp_path / "g.jpg"), np.full((20, 10), 100, np.uint8))
    (tmp_path / "cam.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 510, 240, 0, 0, 1]}\n"
        "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.1, 0.01, 0, 0, 0]}\n")
    a, b, c = (describe(tmp_path / n) for n in ("c16.png", "g.jpg", "cam.yaml"))
    assert (a["kind"], a["format"], a["width"], a["height"], a["channels"], a["bit_depth"]) == ("image", "png", 40, 30, 3, 16)
    assert (b["format"], b["width"], b["height"], b["channels"], b["bit_depth"]) == ("jpeg", 10, 20, 1, 8)
    assert c["kind"] == "camera" and (c["fx"], c["fy"], c["cx"], c["cy"]) == (500, 510, 320, 240)
    assert c["distortion_model"] == "plumb_bob" and c["D"] == [-0.1, 0.01, 0, 0, 0] and (c["width"], c["height"]) == (640, 480)


def test_folder_of_bags_expands_as_batch(tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    write_image_bag(runs / "b.bag", gray_frames(2))
    write_image_bag(runs / "a_mcap", gray_frames(3), kind="mcap")
    (runs / "notes.txt").write_text("x")
    assert expand([runs]) == [str(runs / "a_mcap"), str(runs / "b.bag")]
    r = invoke(runs, "-f", "json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert [(e["path"], e["storage"], e["image_topics"][0]["count"]) for e in doc["inputs"]] == [
        (str(runs / "a_mcap"), "mcap", 3), (str(runs / "b.bag"), "ros1", 2)]


def test_yaml_json_round_trip_and_same_bytes(tmp_path):
    p = write_image_bag(tmp_path / "r_sqlite3", gray_frames(3), kind="sqlite3")
    ys = [invoke(p, "-f", "yaml").stdout for _ in range(2)]
    js = [invoke(p, "--format", "json").stdout for _ in range(2)]
    ts = [invoke(p).stdout for _ in range(2)]
    assert ys[0] == ys[1] and js[0] == js[1] and ts[0] == ts[1]
    doc = yaml.safe_load(ys[0])
    assert doc == json.loads(js[0])
    assert doc["ibvsplan_info"] == 1 and doc["inputs"][0] == json.loads(json.dumps(describe(p)))
    out = tmp_path / "info.yaml"
    r = invoke(p, "-f", "yaml", "-o", out)
    assert r.exit_code == 0 and r.stdout == "" and out.read_text() == ys[0]
    r = invoke("-", input=f"{p}\n\n")  # paths on stdin
    assert r.exit_code == 0 and r.stdout == ts[0]


def test_bad_inputs_one_line_and_exit_code(tmp_path):
    good = write_image_bag(tmp_path / "good.bag", gray_frames(3))
    cut = truncate_copy(good, tmp_path / "cut", 0.5)
    (tmp_path / "notes.txt").write_text("not a bag")
    for args, code, text in (([tmp_path / "missing.bag"], 3, "input not found"),
                             ([tmp_path / "notes.txt"], 3, "not a bag, an image or a camera file"),
                             ([cut], 6, "corrupt or truncated"),
                             ([good, "-o", tmp_path / "no" / "x.txt"], 3, "does not exist")):
        r = run_cli("info", *args)
        assert r.returncode == code, (args, r.stderr)
        (line,) = r.stderr.splitlines()
        assert line.startswith("error: info[") and text in line and r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.bag", "good.bag", "notes.txt"]


def test_several_inputs_go_on_past_a_bad_one(tmp_path):
    good = write_image_bag(tmp_path / "good.bag", gray_frames(3))
    cut = truncate_copy(good, tmp_path / "cut", 0.5)
    r = run_cli("info", tmp_path / "missing.bag", cut, good, "-f", "json")
    assert r.returncode == 1
    errs = r.stderr.splitlines()
    assert len(errs) == 2 and all(e.startswith("error: info[") for e in errs)
    doc = json.loads(r.stdout)
    assert [e["kind"] for e in doc["inputs"]] == ["error", "error", "bag"]
    assert [e.get("exit_code") for e in doc["inputs"]] == [3, 6, None]
    assert doc["inputs"][2]["image_topics"][0]["count"] == 3
    r = run_cli("info", good, tmp_path / "missing.bag")  # text: the good one listed, exit 1
    assert r.returncode == 1 and "path:       " + str(good) in r.stdout and "missing.bag" not in r.stdout


def test_info_help_has_an_example_and_imports_no_heavy_module():
    r = invoke("--help")
    assert r.exit_code == 0 and "Example:" in r.stdout and "ibvsplan info datasets/bags" in r.stdout
    import subprocess
    import sys

    code = ("import sys; from ibvsplan.cli.main import cli; from ibvsplan.cli import info; "
            "print(sorted(m for m in ('cv2', 'rosbags', 'pycolmap', 'scipy', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# ---------------------------------------------------------------------------------------------
# real bags (../shared/data; facts from their READMEs)


def test_shared_generated_bags(shared_data):
    folder = shared_data / "generated_bags"
    ds = {p.rsplit("/", 1)[-1]: describe(p) for p in expand([folder])}
    assert set(ds) == {"franka_eye_in_hand.bag", "franka_eye_in_hand_db3", "rbt_sequence_mcap"}
    for name, storage in (("franka_eye_in_hand.bag", "ros1"), ("franka_eye_in_hand_db3", "sqlite3")):
        d = ds[name]
        assert d["storage"] == storage and d["start_ns"] == 1_700_000_000 * 10**9
        raw, comp = _topic(d, "/camera/image_raw"), _topic(d, "/camera/image_raw/compressed")
        assert raw["count"] == comp["count"] == 8 and raw["encodings"] == ["mono8"] and comp["codec"] == "png"
        assert d["default_topic"] == "/camera/image_raw" == read_image_pair(folder / name).topic
        (ci,) = d["camera_info_topics"]
        assert ci["calibrated"] and ci["distortion_model"] == "plumb_bob" and not any(ci["D"])
    m = ds["rbt_sequence_mcap"]
    assert m["storage"] == "mcap" and [t["topic"] for t in m["image_topics"]] == ["/camera/color/image_raw/compressed"]
    assert m["image_topics"][0]["count"] == 25 and m["default_topic"] == "/camera/color/image_raw/compressed"
    assert m["camera_info_topics"][0]["topic"] == "/camera/color/camera_info"


def test_shared_spot_bags(shared_data):
    d = shared_data / "ctu_vras_spot_bags"
    raw = describe(d / "image_transport_codecs" / "raw.bag")
    got = sorted((t["encodings"][0], t["width"], t["height"], t["count"]) for t in raw["image_topics"])
    assert got == [("16UC1", 424, 240, 1), ("mono8", 224, 171, 1), ("mono8", 640, 480, 1), ("rgb8", 640, 480, 1)]
    assert raw["camera_info_topics"] == [] and raw["default_topic"] is None
    assert raw["default_topic_note"] == "ambiguous: give --topic"
    comp = describe(d / "image_transport_codecs" / "compressed.bag")
    assert any("jpeg compressed" in t["encodings"][0] for t in comp["image_topics"])
    assert all(t["decodable"] for t in comp["image_topics"])
    for bag, why in ((d / "image_transport_codecs" / "compressedDepth.bag", "compressedDepth"),
                     (d / "qoi_image_transport" / "compressed.bag", "QOI")):
        (t,) = describe(bag)["image_topics"]
        assert t["decodable"] is False and why in t["decode_error"]


# --- ibvsplan's own files (issue 20: a plan was listed as a "camera file ... image size: not given") --------


def test_a_yaml_plan_is_described_as_a_plan(tmp_path):
    from ibvsplan.core.planner import plan
    from ibvsplan.io.plan_file import write_plan
    from ibvsplan.synthetic import paper_replica

    sc = paper_replica()
    p = plan(sc.geometry(), algorithm="b", samples=31, margin=sc.margins, duration=5.0)
    write_plan(p, tmp_path / "plan.yaml")
    d = describe(tmp_path / "plan.yaml")
    assert d["kind"] == "plan" and d["algorithm"] == "b"
    assert (d["samples"], d["points"], d["width"], d["height"]) == (31, 8, 640, 480)
    assert d["visible"] is p.visible and d["min_clearance_px"] == pytest.approx(p.min_clearance_px)
    assert d["theta_deg"] == pytest.approx(sc.rotation_deg, abs=0.05) and d["duration_s"] == pytest.approx(5.0)
    assert d["margins"] == {"left": 100.0, "right": 100.0, "top": 100.0, "bottom": 50.0}
    r = invoke(tmp_path / "plan.yaml")
    assert r.exit_code == 0, r.stderr
    assert "kind:       plan (algorithm b)" in r.stdout and "31 x 8 points, image 640x480, 5 s" in r.stdout
    assert f"visible:    yes, min FOV clearance {p.min_clearance_px:.2f} px (margins 100,100,100,50 px)" in r.stdout
    assert "camera file" not in r.stdout and "not given" not in r.stdout


def test_a_geometry_file_is_described_as_a_geometry(tmp_path):
    import dataclasses

    from ibvsplan.io.geometry_file import save_geometry
    from ibvsplan.synthetic import paper_replica

    sc = paper_replica()
    g = sc.geometry(zeta=1.0)
    save_geometry(dataclasses.replace(g, K=None), tmp_path / "bare.yaml")
    est = {"features": "sift", "matches": 40, "inliers": 38, "route": "essential", "method": "self-calibrated",
           "focal_source": "self-calibration"}
    save_geometry(dataclasses.replace(g, K=sc.K, meta={"estimation": est}), tmp_path / "est.yaml")
    bare = describe(tmp_path / "bare.yaml")
    assert bare["kind"] == "geometry" and (bare["points"], bare["width"], bare["height"]) == (8, 640, 480)
    assert bare["theta_deg"] == pytest.approx(sc.rotation_deg, abs=1e-6)  # G's angle is the scene's rotation
    assert bare["K"] is None and bare["calibration"] is None and bare["route"] is None
    d = describe(tmp_path / "est.yaml")
    assert (d["route"], d["method"], d["calibration"], d["matches"], d["inliers"]) == \
        ("essential", "self-calibrated", "self-calibration", 40, 38)
    assert (d["fx"], d["cx"]) == (pytest.approx(sc.K[0, 0]), pytest.approx(sc.K[0, 2]))
    text = format_text(d)
    assert "kind:       geometry (8 points, image 640x480" in text and f"theta {sc.rotation_deg:.2f} deg" in text
    assert "route:      essential (self-calibrated)" in text and "calibration: self-calibration: fx" in text
    assert "sift, 40 matches, 38 inliers" in text
    assert "calibration: none" in format_text(bare)
