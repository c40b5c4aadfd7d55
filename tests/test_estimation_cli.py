"""`ibvsplan estimate` / `plan INITIAL GOAL` end to end (subprocesses), file readers, bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from conftest import run_cli as run
from ibvsplan.errors import InputError


def one_error_line(r):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    return lines[0]


def test_estimate_writes_geometry_and_plan_reads_it(tmp_path, paper_pair):
    d, p = paper_pair
    out = tmp_path / "g.yaml"
    r = run("estimate", d / "a.png", d / "b.png", "-o", out, "--points", "10")
    assert r.returncode == 0, r.stderr
    assert "inliers" in r.stderr and r.stdout == ""
    g = yaml.safe_load(out.read_text())
    assert len(g["p0"]) == 10 and len(g["ids"]) == 10
    assert g["estimation"]["focal_source"] == "self-calibration"
    assert g["K"][0][0] == pytest.approx(p.K[0, 0], rel=0.01)
    plan = tmp_path / "p.csv"
    r = run("plan", "--geometry", out, "-o", plan)
    assert r.returncode == 0, r.stderr
    assert plan.read_text().splitlines()[0].startswith("tau,point")


def test_plan_directly_from_images(tmp_path, paper_pair):
    d, _ = paper_pair
    out = tmp_path / "p.csv"
    r = run("plan", d / "a.png", d / "b.png", "--features", "orb", "-o", out)
    assert r.returncode == 0, r.stderr
    assert out.exists()


def test_estimate_with_camera_file_and_matches_file(tmp_path, paper_pair):
    d, p = paper_pair
    cam = tmp_path / "cam.yaml"
    cam.write_text(yaml.safe_dump({
        "image_width": 640, "image_height": 480, "camera_name": "synthetic",
        "camera_matrix": {"rows": 3, "cols": 3, "data": p.K.ravel().tolist()},
        "distortion_model": "plumb_bob", "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0, 0, 0, 0, 0]},
    }))
    from ibvsplan.synthetic import project

    rng = np.random.default_rng(1)
    X = np.c_[rng.uniform(-0.08, 0.08, 30), rng.uniform(-0.06, 0.06, 30), -0.08 * (rng.random(30) < 0.5)]
    p0, _ = project(p.K, p.cMo_0, X)
    p1, _ = project(p.K, p.cMo_1, X)
    m = tmp_path / "m.csv"
    m.write_text("id,u0,v0,u1,v1\n" + "".join(f"P{i},{a[0]},{a[1]},{b[0]},{b[1]}\n" for i, (a, b) in enumerate(zip(p0, p1))))
    out = tmp_path / "g.yaml"
    r = run("estimate", d / "a.png", d / "b.png", "--camera", cam, "--matches", m, "--points", "all", "-o", out)
    assert r.returncode == 0, r.stderr
    g = yaml.safe_load(out.read_text())
    assert g["estimation"]["focal_source"].startswith("file:") and len(g["p0"]) == 30
    assert set(g["ids"]) == {f"P{i}" for i in range(30)}


@pytest.mark.parametrize("case,code,needle", [
    ("missing", 3, "not found"),
    ("unreadable", 3, "not a readable image"),
    ("sizes", 3, "different sizes"),
    ("blank", 5, "keypoints"),
    ("features", 2, "unknown feature"),
    ("chessboard", 5, "no 9x6 chessboard"),
    ("points", 2, "--points"),
    ("roi", 2, "ROI"),
    ("camera", 3, "camera file not found"),
    ("matches", 5, "correspondences"),
])
def test_bad_input_one_line_exit_code_nothing_written(tmp_path, paper_pair, case, code, needle):
    d, _ = paper_pair
    a, b = d / "a.png", d / "b.png"
    extra = []
    if case == "missing":
        b = d / "nope.png"
    elif case == "unreadable":
        b = d / "text.png"
    elif case == "sizes":
        b = d / "small.png"
    elif case == "blank":
        a = b = d / "blank.png"
    elif case == "features":
        extra = ["--features", "akaze"]
    elif case == "chessboard":
        extra = ["--features", "chessboard:9x6"]
    elif case == "points":
        extra = ["--points", "two"]
    elif case == "roi":
        extra = ["--roi", "1,2,3"]
    elif case == "camera":
        extra = ["--camera", tmp_path / "none.yaml"]
    elif case == "matches":
        m = tmp_path / "m.csv"
        m.write_text("u0,v0,u1,v1\n10,10,12,12\n20,20,22,22\n30,35,31,36\n")
        extra = ["--matches", m]
    out = tmp_path / "g.yaml"
    for cmd in ("estimate", "plan"):
        r = run(cmd, a, b, *extra, "-o", out)
        assert r.returncode == code, (cmd, r.returncode, r.stderr)
        assert needle in one_error_line(r)
        assert not out.exists()


def test_estimate_help_has_example():
    r = run("estimate", "--help")
    assert r.returncode == 0 and "Example:" in r.stdout and "--features" in r.stdout


def test_estimation_options_import_only_click():
    code = ("import sys; import ibvsplan.cli._estimation_options, ibvsplan.cli.estimate; "
            "bad=[m for m in ('cv2','pycolmap','scipy','rosbags','numpy') if m in sys.modules]; print(bad)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr


# ------------------------------------------------------------------ file readers

def test_camera_file_formats(tmp_path):
    import cv2

    from ibvsplan.io.camera_file import load_camera

    K = np.array([[500.0, 0, 319.5], [0, 502.0, 241.0], [0, 0, 1]])
    D = np.array([-0.2, 0.05, 0.001, -0.001, 0.0])
    ros = tmp_path / "ros.yaml"
    ros.write_text(yaml.safe_dump({"image_width": 640, "image_height": 480,
                                   "camera_matrix": {"rows": 3, "cols": 3, "data": K.ravel().tolist()},
                                   "distortion_model": "plumb_bob",
                                   "distortion_coefficients": {"rows": 1, "cols": 5, "data": D.tolist()}}))
    for suffix in (".yaml", ".xml"):
        f = tmp_path / f"cv{suffix}"
        fs = cv2.FileStorage(str(f), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", K)
        fs.write("distortion_coefficients", D.reshape(1, 5))
        fs.release()
        c = load_camera(f)
        assert np.allclose(c.K, K) and np.allclose(c.dist, D) and c.image_size == (640, 480)
    c = load_camera(ros)
    assert np.allclose(c.K, K) and np.allclose(c.dist, D) and c.image_size == (640, 480) and c.source.startswith("file:")
    visp = tmp_path / "camera.xml"
    visp.write_text("""<?xml version="1.0"?><root><camera><name>Camera</name><image_width>640</image_width>
      <image_height>480</image_height><model><type>perspectiveProjWithoutDistortion</type><px>600</px><py>601</py>
      <u0>320</u0><v0>240</v0></model><model><type>perspectiveProjWithDistortion</type><px>605</px><py>606</py>
      <u0>321</u0><v0>241</v0><kud>-0.1</kud><kdu>0.1</kdu></model></camera></root>""")
    c = load_camera(visp)
    assert c.fx == 605 and c.cy == 241 and np.allclose(c.dist, [-0.1, 0, 0, 0, 0])
    bad = tmp_path / "bad.yaml"
    bad.write_text("foo: 1\n")
    with pytest.raises(InputError, match="camera_matrix"):
        load_camera(bad)
    fish = tmp_path / "fish.yaml"
    fish.write_text(yaml.safe_dump({"camera_matrix": {"rows": 3, "cols": 3, "data": K.ravel().tolist()},
                                    "distortion_model": "equidistant", "distortion_coefficients": {"rows": 1, "cols": 4, "data": [0.1, 0, 0, 0]}}))
    with pytest.raises(InputError, match="fisheye"):
        load_camera(fish)


MBT_CONFIG = """<?xml version="1.0"?>
<conf>
  <ecm>
    <mask><size>5</size><nb_mask>180</nb_mask></mask>
    <range><tracking>8</tracking></range>
  </ecm>
  <klt><max_features>300</max_features><window_size>5</window_size></klt>
  <camera>
    <u0>325.66776</u0>
    <v0>243.69727</v0>
    <px>839.21470</px>
    <py>839.44555</py>
  </camera>
  <face><angle_appear>70</angle_appear><angle_disappear>80</angle_disappear></face>
</conf>
"""


def test_visp_tracker_config_camera(tmp_path, paper_pair):
    """ViSP model-based tracker config (vpMbtXmlGenericParser: <conf><camera> with u0, v0, px, py, no <model>)."""
    from ibvsplan.io.camera_file import load_camera

    f = tmp_path / "teabox.xml"
    f.write_text(MBT_CONFIG)
    c = load_camera(f)
    assert np.allclose(c.K, [[839.2147, 0, 325.66776], [0, 839.44555, 243.69727], [0, 0, 1]])
    assert c.dist is None and c.image_size is None and c.source == f"file:{f}"
    # and the vpXmlParserCamera layout still reads its <model> (both spellings side by side)
    both = tmp_path / "camera.xml"
    both.write_text("<?xml version=\"1.0\"?><root><camera><name>C</name><image_width>640</image_width>"
                    "<image_height>480</image_height><model><type>perspectiveProjWithoutDistortion</type>"
                    "<px>600</px><py>601</py><u0>320</u0><v0>240</v0></model></camera></root>")
    assert load_camera(both).fx == 600 and load_camera(both).image_size == (640, 480)
    bad = tmp_path / "bad.xml"
    bad.write_text(MBT_CONFIG.replace("<py>839.44555</py>", ""))
    with pytest.raises(InputError, match="lacks <py>"):
        load_camera(bad)
    # from the command line, on the rendered pair (its K differs: the result only has to run with this K)
    d, _ = paper_pair
    out = tmp_path / "g.yaml"
    r = run("estimate", d / "a.png", d / "b.png", "--camera", f, "-o", out)
    assert r.returncode == 0, r.stderr
    assert yaml.safe_load(out.read_text())["estimation"]["focal_px"] == pytest.approx(839.2147)
    r = run("estimate", d / "a.png", d / "b.png", "--camera", bad, "-o", tmp_path / "g2.yaml")
    assert r.returncode == 3 and "ViSP tracker XML <camera> lacks <py>" in one_error_line(r)
    assert not (tmp_path / "g2.yaml").exists()


def test_camera_undistort_roundtrip():
    from ibvsplan.estimation.camera import CameraModel

    cam = CameraModel(np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), [-0.3, 0.1, 0.001, 0.001, 0], (640, 480), "t")
    rng = np.random.default_rng(0)
    raw = rng.uniform([0, 0], [639, 479], (200, 2))
    assert np.abs(cam.distort_px(cam.undistort_px(raw)) - raw).max() < 1e-6
    u_min, u_max, v_min, v_max = cam.undistorted_fov()
    assert u_min < u_max and v_min < v_max


def test_matches_file_errors(tmp_path):
    from ibvsplan.io.matches_file import load_matches

    f = tmp_path / "m.csv"
    f.write_text("x,y\n1,2\n")
    with pytest.raises(InputError, match="lacks column"):
        load_matches(f)
    f.write_text("u0,v0,u1,v1\n1,2,3\n")
    with pytest.raises(InputError, match="row 2"):
        load_matches(f)
    f.write_text("u0,v0,u1,v1,id\n1,2,3,4,a\n5,6,7,8,a\n")
    with pytest.raises(InputError, match="duplicate"):
        load_matches(f)
    f.write_text("# comment\nu0,v0,u1,v1\n1,2,3,4\n5,6,7,8\n")
    p0, p1, ids = load_matches(f)
    assert p0.shape == (2, 2) and ids == ["0", "1"]


def test_read_gray_colour_and_16bit(tmp_path):
    import cv2

    from ibvsplan.io.images import read_gray

    c = np.zeros((20, 30, 3), np.uint8)
    c[..., 2] = 200
    cv2.imwrite(str(tmp_path / "c.png"), c)
    g = read_gray(tmp_path / "c.png")
    assert g.shape == (20, 30) and g.dtype == np.uint8 and abs(int(g[0, 0]) - 60) <= 1
    cv2.imwrite(str(tmp_path / "w.png"), np.full((20, 30), 65535, np.uint16))
    assert read_gray(tmp_path / "w.png").max() == 255
    with pytest.raises(InputError, match="directory"):
        read_gray(tmp_path)


def test_mask_per_image(tmp_path, paper_pair):
    import cv2

    d, _ = paper_pair
    m = np.zeros((480, 640), np.uint8)
    m[100:400, 150:500] = 255
    cv2.imwrite(str(tmp_path / "m.png"), m)
    out = tmp_path / "g.yaml"
    # --focal: the masked region is one plane, whose rotation depends on a focal the views do not determine
    r = run("estimate", d / "a.png", d / "b.png", "--mask", tmp_path / "m.png", "--mask", tmp_path / "m.png", "--points", "all",
            "--focal", "704", "-o", out)
    assert r.returncode == 0, r.stderr
    p0 = np.array(yaml.safe_load(out.read_text())["p0"])
    assert p0[:, 0].min() >= 149 and p0[:, 0].max() <= 500 and p0[:, 1].min() >= 99 and p0[:, 1].max() <= 400


def test_estimate_output_is_deterministic(tmp_path, paper_pair):
    d, _ = paper_pair
    outs = []
    for k in range(2):
        out = tmp_path / f"g{k}.yaml"
        r = run("estimate", d / "a.png", d / "b.png", "-o", out)
        assert r.returncode == 0, r.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert b"timings_s" not in outs[0]


def test_plan_with_distortion_is_written_in_raw_pixels(tmp_path):
    import csv

    import cv2

    from ibvsplan.estimation.camera import CameraModel
    from ibvsplan.synthetic_images import render_pair

    dist = [-0.25, 0.08, 0.0, 0.0, 0.0]
    p = render_pair("two_plane", "general", dist=dist)
    cv2.imwrite(str(tmp_path / "a.png"), p.img0)
    cv2.imwrite(str(tmp_path / "b.png"), p.img1)
    cam = tmp_path / "cam.yaml"
    cam.write_text(yaml.safe_dump({"image_width": 640, "image_height": 480,
                                   "camera_matrix": {"rows": 3, "cols": 3, "data": p.K.ravel().tolist()},
                                   "distortion_model": "plumb_bob",
                                   "distortion_coefficients": {"rows": 1, "cols": 5, "data": dist}}))
    g = tmp_path / "g.yaml"
    assert run("estimate", tmp_path / "a.png", tmp_path / "b.png", "--camera", cam, "-o", g).returncode == 0
    geo = yaml.safe_load(g.read_text())
    assert geo["pixels"] == "undistorted" and geo["output_pixels"] == "raw" and "fov" in geo
    out = tmp_path / "p.csv"
    r = run("plan", tmp_path / "a.png", tmp_path / "b.png", "--camera", cam, "-o", out)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.read_text().splitlines()))
    first = np.array([[float(x["u"]), float(x["v"])] for x in rows if float(x["tau"]) == 0.0])
    raw_expected = CameraModel(p.K, dist, (640, 480), "t").distort_px(np.array(geo["p0"]))
    assert np.allclose(first, raw_expected, atol=1e-4)


def test_motion_option_and_geometry_file_keys(tmp_path):
    """`--motion` is an option of estimate/plan; the decision, the method and the evidence are in the file;
    competing motions are one error line, exit 5, nothing written."""
    import cv2

    from ibvsplan.synthetic_images import render_moving_object_pair

    one, two = render_moving_object_pair("one"), render_moving_object_pair("two")
    for name, p in (("one", one), ("two", two)):
        cv2.imwrite(str(tmp_path / f"{name}0.png"), p.img0)
        cv2.imwrite(str(tmp_path / f"{name}1.png"), p.img1)
    out = tmp_path / "g.yaml"
    # without K the moving object (a plane) is refused: its rotation depends on the focal, which a plane does not fix
    r = run("estimate", tmp_path / "one0.png", tmp_path / "one1.png", "-o", out)
    assert r.returncode == 5 and "focal is not observable" in one_error_line(r) and not out.exists()
    focal = ("--focal", f"{one.K[0, 0]:g}")
    r = run("estimate", tmp_path / "one0.png", tmp_path / "one1.png", *focal, "-o", out)
    assert r.returncode == 0, r.stderr
    assert sum(ln.startswith("warning:") and "motion: " in ln for ln in r.stderr.splitlines()) == 1
    g = yaml.safe_load(out.read_text())["estimation"]
    assert g["motion"]["mode"] == "auto" and g["motion"]["decision"] == "moving"
    assert {s["label"] for s in g["motion"]["sets"]} >= {"static", "moving-1"}
    assert g["method"] == "calibrated" and g["depths"] == "observable"
    assert g["evidence"]["inliers"] >= 12 and g["evidence"]["log10_nfa"] < 0
    r = run("estimate", tmp_path / "one0.png", tmp_path / "one1.png", "--motion", "all", *focal, "-o", out)
    assert r.returncode == 0 and yaml.safe_load(out.read_text())["estimation"]["motion"]["decision"] == "all"
    out2 = tmp_path / "g2.yaml"
    for cmd in ("estimate", "plan"):
        r = run(cmd, tmp_path / "two0.png", tmp_path / "two1.png", "-o", out2)
        assert r.returncode == 5, r.stderr
        assert "--roi" in one_error_line(r) and "compete" in r.stderr
        assert not out2.exists()
    r = run("estimate", "--help")
    assert "--motion" in r.stdout and "auto|all|moving" in r.stdout.replace("[", "").replace("]", "").replace(" ", "")
