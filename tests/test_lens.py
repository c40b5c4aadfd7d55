"""Lens distortion (issue 8 item 1): the numpy OpenCV model, its valid region, and margins kept in raw pixels.

Ground truth: cv2.projectPoints / cv2.undistortPoints for the model; exact synthetic correspondences and a
ray-cast render through the issue's lens for the pipeline.  A plan written in raw pixels must keep the
requested margin from the raw image border, and every reported clearance must be in those pixels.
"""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
import yaml

from ibvsplan.core.lens import jacobian_det
from ibvsplan.estimation.camera import CameraModel
from ibvsplan.types import FOV, Camera

CLI = [sys.executable, "-m", "ibvsplan.cli.main"]
SIZE = (640, 480)
#: the issue's ROS camera_info: plumb_bob on 640x480, fx = fy = 535, centred.  Its polynomial folds over
#: (r_d(r) peaks at r = 0.98) before the sensor corners: those raw pixels are imaged by no ray.
ISSUE_K = np.array([[535.0, 0, 319.5], [0, 535.0, 239.5], [0, 0, 1]])
ISSUE_D = [-0.169, -0.112, 0.0, 0.0, 0.0]
MODELS = {  # every coefficient count OpenCV accepts, strong barrel and pincushion
    "issue_plumb_bob": ISSUE_D,
    "four": [-0.12, 0.03, 0.0008, -0.0005],
    "strong_barrel": [-0.42, 0.18, 0.0, 0.0, -0.03],
    "pincushion": [0.25, 0.12, 0.0, 0.0, 0.0],
    "rational_8": [1.2, 0.3, 0.0005, -0.0003, 0.01, 1.55, 0.6, 0.05],
    "thin_prism_12": [-0.2, 0.05, 0.001, -0.001, 0.0, 0.0, 0.0, 0.0, 0.002, -0.001, 0.0015, 0.0005],
    "tilted_14": [-0.2, 0.05, 0.001, -0.001, 0.01, 0.0, 0.0, 0.0, 0.002, -0.001, 0.0015, 0.0005, 0.01, -0.008],
}
ROUNDTRIP_TOL_PX = 1e-6
CV2_AGREE_TOL_PX = 1e-4


def raw_border_distance(p_px, size=SIZE):
    """Distance (px) of raw pixels (..., 2) to the nearest sensor border (pixel centres 0 .. W-1, 0 .. H-1)."""
    W, H = size
    u, v = p_px[..., 0], p_px[..., 1]
    return np.minimum(np.minimum(u, W - 1 - u), np.minimum(v, H - 1 - v))


def _rect_border(f: FOV, n=2000):
    u, v = np.linspace(f.u_min, f.u_max, n), np.linspace(f.v_min, f.v_max, n)
    return np.concatenate([np.c_[u, np.full(n, f.v_min)], np.c_[u, np.full(n, f.v_max)],
                           np.c_[np.full(n, f.u_min), v], np.c_[np.full(n, f.u_max), v]])


@pytest.mark.parametrize("name", sorted(MODELS))
def test_numpy_model_matches_opencv(name):
    import cv2

    d = np.array(MODELS[name])
    rng = np.random.default_rng(3)
    X = np.c_[rng.uniform(-0.6, 0.6, (400, 2)), np.ones(400)]
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), ISSUE_K, d)
    ideal = X[:, :2] @ ISSUE_K[:2, :2].T + ISSUE_K[:2, 2]
    lens = Camera(ISSUE_K, d, SIZE)
    assert np.abs(lens.distort_px(ideal) - ref.reshape(-1, 2)).max() < 1e-9
    # the inverse: every raw pixel of the sensor either undistorts exactly or is flagged (never a wrong point)
    raw = rng.uniform([0, 0], [SIZE[0] - 1, SIZE[1] - 1], (3000, 2))
    und = lens.undistort_px(raw)
    ok = np.isfinite(und).all(axis=1)  # rows without a valid inverse are NaN
    assert np.isnan(und[~ok]).all() and np.isfinite(und[ok]).all()
    assert np.abs(lens.distort_px(und[ok]) - raw[ok]).max() < ROUNDTRIP_TOL_PX
    assert (jacobian_det(lens.normalize(und[ok]), d) > 0).all()
    # OpenCV's iterative undistortion (with termination criteria) agrees wherever it converged itself
    cv = cv2.undistortPoints(raw.reshape(-1, 1, 2), ISSUE_K, d, None, ISSUE_K,
                             criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-15)).reshape(-1, 2)
    cv_ok = ok & (np.abs(lens.distort_px(cv) - raw).max(axis=1) < 1e-7)
    assert cv_ok.sum() > 0.5 * ok.sum()
    assert np.abs(cv[cv_ok] - und[cv_ok]).max() < CV2_AGREE_TOL_PX
    if name == "issue_plumb_bob":  # the sensor corners lie beyond the fold; the border midpoints do not
        corners = np.array([[0, 0], [639, 0], [0, 479], [639, 479]], float)
        assert np.isnan(lens.undistort_px(corners)).all()
        assert np.isfinite(lens.undistort_px(np.array([[0, 239.5], [319.5, 0]]))).all()
    else:
        assert ok.all()


@pytest.mark.parametrize("name", sorted(MODELS))
def test_ideal_fov_is_finite_inside_the_sensor_and_tight(name):
    lens = Camera(ISSUE_K, MODELS[name], SIZE)
    for raw in (lens.sensor_fov, FOV(20, 619, 30, 459)):
        f = lens.ideal_fov(raw)
        assert np.isfinite(f.as_tuple()).all()
        q = lens.distort_px(_rect_border(f))
        assert raw.clearance(q).min() >= 0  # the whole re-distorted rectangle lies inside
        gu, gv = np.meshgrid(np.linspace(f.u_min, f.u_max, 40), np.linspace(f.v_min, f.v_max, 40))
        assert (jacobian_det(lens.normalize(np.c_[gu.ravel(), gv.ravel()]), lens.dist) > 0).all()  # one-to-one
        # maximal: pushing any side out by 0.5 px leaves the raw rectangle (or passes the fold)
        for k in range(4):
            r = list(f.as_tuple())
            r[k] += 0.5 if k % 2 else -0.5
            b = _rect_border(FOV(*r))
            assert raw.clearance(lens.distort_px(b)).min() < 0 or (jacobian_det(lens.normalize(b), lens.dist) <= 0).any(), (name, k)


def test_camera_model_has_no_nan_fov_for_the_issue_lens():
    cam = CameraModel(ISSUE_K, ISSUE_D, SIZE, "camera_info")
    u_min, u_max, v_min, v_max = cam.undistorted_fov()
    assert np.isfinite([u_min, u_max, v_min, v_max]).all() and u_min < 0 < 639 < u_max  # barrel: ideal extends out
    assert np.isnan(cam.undistort_px(np.array([[0.0, 0.0]]))).all()


def test_lens_model_needs_no_cv2():
    code = """
import sys
import numpy as np
from ibvsplan.estimation.camera import CameraModel
cam = CameraModel(np.array([[535.0, 0, 319.5], [0, 535, 239.5], [0, 0, 1]]), [-0.169, -0.112, 0, 0, 0], (640, 480), "t")
p = cam.undistort_px(cam.distort_px(np.array([[100.0, 100.0]])))
f = cam.undistorted_fov()
print(sorted(m for m in sys.modules if m.split(".")[0] == "cv2"))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


# ---------------------------------------------------------------------------------------- pipeline


def _exact_matches(K, dist, motion="paper", n=300, seed=0):
    """Raw (distorted) correspondences of random points on a box, for the render's motion; only points
    on the valid part of the sensor in both views."""
    from ibvsplan.synthetic import look_at, project
    from ibvsplan.synthetic_images import MOTIONS

    (e0, t0, r0), (e1, t1, r1) = MOTIONS[motion]
    cMo_0, cMo_1 = look_at(e0, t0, roll_rad=np.radians(r0)), look_at(e1, t1, roll_rad=np.radians(r1))
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-0.22, 0.22, n), rng.uniform(-0.17, 0.17, n), rng.uniform(-0.1, 0.1, n)]
    lens = Camera(K, dist, SIZE)
    p0, _ = project(K, cMo_0, X)
    p1, _ = project(K, cMo_1, X)
    q0, q1 = lens.distort_px(p0), lens.distort_px(p1)
    ok0, ok1 = np.isfinite(lens.undistort_px(q0)).all(1), np.isfinite(lens.undistort_px(q1)).all(1)
    keep = ok0 & ok1 & (raw_border_distance(q0) > 1) & (raw_border_distance(q1) > 1)
    return q0[keep], q1[keep]


@pytest.mark.parametrize("dist", [[-0.25, 0.08, 0, 0, 0], [0.15, 0.05, 0, 0, 0], ISSUE_D])
@pytest.mark.parametrize("margin", ["20", "40,10,30,25"])
def test_raw_plan_keeps_the_margin_from_the_raw_border(dist, margin):
    """Before: barrel 17.2 px for a 20 px margin (reported clearance 5.9), pincushion reported NOT visible (-10.4)."""
    import ibvsplan
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import estimate_geometry, plan_to_output_pixels
    from ibvsplan.types import Margins

    K = np.array([[560.0, 0, 322.5], [0, 560.0, 237.5], [0, 0, 1]])
    q0, q1 = _exact_matches(K, dist)
    blank = np.zeros((SIZE[1], SIZE[0]), np.uint8)
    geom, rep = estimate_geometry(blank, blank,
                                  EstimationOptions(camera=CameraModel(K, dist, SIZE, "t"), matches=(q0, q1),
                                                    points=12))
    assert rep.pixels == "undistorted"
    plan = ibvsplan.plan(geom, algorithm="cmin", margin=margin)
    out = plan_to_output_pixels(plan, geom)
    m = Margins.parse(margin)
    raw = out.p_px
    W, H = SIZE
    per_side = np.array([raw[..., 0].min() - m.left, W - 1 - m.right - raw[..., 0].max(),
                         raw[..., 1].min() - m.top, H - 1 - m.bottom - raw[..., 1].max()])
    relaxed = any("relaxed" in w for w in plan.warnings)
    if not relaxed:
        assert per_side.min() >= -1e-6, per_side  # the promise, in the pixels that are written
        assert out.fov == FOV.from_image_size(*SIZE).shrink(m)
    assert out.info["pixels"] == "raw" and out.fov_full == FOV.from_image_size(*SIZE)
    # the reported clearance is the raw one
    assert out.min_clearance_px == pytest.approx(float(out.fov.clearance(raw).min()))
    assert out.visible
    # end points are the measured raw pixels
    assert np.abs(raw[0] - CameraModel(K, dist, SIZE, "t").distort_px(geom.p0_px)).max() < 1e-9


@pytest.fixture(scope="module")
def issue_render(tmp_path_factory):
    """The issue's camera_info (plumb_bob, D = -0.169, -0.112) and a ray-cast pair through that lens."""
    import cv2

    from ibvsplan.synthetic_images import render_pair

    d = tmp_path_factory.mktemp("lens")
    p = render_pair("two_plane", "paper", focal_px=535.0, dist=ISSUE_D)
    cv2.imwrite(str(d / "a.png"), p.img0)
    cv2.imwrite(str(d / "b.png"), p.img1)
    (d / "camera_info.yaml").write_text(yaml.safe_dump({
        "image_width": 640, "image_height": 480, "camera_name": "issue8",
        "camera_matrix": {"rows": 3, "cols": 3, "data": p.K.ravel().tolist()},
        "distortion_model": "plumb_bob", "distortion_coefficients": {"rows": 1, "cols": 5, "data": ISSUE_D}}))
    return d, p


def _run(*args):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True, timeout=300)


def test_issue_lens_plans_from_images_and_geometry_in_raw_pixels(tmp_path, issue_render):
    """Before: `error: fov bounds must be finite numbers` (exit 4)."""
    d, p = issue_render
    plan_yaml, plan_csv, geo, plan2_csv = tmp_path / "p.yaml", tmp_path / "p.csv", tmp_path / "g.yaml", tmp_path / "p2.csv"
    r = _run("plan", d / "a.png", d / "b.png", "--camera", d / "camera_info.yaml", "-o", plan_yaml)
    assert r.returncode == 0, r.stderr
    assert "Warning" not in r.stderr and "Traceback" not in r.stderr
    y = yaml.safe_load(plan_yaml.read_text())
    assert y["info"]["pixels"] == "raw" and y["fov_full"] == {"u_min": 0.0, "u_max": 639.0, "v_min": 0.0, "v_max": 479.0}
    raw = np.stack([np.array(y["u"]), np.array(y["v"])], axis=-1)
    fov = FOV(**y["fov"])
    assert y["min_clearance_px"] == pytest.approx(float(fov.clearance(raw).min()), abs=1e-9)
    assert y["visible"] and y["min_clearance_px"] >= -1e-6
    assert raw_border_distance(raw).min() >= min(fov.u_min, 639 - fov.u_max, fov.v_min, 479 - fov.v_max) - 1e-6
    summary = [ln for ln in r.stderr.splitlines() if ln.startswith("plan[") and ": algorithm " in ln][0]
    assert f"min FOV clearance {max(y['min_clearance_px'], 0.0):.2f} px" in summary
    # the same plan through a geometry file (meta.camera carries K and dist), without cv2
    assert _run("estimate", d / "a.png", d / "b.png", "--camera", d / "camera_info.yaml", "-o", geo).returncode == 0
    g = yaml.safe_load(geo.read_text())
    assert g["pixels"] == "undistorted" and g["camera"]["dist"] == ISSUE_D and np.isfinite(list(g["fov"].values())).all()
    assert _run("plan", d / "a.png", d / "b.png", "--camera", d / "camera_info.yaml", "-o", plan_csv).returncode == 0
    code = f"""
import sys
from ibvsplan.cli.main import cli
try:
    cli(["plan", "--geometry", {str(geo)!r}, "-o", {str(plan2_csv)!r}], prog_name="ibvsplan")
except SystemExit as e:
    assert not e.code, e.code
print(",".join(sorted(m for m in sys.modules if m.split(".")[0] in ("cv2", "pycolmap", "rosbags") or m.startswith("scipy.optimize"))))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""
    assert plan2_csv.read_bytes() == plan_csv.read_bytes()
    rows = list(csv.DictReader(plan_csv.read_text().splitlines()))
    uv = np.array([[float(x["u"]), float(x["v"])] for x in rows])
    assert raw_border_distance(uv).min() >= min(fov.u_min, 639 - fov.u_max, fov.v_min, 479 - fov.v_max) - 1e-5


def test_issue_lens_estimate_is_accurate(issue_render):
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import estimate_geometry

    _, p = issue_render
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=CameraModel(p.K, ISSUE_D, SIZE, "t"), points="all"))
    R = np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K
    err = np.degrees(np.arccos(np.clip((np.trace(R.T @ p.R_0_from_1) - 1) / 2, -1, 1)))
    assert rep.inliers > 500 and err < 0.1
    # every kept point undistorts onto the true ray: its true depth exists (it is on the scene)
    assert np.isfinite(p.true_depth0(geom.p0_px)).all()


def test_visp_kud_camera_file_plans_in_raw_pixels(tmp_path):
    """ViSP camera.xml with kud (vpXmlParserCamera's documented example, 640x480): kud is OpenCV's k1."""
    import ibvsplan
    from ibvsplan.io.camera_file import load_camera
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import estimate_geometry, plan_to_output_pixels

    xml = tmp_path / "camera.xml"
    xml.write_text("""<?xml version="1.0"?>
<root>
  <camera>
    <name>Camera</name>
    <image_width>640</image_width>
    <image_height>480</image_height>
    <model>
      <type>perspectiveProjWithoutDistortion</type>
      <px>1129.0</px> <py>1130.6</py> <u0>317.9</u0> <v0>229.1</v0>
    </model>
    <model>
      <type>perspectiveProjWithDistortion</type>
      <px>1089.9</px> <py>1090.1</py> <u0>326.1</u0> <v0>230.5</v0>
      <kud>-0.196</kud> <kdu>0.204</kdu>
    </model>
  </camera>
</root>
""")
    cam = load_camera(xml)
    assert cam.fx == 1089.9 and np.allclose(cam.dist, [-0.196, 0, 0, 0, 0]) and cam.image_size == SIZE
    # ViSP's model: u = u0 + px x (1 + kud r^2)
    x = np.array([[0.2, -0.15]])
    r2 = (x ** 2).sum()
    visp = np.array([326.1 + 1089.9 * 0.2 * (1 - 0.196 * r2), 230.5 + 1090.1 * -0.15 * (1 - 0.196 * r2)])
    assert np.allclose(cam.distort_px(x @ cam.K[:2, :2].T + cam.K[:2, 2]), visp, atol=1e-9)
    q0, q1 = _exact_matches(cam.K, cam.dist, motion="general")
    blank = np.zeros((480, 640), np.uint8)
    geom, _ = estimate_geometry(blank, blank, EstimationOptions(camera=cam, matches=(q0, q1), points=12))
    out = plan_to_output_pixels(ibvsplan.plan(geom, margin=20), geom)
    assert out.visible and raw_border_distance(out.p_px).min() >= 20 - 1e-6


def test_batch_summary_clearance_is_in_raw_pixels(tmp_path):
    """A bag whose CameraInfo has the issue's plumb_bob distortion: the batch row's visible / min_clearance_px
    are those of the raw plan that is written (before: the undistorted FOV's numbers against raw pixels)."""
    from ibvsplan import batch as B
    from ibvsplan.io.bag_writer import BagWriter
    from ibvsplan.io.plan_file import read_plan
    from ibvsplan.synthetic_images import render_pair
    from ibvsplan.types import Margins

    pair = render_pair("two_plane", "paper", size=(320, 240), focal_px=267.5, dist=ISSUE_D)
    bag = tmp_path / "lens.bag"
    t0 = 1_700_000_000 * 10**9
    with BagWriter(bag) as w:
        for i, im in enumerate([pair.img0, pair.img1]):
            w.image("/cam/image_raw", t0 + i * 10**8, im, "mono8")
            w.camera_info("/cam/camera_info", t0 + i * 10**8, pair.K, (320, 240), ISSUE_D)
    row = B.process_bag(str(bag), str(tmp_path), {}, {"samples": 21, "margin": 10})
    csv_path, yaml_path = B.outputs_for(str(bag), tmp_path)
    plan = read_plan(yaml_path)
    rows = list(csv.DictReader(csv_path.read_text().splitlines()))
    uv = np.array([[float(x["u"]), float(x["v"])] for x in rows]).reshape(plan.T, plan.m, 2)
    assert np.allclose(uv, plan.p_px, atol=1e-5)
    sensor = FOV.from_image_size(320, 240)
    assert plan.info["pixels"] == "raw" and plan.fov_full == sensor
    assert row["min_clearance_px"] == pytest.approx(float(plan.fov.clearance(uv).min()), abs=1e-5)
    assert row["visible"] is True
    if plan.fov == sensor.shrink(Margins.parse(10)):  # not relaxed for end points: the 10 px promise holds
        assert raw_border_distance(uv, (320, 240)).min() >= 10 - 1e-5


@pytest.mark.parametrize("camera,needle", [
    ({"K": [[1, 2], [3, 4]], "dist": [0.1, 0, 0, 0, 0]}, "camera matrix must be a finite 3x3 matrix"),
    ({"dist": [0.1, 0.2, 0.3]}, "3 distortion coefficients (OpenCV takes 4, 5, 8, 12 or 14)"),
    ({"dist": ["a", 0, 0, 0, 0]}, "distortion coefficients are not numeric"),
    ({"K": [[500, 0, 320], [0, 500, 240], [0, 0, 1]]}, "K and camera.K differ"),
    ({"dist": [-5.0, 0, 0, 0, 0]}, "fold"),
    (None, "the camera (K, dist, image_size) is missing"),
])
def test_bad_lens_in_a_geometry_file_is_one_error_line(tmp_path, camera, needle):
    from ibvsplan.io.geometry_file import geometry_to_dict
    from ibvsplan.io.yamlio import dump_yaml
    from ibvsplan.synthetic import paper_replica

    d = geometry_to_dict(paper_replica().geometry())
    d["pixels"], d["output_pixels"] = "undistorted", "raw"
    if camera is not None:
        cam = {"K": np.asarray(d["K"]).tolist(), "dist": ISSUE_D, "image_size": list(d["image_size"])}
        cam.update(camera)
        d["camera"] = cam
    g = tmp_path / "g.yaml"
    g.write_text(dump_yaml(d))  # a malformed camera is refused on loading: written here as a hand-edited file
    out = tmp_path / "p.csv"
    r = _run("plan", "--geometry", g, "-o", out)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 4 and len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.stderr
    assert not out.exists()
