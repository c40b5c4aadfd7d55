"""Issue 16 item 3: ``ibvsplan calibrate INPUT... -o camera.yaml`` (estimation.intrinsics, io.views, the camera_info
writer of io.camera_file, cli/calibrate.py), on rendered views with a known camera and on the ViSP sets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_cli

# rendered views (10, 15-40 deg tilts): focal within this of the truth (measured +0.27 % chessboard, -0.7 % ChArUco)
RENDER_FOCAL_TOL = 0.01
# the ViSP sets against their shipped intrinsics: measured -1.1 % (franka) and -1.3 / -1.5 % (2022) with every model
# tried (none, k1, k1 k2, k1 k2 p1 p2, rational: -0.6 .. -2 %); the shipped files come from another session (the
# 8 views give f +-0.15-0.4 %), so 1 % is out of reach: see docs/accuracy.md
VISP_FOCAL_TOL = 0.02


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    """10 rendered views of a 9x6 chessboard with lens distortion, as PNG files; (folder, K, dist)."""
    import cv2

    from ibvsplan.synthetic_images import calibration_views

    d = tmp_path_factory.mktemp("calib_views")
    dist = np.array([-0.12, 0.05, 0.0, 0.0, 0.0])
    imgs, K, _ = calibration_views("chessboard_9x6", 10, dist=dist)
    for i, im in enumerate(imgs):
        cv2.imwrite(str(d / f"view_{i:02d}.png"), im)
    return d, K, dist


def test_calibrate_rendered_views(views):
    from ibvsplan.estimation.intrinsics import calibrate_views
    from ibvsplan.io.images import read_gray

    d, K, dist = views
    cal = calibrate_views([(p.name, read_gray(p)) for p in sorted(d.glob("*.png"))])
    assert cal.target == "chessboard:9x6" and len(cal.used) == 10 and cal.rms_px < 0.5
    assert abs(cal.K[0, 0] / K[0, 0] - 1) < RENDER_FOCAL_TOL and abs(cal.K[1, 1] / K[1, 1] - 1) < RENDER_FOCAL_TOL
    assert np.linalg.norm(cal.K[:2, 2] - K[:2, 2]) < 5.0
    # the lens: the model maps the image corners where the true one does (within a pixel)
    corners = np.array([[0.0, 0.0], [639.0, 479.0], [639.0, 0.0], [0.0, 479.0]])
    from ibvsplan.estimation.camera import CameraModel

    true, est = CameraModel(K, dist, (640, 480), "t"), CameraModel(cal.K, cal.dist, (640, 480), "e")
    assert np.max(np.linalg.norm(true.normalize(corners) - est.normalize(corners), axis=1)) * K[0, 0] < 3.0


def test_calibrate_rendered_charuco_views():
    from ibvsplan.estimation.intrinsics import calibrate_views
    from ibvsplan.synthetic_images import calibration_views

    imgs, K, _ = calibration_views("charuco_5x7", 10)
    cal = calibrate_views([(f"v{i}", im) for i, im in enumerate(imgs)])
    assert cal.target == "charuco:5x7:DICT_4X4_50" and len(cal.used) == 10
    assert abs(cal.K[0, 0] / K[0, 0] - 1) < RENDER_FOCAL_TOL


def test_square_size_does_not_change_K(views):
    from ibvsplan.estimation.intrinsics import calibrate_views
    from ibvsplan.io.images import read_gray

    d, _, _ = views
    imgs = [(p.name, read_gray(p)) for p in sorted(d.glob("*.png"))]
    a, b = calibrate_views(imgs), calibrate_views(imgs, square_m=0.025)
    assert np.allclose(a.K, b.K, rtol=1e-6) and np.allclose(a.dist, b.dist, atol=1e-6)


def test_refusals_name_the_dropped_views(views):
    from ibvsplan.errors import EstimationError, InputError
    from ibvsplan.estimation.intrinsics import calibrate_views
    from ibvsplan.io.images import read_gray
    from ibvsplan.synthetic_images import render_pair

    d, _, _ = views
    imgs = [(p.name, read_gray(p)) for p in sorted(d.glob("*.png"))]
    blank = render_pair("two_plane", "general").img0
    with pytest.raises(EstimationError) as ei:
        calibrate_views(imgs[:2] + [("texture.png", blank)] * 3, "chessboard:9x6")
    assert ei.value.exit_code == 5 and "only 2 of 5 views" in ei.value.what
    assert "texture.png: no complete 9x6 chessboard found" in ei.value.what
    with pytest.raises(InputError):
        calibrate_views(imgs, "apriltag:36h11")          # markers alone do not calibrate
    with pytest.raises(InputError):
        calibrate_views(imgs[:3] + [("small", blank[:100, :100])])


def test_camera_file_round_trip_and_same_bytes(tmp_path):
    from ibvsplan.io.camera_file import camera_info_yaml, load_camera, write_camera_info

    K = np.array([[600.764591, 0, 324.2063], [0, 600.62, 245.678], [0, 0, 1]])
    D = np.array([0.0661, 0.0419, 0.0, 0.0, 0.0])
    write_camera_info(tmp_path / "c.yaml", K, D, (640, 480), comment="test")
    cam = load_camera(tmp_path / "c.yaml")
    assert np.allclose(cam.K, K, rtol=1e-8) and np.allclose(cam.dist, D) and cam.image_size == (640, 480)
    assert (tmp_path / "c.yaml").read_text() == camera_info_yaml(K, D, (640, 480), comment="test")
    assert "distortion_model: plumb_bob" in (tmp_path / "c.yaml").read_text()


def test_cli_calibrate_folder_and_plan_with_it(views, tmp_path):
    """The command on a folder: the file --camera reads, the summary line on stderr, the same bytes twice; a
    rendered pair of that camera plans with it."""
    from ibvsplan.io.camera_file import load_camera

    d, K, _ = views
    out = tmp_path / "camera.yaml"
    r = run_cli("calibrate", d, "-o", out)
    assert r.returncode == 0, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("calibrate[") and "10 of 10 views (chessboard:9x6)" in line and "RMS" in line and f"-> {out}" in line
    cam = load_camera(out)
    assert abs(cam.fx / K[0, 0] - 1) < RENDER_FOCAL_TOL
    first = out.read_bytes()
    r = run_cli("calibrate", *sorted(d.glob("*.png")), "-o", out, "--square", "0.03")
    assert r.returncode == 0 and out.read_bytes() == first    # the square size changes nothing


def test_cli_calibrate_a_bag(views, tmp_path):
    import cv2

    from _bagkit import write_image_bag

    d, K, _ = views
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(d.glob("*.png"))]
    bag = write_image_bag(tmp_path / "calib.bag", frames, camera_info=False, kind="ros1")
    r = run_cli("calibrate", bag, "--topic", "/cam/image_raw", "-o", tmp_path / "cam.yaml")
    assert r.returncode == 0, r.stderr
    assert "10 of 10 views" in r.stderr


@pytest.mark.parametrize("args,code,text", [
    (["MISSING.png", "-o", "c.yaml"], 3, "view not found"),
    (["empty_dir", "-o", "c.yaml"], 3, "holds no image files"),
    (["v0.png", "v1.png", "v2.png", "-o", "c.yaml"], 5, "only 3 of 3 views"),
    (["v0.png", "v1.png", "v2.png", "v3.png", "--features", "apriltag:36h11", "-o", "c.yaml"], 2, "markers alone"),
    (["v0.png", "v1.png", "v2.png", "v3.png", "-o", "v0.png"], 2, "also an input"),
    (["v0.png", "v1.png", "v2.png", "v3.png", "-o", "nodir/c.yaml"], 3, "does not exist"),
    (["v0.png", "v1.png", "v2.png", "v3.png", "--topic", "/cam", "-o", "c.yaml"], 2, "--topic"),
])
def test_cli_calibrate_bad_input(views, tmp_path, args, code, text):
    import shutil

    d, _, _ = views
    for i in range(4):
        shutil.copy(d / f"view_{i:02d}.png", tmp_path / f"v{i}.png")
    (tmp_path / "empty_dir").mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    r = run_cli("calibrate", *args, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == code, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == before      # nothing written


@pytest.mark.parametrize("folder,camfile", [("visp_franka_eye_in_hand", "franka_camera.xml"),
                                            ("visp_eye_in_hand_2022", "camera.xml")])
def test_calibrate_visp_sets_against_their_intrinsics(shared_data, folder, camfile):
    from ibvsplan.estimation.intrinsics import calibrate_views
    from ibvsplan.io.camera_file import load_camera
    from ibvsplan.io.images import read_gray

    d = shared_data / folder
    if not d.is_dir():
        pytest.skip(f"{d} absent")
    shipped = load_camera(d / camfile).K
    cal = calibrate_views([(p.name, read_gray(p)) for p in sorted(d.glob("*.png"))])
    assert cal.target == "chessboard:9x6" and len(cal.used) == 8 and cal.rms_px < 1.0
    assert abs(cal.K[0, 0] / shipped[0, 0] - 1) < VISP_FOCAL_TOL and abs(cal.K[1, 1] / shipped[1, 1] - 1) < VISP_FOCAL_TOL
    assert np.linalg.norm(cal.K[:2, 2] - shipped[:2, 2]) < 10.0
    assert json.loads((d / "gt_derived.json").read_text())["chessboard"][:2] == [9, 6]
