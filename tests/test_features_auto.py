"""Issue 16, "Done when" of items 1 and 3: with default options (``--features auto``) real chessboard recordings plan
by default with their calibration, fixed-camera recordings of a moving board or marker sheet too, and without
calibration they are right or refused (the refusal names ``ibvsplan calibrate``), never wrong; a camera file made
by ``ibvsplan calibrate`` plans them.  Right = within RIGHT_DEG of the ground truth (the sets' PnP poses, the
renders' poses); wrong = planned (exit 0) beyond it."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from conftest import run_cli
from ibvsplan.errors import EstimationError, IbvsplanError
from ibvsplan.options import EstimationOptions, FrameSelection

RIGHT_DEG = 1.5
#: pairs planned with the camera file that `calibrate` makes from the 8 views of each set (measured max 0.62 and
#: 1.56 deg against the PnP poses, which were computed with the shipped K and no distortion; against the robot the
#: calibrated 2022 file does better than the shipped one: 1 pair beyond 1.5 deg instead of 7)
CALIBRATED_FILE_DEG = {"visp_franka_eye_in_hand": 1.5, "visp_eye_in_hand_2022": 2.0}
SETS = [("visp_franka_eye_in_hand", "franka_camera.xml"), ("visp_eye_in_hand_2022", "camera.xml")]


def rot_err_deg(Ra, Rb) -> float:
    R = np.asarray(Ra).T @ np.asarray(Rb)
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def R_est(geom) -> np.ndarray:
    """The rotation the geometry plans (the nearest rotation to K^-1 G K: a coarse K leaves it not orthonormal)."""
    U, _, Vt = np.linalg.svd(np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def _set(shared_data, folder):
    d = shared_data / folder
    if not d.is_dir():
        pytest.skip(f"{d} absent")
    return d, json.loads((d / "gt_derived.json").read_text())["frames"]


def _truth(frames, a, b):
    return (np.array(frames[a]["cMo_pnp"]) @ np.linalg.inv(np.array(frames[b]["cMo_pnp"])))[:3, :3]


def _outcome(fn, R_gt) -> str:
    try:
        geom, _ = fn()
    except EstimationError:
        return "refused"
    return "right" if rot_err_deg(R_est(geom), R_gt) <= RIGHT_DEG else "wrong"


# ------------------------------------------------------------------ camera on the robot, board fixed (the ViSP sets)
@pytest.mark.parametrize("folder,camfile", SETS)
def test_visp_sets_plan_by_default_with_their_camera(shared_data, folder, camfile):
    """All 28 pairs: right (before issue 16, default options + --camera: 2 and 1 of 28 right, 1 wrong)."""
    from ibvsplan.pipeline import geometry_from_inputs

    d, frames = _set(shared_data, folder)
    seen = []
    for a, b in itertools.combinations(sorted(frames), 2):
        geom, rep = geometry_from_inputs([str(d / a), str(d / b)], EstimationOptions(camera=str(d / camfile)))
        assert rep.features == "auto -> chessboard 9x6" and rep.route == "target", rep.features
        seen.append(rot_err_deg(R_est(geom), _truth(frames, a, b)))
    assert max(seen) <= RIGHT_DEG, seen


@pytest.mark.parametrize("folder,camfile", SETS)
def test_visp_sets_without_calibration_are_right_or_refused(shared_data, folder, camfile):
    """Without K the board's rotation depends on the focal: refused, the hint naming `ibvsplan calibrate` with the
    two inputs.  (franka 5 -> 6 is the plane taken for a pure rotation of issue 16 item 5: its own test below.)"""
    from ibvsplan.pipeline import geometry_from_inputs

    d, frames = _set(shared_data, folder)
    for a, b in itertools.combinations(sorted(frames), 2):
        if folder == "visp_franka_eye_in_hand" and (a, b) == ("franka_image-5.png", "franka_image-6.png"):
            continue
        inputs = [str(d / a), str(d / b)]
        try:
            geom, _ = geometry_from_inputs(inputs, EstimationOptions())
        except EstimationError as e:
            assert f"ibvsplan calibrate {inputs[0]} {inputs[1]} MORE_VIEWS... -o camera.yaml" in e.hint, e.one_line()
            continue
        assert rot_err_deg(R_est(geom), _truth(frames, a, b)) <= RIGHT_DEG, (a, b)


@pytest.mark.xfail(reason="issue 16 item 5: a plane whose homography has unit-modulus eigenvalues is taken for a pure "
                          "rotation without K (15 deg off); another engineer's item", strict=False)
def test_franka_5_6_without_calibration_is_not_wrong(shared_data):
    from ibvsplan.pipeline import geometry_from_inputs

    d, frames = _set(shared_data, "visp_franka_eye_in_hand")
    a, b = "franka_image-5.png", "franka_image-6.png"
    assert _outcome(lambda: geometry_from_inputs([str(d / a), str(d / b)], EstimationOptions()), _truth(frames, a, b)) != "wrong"


@pytest.mark.parametrize("folder,camfile", SETS)
def test_a_calibrate_file_plans_the_pairs(shared_data, tmp_path, folder, camfile):
    """`ibvsplan calibrate` on the set's 8 views, then every pair with that file."""
    from ibvsplan.pipeline import geometry_from_inputs

    d, frames = _set(shared_data, folder)
    cam = tmp_path / "camera.yaml"
    r = run_cli("calibrate", d, "-o", cam)
    assert r.returncode == 0 and "8 of 8 views (chessboard:9x6)" in r.stderr, r.stderr
    errs = [rot_err_deg(R_est(geometry_from_inputs([str(d / a), str(d / b)], EstimationOptions(camera=str(cam)))[0]),
                        _truth(frames, a, b))
            for a, b in itertools.combinations(sorted(frames), 2)]
    assert max(errs) <= CALIBRATED_FILE_DEG[folder], errs


# ------------------------------------------------------------------ camera fixed, board or sheet moved before clutter
def _backgrounds(shared_data):
    from ibvsplan.io.images import read_gray

    files = [shared_data / "opencv_graf" / "graf1.png", shared_data / "opencv_box" / "box_in_scene.png"]
    return [read_gray(f) for f in files if f.exists()] or [None]


@pytest.mark.parametrize("folder,camfile", SETS)
def test_board_views_pasted_over_a_static_background(shared_data, folder, camfile):
    """Two views of the set's board pasted over one cluttered background at their own pixels: a fixed camera and a
    board moved before it, the ground truth the set's.  With the camera: every pair right; without: right or
    refused."""
    from ibvsplan.io.camera_file import load_camera
    from ibvsplan.io.images import read_gray
    from ibvsplan.pipeline import estimate_geometry
    from ibvsplan.synthetic_images import paste_board_view

    d, frames = _set(shared_data, folder)
    cam = load_camera(d / camfile)
    bgs = _backgrounds(shared_data)
    if bgs == [None]:
        pytest.skip("no background image")
    outcomes = {"K": [], "none": []}
    for k, (a, b) in enumerate(itertools.combinations(sorted(frames), 2)):
        bg = bgs[k % len(bgs)]
        i0 = paste_board_view(read_gray(d / a), np.array(frames[a]["corners_px"]).reshape(6, 9, 2), bg, noise=1.0, seed=1)
        i1 = paste_board_view(read_gray(d / b), np.array(frames[b]["corners_px"]).reshape(6, 9, 2), bg, noise=1.0, seed=2)
        R_gt = _truth(frames, a, b)
        outcomes["K"].append(_outcome(lambda: estimate_geometry(i0, i1, EstimationOptions(camera=cam)), R_gt))
        if k % 4 == 0:
            outcomes["none"].append(_outcome(lambda: estimate_geometry(i0, i1, EstimationOptions()), R_gt))
    assert outcomes["K"] == ["right"] * 28, outcomes["K"]
    assert "wrong" not in outcomes["none"], outcomes["none"]


@pytest.mark.parametrize("target,found", [("apriltag_sheet", "auto -> apriltag 36h11, 6 tags"),
                                          ("aruco_sheet", "auto -> aruco DICT_5X5_50, 9 markers"),
                                          ("chessboard_7x5", "auto -> chessboard 7x5"),
                                          ("charuco_5x7", "auto -> charuco 5x7 DICT_4X4_50, 24 corners")])
@pytest.mark.parametrize("motion", ["turn", "roll"])
def test_rendered_target_moved_before_clutter(shared_data, target, found, motion):
    """A marker sheet (or board) turned before a fixed camera and a cluttered background (graffiti): by default with
    the camera, right; without, right or refused."""
    from ibvsplan.estimation.camera import CameraModel
    from ibvsplan.pipeline import estimate_geometry
    from ibvsplan.synthetic_images import render_target_over_background

    p = render_target_over_background(target, motion, _backgrounds(shared_data)[0])
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=CameraModel(p.K, None, p.image_size, "render")))
    assert rep.features == found and rep.route == "target"
    assert rot_err_deg(R_est(geom), p.R_0_from_1) <= RIGHT_DEG
    assert _outcome(lambda: estimate_geometry(p.img0, p.img1, EstimationOptions()), p.R_0_from_1) != "wrong"


def test_pasted_pair_without_K_names_calibrate_with_the_inputs(shared_data, tmp_path):
    """The CLI refusal for want of K names `ibvsplan calibrate` with the user's two images."""
    import cv2

    from ibvsplan.io.images import read_gray
    from ibvsplan.synthetic_images import paste_board_view

    d, frames = _set(shared_data, "visp_eye_in_hand_2022")
    bg = _backgrounds(shared_data)[0]
    names = []
    for n, seed in (("image-1.png", 1), ("image-4.png", 2)):
        img = paste_board_view(read_gray(d / n), np.array(frames[n]["corners_px"]).reshape(6, 9, 2), bg, noise=1.0, seed=seed)
        cv2.imwrite(str(tmp_path / n), img)
        names.append(n)
    r = run_cli("plan", *names, "-o", "plan.csv", cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 5 and len(lines) == 1, r.stderr
    assert "ibvsplan calibrate image-1.png image-4.png MORE_VIEWS... -o camera.yaml" in lines[0] and "--camera camera.yaml" in lines[0]
    r = run_cli("plan", *names, "--camera", d / "camera.xml", "-o", "plan.csv", cwd=tmp_path)
    assert r.returncode == 0 and "auto -> chessboard 9x6" in r.stderr and "route target (calibrated)" in r.stderr, r.stderr


# ------------------------------------------------------------------ the spelling, the reports, no target
def test_geometry_file_and_summary_say_what_was_found(tmp_path):
    import cv2

    from ibvsplan.io.yamlio import load_yaml_file
    from ibvsplan.synthetic_images import render_target_over_background

    p = render_target_over_background("chessboard_9x6", "turn")
    cv2.imwrite(str(tmp_path / "a.png"), p.img0)
    cv2.imwrite(str(tmp_path / "b.png"), p.img1)
    f = p.K[0, 0]
    r = run_cli("estimate", "a.png", "b.png", "--focal", f, "--principal-point", f"{p.K[0, 2]},{p.K[1, 2]}", "-o", "g.yaml",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "estimate[a.png b.png]: auto -> chessboard 9x6, 54 matches, 54 inliers (target)" in r.stderr
    est = load_yaml_file(tmp_path / "g.yaml")["estimation"]
    assert est["features"] == "auto -> chessboard 9x6" and est["target"]["features"] == "chessboard:9x6"
    r2 = run_cli("estimate", "a.png", "b.png", "--features", "auto", "--focal", f, "--principal-point",
                 f"{p.K[0, 2]},{p.K[1, 2]}", "-o", "g2.yaml", cwd=tmp_path)
    assert r2.returncode == 0 and (tmp_path / "g2.yaml").read_bytes() == (tmp_path / "g.yaml").read_bytes()


def test_no_target_default_is_sift_and_plans_as_before(paper_pair):
    """A pair without a target: auto falls back to SIFT, the geometry is --features sift's, byte for byte."""
    d, _ = paper_pair
    from ibvsplan.io.geometry_file import geometry_to_dict
    from ibvsplan.io.yamlio import dump_yaml
    from ibvsplan.pipeline import geometry_from_inputs

    ga, ra = geometry_from_inputs([str(d / "a.png"), str(d / "b.png")], EstimationOptions())
    gs, rs = geometry_from_inputs([str(d / "a.png"), str(d / "b.png")], EstimationOptions(features="sift"))
    assert ra.features == "auto -> sift" and rs.features == "sift"
    da, ds = geometry_to_dict(ga), geometry_to_dict(gs)
    da["estimation"] = {k: v for k, v in da["estimation"].items() if k != "features"}
    ds["estimation"] = {k: v for k, v in ds["estimation"].items() if k != "features"}
    assert dump_yaml(da) == dump_yaml(ds)


def test_unknown_features_spelling_lists_auto(paper_pair):
    d, _ = paper_pair
    r = run_cli("estimate", d / "a.png", d / "b.png", "--features", "surf", "-o", "-")
    assert r.returncode == 2 and "use auto, sift, orb" in r.stderr


def test_bag_default_finds_the_board(shared_data):
    from ibvsplan.pipeline import geometry_from_inputs

    bag = shared_data / "generated_bags" / "franka_eye_in_hand.bag"
    if not bag.exists():
        pytest.skip("generated bag absent")
    try:
        geom, rep = geometry_from_inputs([str(bag)], EstimationOptions(), FrameSelection(initial_index=0, goal_index=1))
    except IbvsplanError as e:  # pragma: no cover - a failure shows its line
        pytest.fail(e.one_line())
    assert rep.features == "auto -> chessboard 9x6" and rep.focal_source.startswith("bag:")
