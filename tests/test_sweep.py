"""Defects found by the user-eye sweep of the released tool over ../shared/data, each pinned by a test that
failed before its fix.  Real-data tests skip when ../shared/data is absent (``shared_data`` fixture)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ibvsplan.estimation.twoview import estimate_two_view, rotation_angle_deg


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


def _near_and_far_scene(seed: int):
    """A table with relief at 0.5-1 m and a room at 2.5-6 m, seen from two poses 3.7 cm and 2 deg apart: the
    far points are 70-170 baselines away (OpenCV's recoverPose caps its cheirality count at 50)."""
    import cv2

    rng = np.random.default_rng(seed)
    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    n_near, n_far = 120, 240
    m = n_near + n_far
    uv = rng.uniform([20, 20], [620, 460], (m, 2))
    Z = np.r_[rng.uniform(0.5, 1.0, n_near), rng.uniform(2.5, 6.0, n_far)]
    X0 = (np.c_[uv, np.ones(m)] @ np.linalg.inv(K).T) * Z[:, None]
    axis = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    R, _ = cv2.Rodrigues(np.radians(2.0) * axis)
    t = np.array([0.035, 0.01, 0.005])
    X1 = (X0 - t) @ R  # x0 = R x1 + t
    q = X1 @ K.T
    p0 = uv + rng.normal(0, 0.3, (m, 2))
    p1 = q[:, :2] / q[:, 2:] + rng.normal(0, 0.3, (m, 2))
    return p0, p1, K, R, t


@pytest.mark.parametrize("seed", [0, 3])
def test_short_baseline_far_points_count_as_essential_inliers(seed):
    """Before: recoverPose's default depth cap (50 baselines) dropped the 240 far inliers, the homography then
    'explained' more than 85 % of the 120 left and the scene with relief was decomposed as a plane: translation
    direction 5-24 deg off.  Now every E inlier counts and the essential matrix is kept."""
    p0, p1, K, R, t = _near_and_far_scene(seed)
    r = estimate_two_view(p0, p1, K)
    assert r.model == "essential", r.warnings
    assert r.num_inliers_E >= 0.95 * p0.shape[0]
    assert rotation_angle_deg(r.R_0_from_1.T @ R) < 0.1
    assert _angle_deg(r.t_0_from_1, t) < 2.0


def test_rbt_short_baseline_is_not_decomposed_as_a_plane(shared_data):
    """ViSP RGB-D tabletop, frames 0 -> 20 (2.1 deg, 3.5 cm, scene at 0.9 m and a far room), K known.
    Before: 112 of 422 E inliers counted, homography model, rotation 3.9 deg off (more than the motion), translation
    103 deg off, no warning.  Now: essential matrix, 1.3 deg (SIFT+E on these frames is no better)."""
    from ibvsplan.io.camera_file import load_camera
    from ibvsplan.io.images import read_gray
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import estimate_geometry

    d = shared_data / "visp_rbt_sequence"
    if not (d / "color_image_0020.png").exists():
        pytest.skip("visp_rbt_sequence frames absent")
    grid = json.loads((d / "apriltag_data.json").read_text())["grid"]
    M = np.array(grid[0], float).reshape(4, 4) @ np.linalg.inv(np.array(grid[20], float).reshape(4, 4))
    geom, rep = estimate_geometry(read_gray(d / "color_image_0000.png"), read_gray(d / "color_image_0020.png"),
                                  EstimationOptions(camera=load_camera(d / "camera.xml"), features="sift"))  # (auto: the tag board)
    assert rep.model == "essential"
    R = np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K
    assert rotation_angle_deg(R.T @ M[:3, :3]) < 2.0


def test_self_calibrated_focal_is_not_used_for_a_plane(monkeypatch):
    """A plane's homography does not determine the focal; pycolmap does not always flag the plane (few matches)
    and returns a focal anyway.  Before: that focal was used ('self-calibrated', no warning).  Then: the coarse
    guess with its warning, the same as when pycolmap flags the plane; since the trust sweep that guess is itself
    checked (its rotation depends on the focal here: refused, exit 5), and the message names the guess, not the
    solver's 300 px.  Simulated by a solver that always returns a (wrong) focal on a rendered planar scene."""
    from ibvsplan.errors import EstimationError
    from ibvsplan.estimation import calibration
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import estimate_geometry
    from ibvsplan.synthetic_images import render_pair

    monkeypatch.setattr(calibration, "self_calibrate_focal",
                        lambda *a, **k: calibration.FocalEstimate(300.0, "ok", "UNCALIBRATED", 100))
    p = render_pair("planar", "general")
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(p.img0, p.img1, EstimationOptions(points=8))
    guess = calibration.COARSE_FOCAL_FACTOR * max(p.image_size)
    assert "focal is not observable" in ei.value.what and f"coarse guess {guess:.0f} px" in ei.value.what


def test_visp_chessboard_sift_without_calibration_does_not_self_calibrate_on_the_plane(shared_data):
    """ViSP franka eye-in-hand 2 -> 3, SIFT, no --camera: 34 matches on the board, pycolmap gave f = 257 px (true
    608) and the plan was 8.7 deg off with no calibration warning.  Then the coarse guess, and its warning; since the
    trust sweep the guess is refused (the board's rotation depends on the focal; exit 5), never the 257 px."""
    from ibvsplan.errors import EstimationError
    from ibvsplan.io.images import read_gray
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import estimate_geometry

    d = shared_data / "visp_franka_eye_in_hand"
    if not d.is_dir():
        pytest.skip("visp_franka_eye_in_hand absent")
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(read_gray(d / "franka_image-2.png"), read_gray(d / "franka_image-3.png"),
                          EstimationOptions(features="sift"))
    assert "focal is not observable" in ei.value.what and "coarse guess 768 px" in ei.value.what


def test_visp_json_camera_is_read(tmp_path, shared_data):
    """The ViSP RGB-D set ships its intrinsics as cam.json (vpCameraParameters JSON) beside camera.xml.  Before:
    '--camera cam.json' was refused (exit 3, 'no camera_matrix').  Now: the same K and size as camera.xml."""
    from ibvsplan.io.camera_file import load_camera

    d = shared_data / "visp_rbt_sequence"
    if not (d / "cam.json").exists():
        pytest.skip("visp_rbt_sequence/cam.json absent")
    a, b = load_camera(d / "cam.json"), load_camera(d / "camera.xml")
    np.testing.assert_array_equal(a.K, b.K)
    assert a.image_size == b.image_size == (640, 480) and not a.has_distortion


def test_visp_json_camera_models(tmp_path):
    from ibvsplan.errors import InputError
    from ibvsplan.io.camera_file import load_camera

    p = tmp_path / "cam.json"
    p.write_text(json.dumps({"model": "perspectiveProjWithDistortion", "px": 600.0, "py": 601.0, "u0": 320.0,
                             "v0": 240.0, "kud": -0.1, "kdu": 0.1}))
    cam = load_camera(p)
    np.testing.assert_array_equal(cam.K, [[600, 0, 320], [0, 601, 240], [0, 0, 1]])
    assert cam.has_distortion and cam.image_size is None
    p.write_text(json.dumps({"model": "perspectiveProjWithoutDistortion", "px": 600, "py": 600, "u0": 320, "v0": 240,
                             "kud": -0.1}))
    assert not load_camera(p).has_distortion  # kud belongs to the distortion model only
    p.write_text(json.dumps({"model": "kannalaBrandtDistortion", "px": 600, "py": 600, "u0": 320, "v0": 240}))
    with pytest.raises(InputError, match="fisheye"):
        load_camera(p)
    p.write_text(json.dumps({"px": "abc", "py": 600, "u0": 320, "v0": 240}))
    with pytest.raises(InputError, match="not a number"):
        load_camera(p)
    p.write_text(json.dumps({"fx": 600}))
    with pytest.raises(InputError) as e:
        load_camera(p)
    assert "ViSP" in e.value.hint


def test_select_point_error_lists_the_planned_ids():
    """estimate keeps a subset of the detections, so the ids of a plan are not 0..m-1 (a chessboard plan keeps
    e.g. c2, c6, ...): before, a wrong --select-point said only 'neither a point index nor a point id'."""
    import dataclasses

    from ibvsplan.core.planner import plan
    from ibvsplan.errors import GeometryError
    from ibvsplan.synthetic import paper_replica

    geom = paper_replica().geometry()
    geom = dataclasses.replace(geom, ids=tuple(f"c{3 * i}" for i in range(geom.m)))
    for bad in ("c22", 99):
        with pytest.raises(GeometryError) as e:
            plan(geom, "b", samples=11, select_point=bad)
        assert e.value.hint is not None and "c0, c3, c6" in e.value.hint and f"0..{geom.m - 1}" in e.value.hint
    assert plan(geom, "b", samples=11, select_point="c3").T == 11


def test_render_of_a_non_plan_says_what_to_give(tmp_path):
    """Before: `render image.png` answered 'name the output *.csv, *.yaml or -', about an *input*."""
    import subprocess
    import sys

    img = tmp_path / "goal.png"
    img.write_bytes(b"\x89PNG\r\n\x1a\n")
    r = subprocess.run([sys.executable, "-m", "ibvsplan.cli.main", "render", str(img)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 3
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: render[") and "written by `ibvsplan plan`" in lines[0]
    assert "name the output" not in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["goal.png"]


@pytest.mark.parametrize("command", ["plan", "estimate"])
def test_missing_output_folder_is_refused_before_the_estimation(tmp_path, monkeypatch, command):
    """Before: `plan a.png b.png -o nodir/p.yaml` ran the whole estimation (seconds on big images) and only then
    said that nodir does not exist."""
    from click.testing import CliRunner

    import ibvsplan.pipeline
    from ibvsplan.cli.main import cli

    def must_not_run(*a, **k):
        raise AssertionError("the estimation ran")

    monkeypatch.setattr(ibvsplan.pipeline, "geometry_from_inputs", must_not_run)
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    a.write_bytes(b"x")
    b.write_bytes(b"x")
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(cli, [command, str(a), str(b), "-o", "nodir/p.yaml"])
    assert r.exit_code == 3, r.output
    assert "output directory 'nodir' does not exist" in r.output and "the estimation ran" not in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]


def test_simulate_labels_every_stderr_line(tmp_path):
    """Before: 'simulate: ...', 'warning: a: ...', 'error: ...' (no input named), unlike plan/estimate/render."""
    from click.testing import CliRunner

    from ibvsplan.cli.main import cli

    r = CliRunner().invoke(cli, ["simulate", "-a", "a", "--no-fig8", "--no-baseline", "-n", "11"])
    assert r.exit_code == 0, r.output
    err = [ln for ln in r.stderr.splitlines() if ln]
    assert err and all(ln.startswith(("simulate[replica]: ", "warning: simulate[replica]: ")) for ln in err), err
    r = CliRunner().invoke(cli, ["simulate", "--geometry", str(tmp_path / "none.yaml")])
    assert r.exit_code == 3
    assert r.stderr.strip().splitlines() == [f"error: simulate[{tmp_path / 'none.yaml'}]: geometry file not found "
                                             f"[{tmp_path / 'none.yaml'}]; check the path"]
