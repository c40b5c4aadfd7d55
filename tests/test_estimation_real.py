"""Image front end on real images from ../shared/data (skipped when absent).  Errors: docs/accuracy.md."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ibvsplan.errors import EstimationError
from ibvsplan.options import EstimationOptions
from ibvsplan.pipeline import estimate_geometry

pytestmark = pytest.mark.shared_data

# Named tolerances against the datasets' ground truth (PnP on the board / tag, itself ~0.6-3 deg from the robot).
# A calibrated target's motion comes from its geometry (route target, issue 16): PnP on each view.
CHESSBOARD_ROT_TOL_DEG = 0.5        # franka eye-in-hand, calibrated, chessboard 9x6 (measured max 0.26; homography: 1.2)
CHESSBOARD_2022_ROT_TOL_DEG = 0.5   # older eye-in-hand set (measured max 0.24; homography: 3.5)
APRILTAG_E2H_TOL_DEG = 1.6          # franka eye-to-hand single tag, the pairs it plans, vs PnP (measured max 1.55)
GRAF_MATCH_TOL_PX = 1.6             # median |p1 - H_gt p0| of the kept SIFT points (measured 0.64)
GRAF_MATCH_P90_TOL_PX = 2.5         # its 90th percentile (measured 1.16; 6.9 before the precise SIFT upscale)


def rot_err_deg(Ra, Rb):
    R = Ra.T @ Rb
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def R_est(geom):
    return np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K


def _visp(shared_data, folder, prefix, camfile, key):
    from ibvsplan.io.camera_file import load_camera

    d = shared_data / folder
    if not d.is_dir():
        pytest.skip(f"{d} absent")
    gt = json.loads((d / "gt_derived.json").read_text())
    return d, gt["frames"], load_camera(d / camfile)


FRANKA_PAIRS = [(1, 2), (1, 3), (2, 4), (3, 4), (3, 5), (4, 7), (5, 7), (7, 8)]


def test_franka_chessboard_rotation(shared_data):
    from ibvsplan.io.images import read_gray

    d, frames, cam = _visp(shared_data, "visp_franka_eye_in_hand", "franka_image-", "franka_camera.xml", "cMo_pnp")
    errs = []
    for a, b in FRANKA_PAIRS:
        A = np.array(frames[f"franka_image-{a}.png"]["cMo_pnp"])
        B = np.array(frames[f"franka_image-{b}.png"]["cMo_pnp"])
        Rg = (A @ np.linalg.inv(B))[:3, :3]
        opts = EstimationOptions(camera=cam, features="chessboard:9x6", points="all")
        geom, rep = estimate_geometry(read_gray(d / f"franka_image-{a}.png"), read_gray(d / f"franka_image-{b}.png"), opts)
        assert rep.model == "target" and geom.m == 54
        errs.append(rot_err_deg(R_est(geom), Rg))
    assert max(errs) < CHESSBOARD_ROT_TOL_DEG, errs


def test_franka_chessboard_large_roll_is_told_by_the_square_colours(shared_data):
    """Views 3 and 8 differ by ~139 deg (mostly roll), on a blank background: a 9x6 board (C + R odd) swaps its
    square colours under a half turn, so the colours tell; no warning.  (Before: 180 deg wrong, warned.)"""
    from ibvsplan.io.images import read_gray

    d, frames, cam = _visp(shared_data, "visp_franka_eye_in_hand", "franka_image-", "franka_camera.xml", "cMo_pnp")
    A = np.array(frames["franka_image-3.png"]["cMo_pnp"])
    B = np.array(frames["franka_image-8.png"]["cMo_pnp"])
    Rg = (A @ np.linalg.inv(B))[:3, :3]
    i0, i1 = read_gray(d / "franka_image-3.png"), read_gray(d / "franka_image-8.png")
    geom, rep = estimate_geometry(i0, i1, EstimationOptions(camera=cam, features="chessboard:9x6", points="all"))
    assert not any("orientation" in w for w in rep.warnings)
    assert rep.target["board_orientation_rule"] == "square-colours"
    assert rot_err_deg(R_est(geom), Rg) < CHESSBOARD_ROT_TOL_DEG


@pytest.mark.parametrize("folder,prefix", [("visp_franka_eye_in_hand", "franka_image-"), ("visp_eye_in_hand_2022", "image-")])
def test_visp_chessboard_orientation_on_every_pair(shared_data, folder, prefix):
    """All 28 pairs of each set: the goal corners come out in the initial image's physical order (the
    datasets' corner lists, ordered by robot kinematics), without an ambiguity warning.  (Before: 2 and 9
    pairs 180 deg wrong, 6 and 19 warned.)"""
    import itertools

    from ibvsplan.estimation.targets import detect_chessboard, orient_chessboard
    from ibvsplan.io.images import read_gray

    d = shared_data / folder
    if not d.is_dir():
        pytest.skip(f"{d} absent")
    frames = json.loads((d / "gt_derived.json").read_text())["frames"]
    names = [f"{prefix}{i}.png" for i in range(1, 9)]
    imgs = {n: read_gray(d / n) for n in names}
    corners = {n: detect_chessboard(imgs[n], (9, 6)) for n in names}
    gt = {n: np.array(frames[n]["corners_px"], float) for n in names}
    for a, b in itertools.combinations(names, 2):
        # the numbering of the initial detection, in terms of the physical (ground-truth) order
        perm = np.argmin(np.linalg.norm(corners[a][:, None, :] - gt[a][None, :, :], axis=2), axis=1)
        assert np.abs(corners[a] - gt[a][perm]).max() < 2.0
        q1, stats = orient_chessboard(imgs[a], imgs[b], corners[a], corners[b], (9, 6))
        assert np.abs(q1 - gt[b][perm]).max() < 2.0, (a, b, stats)
        assert stats["board_orientation_rule"] == "square-colours" and not stats["warnings"]


def test_visp_2022_chessboard_rotation(shared_data):
    from ibvsplan.io.images import read_gray

    d, frames, cam = _visp(shared_data, "visp_eye_in_hand_2022", "image-", "camera.xml", "cMo_pnp")
    errs = []
    for a, b in [(1, 2), (1, 3), (1, 4), (2, 5), (2, 7), (3, 8), (5, 6), (6, 7)]:
        A = np.array(frames[f"image-{a}.png"]["cMo_pnp"])
        B = np.array(frames[f"image-{b}.png"]["cMo_pnp"])
        Rg = (A @ np.linalg.inv(B))[:3, :3]
        geom, rep = estimate_geometry(read_gray(d / f"image-{a}.png"), read_gray(d / f"image-{b}.png"),
                                      EstimationOptions(camera=cam, features="chessboard:9x6", points="all"))
        errs.append(rot_err_deg(R_est(geom), Rg))
    assert max(errs) < CHESSBOARD_2022_ROT_TOL_DEG, errs


def test_graffiti_matches_agree_with_ground_truth_homography(shared_data):
    from ibvsplan.io.images import read_gray

    d = shared_data / "opencv_graf"
    if not d.is_dir():
        pytest.skip("opencv_graf absent")
    txt = (d / "H1to3p.xml").read_text()
    Hgt = np.array([float(x) for x in re.search(r"<data>(.*?)</data>", txt, re.S).group(1).split()]).reshape(3, 3)
    i0, i1 = read_gray(d / "graf1.png"), read_gray(d / "graf3.png")
    # without a focal the wall's rotation depends on it (18.7 deg over lenses of 30-110 deg): refused (before: planned
    # with the coarse guess, warned); the matches themselves do not depend on K, so a nominal focal checks them
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(i0, i1, EstimationOptions(points="all"))
    assert "focal is not observable" in ei.value.what
    geom, rep = estimate_geometry(i0, i1, EstimationOptions(points="all", focal=800.0))
    q = np.c_[geom.p0_px, np.ones(geom.m)] @ Hgt.T
    err = np.linalg.norm(q[:, :2] / q[:, 2:] - geom.p1_px, axis=1)
    assert rep.inliers > 200
    # a planar wall: with unbiased SIFT keypoints the homography explains more matches than the essential
    # matrix (258 vs 234; with the old +0.25 px bias 208 vs 470, and the reconstruction had to tell)
    assert rep.model == "homography"
    assert np.median(err) < GRAF_MATCH_TOL_PX
    assert np.percentile(err, 90) < GRAF_MATCH_P90_TOL_PX
    assert rep.focal_source == "option:--focal"


def test_duckietown_apriltag_rotation(shared_data):
    """One 6.5 cm tag seen by the wide-angle camera (f 331 px) with 1.2-1.4 px of corner misfit: its corners fix the
    rotation only to +-3.8-6.3 deg (1 sigma), so the tag's pose is refused with the number (issue 16), where the
    homography of its 4 corners planned within 1.8 deg of the nominal angles (itself approximate: PnP gives 16.5
    for 20, 27.9 for 30)."""
    import yaml

    from ibvsplan.estimation.camera import CameraModel
    from ibvsplan.io.images import read_gray

    d = shared_data / "duckietown_apriltag_rotation"
    if not d.is_dir():
        pytest.skip("duckietown_apriltag_rotation absent")
    info = yaml.safe_load((d / "test_info.yaml").read_text())["rotation_test"]
    cam = CameraModel(np.array(info["K"], float).reshape(3, 3), None, (info["width"], info["height"]), "test_info.yaml")
    img0 = read_gray(d / "test_image_rotation_0.png")
    for rz in (-60, -40, -20, 20, 40, 60):
        with pytest.raises(EstimationError) as ei:
            estimate_geometry(img0, read_gray(d / f"test_image_rotation_{rz}.png"),
                              EstimationOptions(camera=cam, features="apriltag:36h11"))
        assert ei.value.exit_code == 5 and "fixes the rotation only to" in ei.value.what


def test_franka_eye_to_hand_apriltag(shared_data):
    """One 4.8 cm tag: every pair plans within APRILTAG_E2H_TOL_DEG of the PnP poses, or is refused because the
    tag fixes the rotation to no better than 1 deg (1 sigma: pairs with view 1 or 2, small and far).  Default
    options (auto) and the explicit spelling agree."""
    import itertools

    from ibvsplan.io.images import read_gray

    d, frames, cam = _visp(shared_data, "visp_franka_eye_to_hand", "franka_image-", "franka_camera.xml", "cMo_pnp_ippe")
    planned = 0
    for a, b in itertools.combinations(range(1, 9), 2):
        A = np.array(frames[f"franka_image-{a}.png"]["cMo_pnp_ippe"])
        B = np.array(frames[f"franka_image-{b}.png"]["cMo_pnp_ippe"])
        Rg = (A @ np.linalg.inv(B))[:3, :3]
        i0, i1 = read_gray(d / f"franka_image-{a}.png"), read_gray(d / f"franka_image-{b}.png")
        try:
            geom, rep = estimate_geometry(i0, i1, EstimationOptions(camera=cam, features="apriltag:36h11"))
        except EstimationError as e:
            assert "fixes the rotation only to" in e.what and a <= 2, (a, b, e.one_line())
            continue
        planned += 1
        assert rep.route == "target" and rot_err_deg(R_est(geom), Rg) < APRILTAG_E2H_TOL_DEG, (a, b)
        g2, r2 = estimate_geometry(i0, i1, EstimationOptions(camera=cam))
        assert r2.features == "auto -> apriltag 36h11, 1 tag" and np.allclose(g2.G_0_from_1, geom.G_0_from_1)
    assert planned >= 14


def test_rbt_sequence_sift_calibrated(shared_data):
    """Real non-planar tabletop, hand-held camera, K known: SIFT + essential matrix."""
    from ibvsplan.io.camera_file import load_camera
    from ibvsplan.io.images import read_gray

    d = shared_data / "visp_rbt_sequence"
    if not d.is_dir():
        pytest.skip("visp_rbt_sequence absent")
    grid = json.loads((d / "apriltag_data.json").read_text())["grid"]
    cam = load_camera(d / "camera.xml")
    a, b = 0, 96
    if not (d / f"color_image_{b:04d}.png").exists():
        pytest.skip("frame 96 absent")
    Ma, Mb = np.array(grid[a], float).reshape(4, 4), np.array(grid[b], float).reshape(4, 4)
    Rg = (Ma @ np.linalg.inv(Mb))[:3, :3]
    geom, rep = estimate_geometry(read_gray(d / f"color_image_{a:04d}.png"),
                                  read_gray(d / f"color_image_{b:04d}.png"), EstimationOptions(camera=cam, features="sift"))
    assert rot_err_deg(R_est(geom), Rg) < 1.5


def test_bag_input_uses_camera_info(shared_data, tmp_path):
    from ibvsplan.options import EstimationOptions, FrameSelection
    from ibvsplan.pipeline import geometry_from_inputs

    bag = shared_data / "generated_bags" / "franka_eye_in_hand.bag"
    if not bag.exists():
        pytest.skip("generated bag absent")
    geom, rep = geometry_from_inputs([str(bag)], EstimationOptions(features="chessboard:9x6"),
                                     FrameSelection(initial_index=0, goal_index=1, topic=None, initial_time=None,
                                                    goal_time=None))
    assert rep.focal_source.startswith("bag:") and rep.model == "target"
    assert len(rep.bag.stamps_ns) == 2


# ------------------------------------------------------------------ issue 8: default SIFT on real recordings
def _duck(shared_data):
    import yaml

    from ibvsplan.estimation.camera import CameraModel

    d = shared_data / "duckietown_apriltag_rotation"
    if not d.is_dir():
        pytest.skip("duckietown_apriltag_rotation absent")
    info = yaml.safe_load((d / "test_info.yaml").read_text())["rotation_test"]
    return d, CameraModel(np.array(info["K"], float).reshape(3, 3), None, (info["width"], info["height"]), "test_info.yaml")


DUCK_SIFT_TOL_DEG = 5.0      # a planned tag rotation vs the nominal angle, K known (measured 3.7 at -40; the rest refused)


def test_duckietown_sift_plans_the_tag_or_refuses_never_no_motion(shared_data):
    """Camera and background static, the tag turns (positive angles: the camera was also bumped ~4 px).
    Default SIFT (--motion auto): plan for the moving tag or refuse with a reason; before: theta ~ 0."""
    from ibvsplan.errors import EstimationError
    from ibvsplan.io.images import read_gray

    d, cam = _duck(shared_data)
    img0 = read_gray(d / "test_image_rotation_0.png")
    for rz in (-60, -40, -30, -20, 20, 40):
        img1 = read_gray(d / f"test_image_rotation_{rz}.png")
        for c in (cam, None):
            try:
                geom, rep = estimate_geometry(img0, img1, EstimationOptions(camera=c, features="sift"))
            except EstimationError as e:   # the motions, or the evidence, with the numbers and a hint
                assert ("move" in e.what and "--roi" in (e.hint or "")) or "inliers of" in e.what, e.one_line()
                continue
            assert rep.theta_deg > 5.0, (rz, rep.theta_deg)           # never R ~ I
            assert rep.motion["decision"] == "moving"
            if c is not None:
                assert abs(rep.theta_deg - abs(rz)) < DUCK_SIFT_TOL_DEG, (rz, rep.theta_deg)


def test_duckietown_static_pair_no_nan_no_numpy_warning(shared_data):
    """0 vs -70 deg: the tag is nearly edge-on, the rest static.  Before: 'Z0 contains NaN' (exit 4) after a
    RuntimeWarning.  Now a clean refusal (exit 5) naming the moving matches, or g = 0."""
    import warnings

    from ibvsplan.errors import EstimationError
    from ibvsplan.io.images import read_gray

    d, _ = _duck(shared_data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            geom, rep = estimate_geometry(read_gray(d / "test_image_rotation_0.png"),
                                          read_gray(d / "test_image_rotation_-70.png"), EstimationOptions(features="sift"))
        except EstimationError as e:
            assert e.exit_code == 5 and "do not move" in e.what
        else:
            assert np.all(geom.g_0_from_1 == 0) and rep.depths == "unobservable"


E2H_SIFT_TOL_DEG = 6.0   # a planned pair vs robot kinematics (measured 1.1-4.7 on the 6 of 28 pairs that plan)


def test_franka_eye_to_hand_sift_plans_the_moving_arm_or_refuses(shared_data):
    """Fixed camera, the robot moves the tag and its gripper: SIFT sees the moving hand (no static texture), 14-44
    inliers on a few square centimetres.  A pair plans only when its rotation is determined (stable across folds
    of the inliers), then within E2H_SIFT_TOL_DEG of the robot; else exit 5 with the numbers.  (Before: all 28
    planned, up to 25 deg off.)"""
    from ibvsplan.errors import EstimationError
    from ibvsplan.io.images import read_gray

    d, frames, cam = _visp(shared_data, "visp_franka_eye_to_hand", "franka_image-", "franka_camera.xml", "cMo_pnp_ippe")
    bMc = np.array(json.loads((d / "gt_derived.json").read_text())["hand_eye"]["bMc_estimated_park"])
    planned = 0
    for a, b in [(1, 3), (2, 3), (3, 4), (3, 5), (4, 6), (5, 8)]:
        A = np.array(frames[f"franka_image-{a}.png"]["rMe_robot"])
        B = np.array(frames[f"franka_image-{b}.png"]["rMe_robot"])
        Rg = (np.linalg.inv(bMc) @ A @ np.linalg.inv(B) @ bMc)[:3, :3]
        try:
            geom, rep = estimate_geometry(read_gray(d / f"franka_image-{a}.png"),
                                          read_gray(d / f"franka_image-{b}.png"),
                                          EstimationOptions(camera=cam, features="sift"))
        except EstimationError as e:
            assert "inliers of" in e.what and "rotation varies" in e.what, e.one_line()
            continue
        planned += 1
        assert rep.motion["decision"] in ("all", "moving")
        assert rot_err_deg(R_est(geom), Rg) < E2H_SIFT_TOL_DEG, (a, b, rep.evidence)
    assert planned >= 1


SIFT_ON_BOARD_TOL_DEG = 10.0


def test_sift_on_a_chessboard_refuses_rather_than_plan_wrong(shared_data):
    """A repeated pattern gives SIFT coherent false matches (before: 27 of 28 pairs planned, median error 133 deg).
    Every pair either plans within SIFT_ON_BOARD_TOL_DEG or is refused (exit 5) with the numbers."""
    from ibvsplan.errors import EstimationError
    from ibvsplan.io.images import read_gray

    d, frames, cam = _visp(shared_data, "visp_eye_in_hand_2022", "image-", "camera.xml", "cMo_pnp")
    refused = 0
    for a, b in [(1, 4), (2, 6), (3, 4), (3, 5), (6, 8), (1, 2), (5, 8)]:
        A = np.array(frames[f"image-{a}.png"]["cMo_pnp"])
        B = np.array(frames[f"image-{b}.png"]["cMo_pnp"])
        Rg = (A @ np.linalg.inv(B))[:3, :3]
        for c in (None, cam):
            try:
                geom, rep = estimate_geometry(read_gray(d / f"image-{a}.png"), read_gray(d / f"image-{b}.png"),
                                              EstimationOptions(camera=c, features="sift"))
            except EstimationError:
                refused += 1
                continue
            assert rot_err_deg(R_est(geom), Rg) < SIFT_ON_BOARD_TOL_DEG, (a, b, c is not None, rep.evidence)
    assert refused >= 7


def test_unrelated_real_images_are_refused(shared_data):
    from ibvsplan.errors import EstimationError
    from ibvsplan.io.images import read_gray

    a = shared_data / "visp_rbt_sequence" / "color_image_0000.png"
    b = shared_data / "visp_franka_eye_to_hand" / "franka_image-1.png"
    if not (a.exists() and b.exists()):
        pytest.skip("fixtures absent")
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(read_gray(a), read_gray(b), EstimationOptions())
    assert "inliers of" in ei.value.what


# ------------------------------------------------------------------ a coarse-guess focal the rotation depends on
DUCK_FOCAL_PX = 331.4   # test_info.yaml's K (fx 329.9, fy 332.9), as a user types it


@pytest.mark.parametrize("folder,prefix,camfile", [("visp_eye_in_hand_2022", "image-", "camera.xml"),
                                                   ("visp_franka_eye_in_hand", "franka_image-", "franka_camera.xml")])
def test_visp_chessboard_without_camera_is_refused_with_the_focal_numbers(shared_data, folder, prefix, camfile):
    """No --camera: the board is a plane, self-calibration fails and the guess (768 px; true 605-608 px) bent the
    rotation 5-16 deg (planned, warned).  Now exit 5 with the angles across the focal range; the same pairs with
    --camera plan within the tolerances of test_visp_2022_chessboard_rotation / test_franka_chessboard_rotation."""
    from ibvsplan.io.images import read_gray

    d, frames, cam = _visp(shared_data, folder, prefix, camfile, "cMo_pnp")
    for a, b in [(1, 3), (2, 5), (4, 7)]:
        i0, i1 = read_gray(d / f"{prefix}{a}.png"), read_gray(d / f"{prefix}{b}.png")
        with pytest.raises(EstimationError) as ei:
            estimate_geometry(i0, i1, EstimationOptions(features="chessboard:9x6"))
        assert ei.value.exit_code == 5 and "focal is not observable" in ei.value.what and "--camera" in ei.value.hint
        A, B = np.array(frames[f"{prefix}{a}.png"]["cMo_pnp"]), np.array(frames[f"{prefix}{b}.png"]["cMo_pnp"])
        geom, rep = estimate_geometry(i0, i1, EstimationOptions(camera=cam, features="chessboard:9x6", points="all"))
        assert rep.method == "calibrated" and not rep.focal_sensitivity
        assert rot_err_deg(R_est(geom), (A @ np.linalg.inv(B))[:3, :3]) < CHESSBOARD_2022_ROT_TOL_DEG


def test_duckietown_apriltag_without_K_is_refused_and_plans_with_the_focal(shared_data, tmp_path):
    """The wide-angle duckietown camera (f 331 px, guess 1267 px): the guess doubled the rotation (30 -> 86.6 deg,
    planned).  Now `plan` exits 5 with one error line whose hint names `ibvsplan calibrate` with the inputs; with
    --focal 331.4 --principal-point 528,396 the tag's own pose is judged, and one small tag fixes the rotation to
    no better than +-4 deg there: refused with that number (before issue 16: planned from the homography of its
    corners, within 2.5 deg of the nominal angles)."""
    import subprocess
    import sys

    d, _ = _duck(shared_data)
    a, b = d / "test_image_rotation_0.png", d / "test_image_rotation_30.png"
    cmd = [sys.executable, "-m", "ibvsplan", "plan", str(a), str(b), "--features", "apriltag:36h11"]
    r = subprocess.run(cmd + ["-o", str(tmp_path / "p.csv")], capture_output=True, text=True, timeout=180)
    lines = r.stderr.splitlines()
    assert r.returncode == 5 and len(lines) == 1 and lines[0].startswith("error: ") and "focal is not observable" in lines[0]
    assert f"ibvsplan calibrate {a} {b} MORE_VIEWS... -o camera.yaml" in lines[0]
    assert not (tmp_path / "p.csv").exists()
    r = subprocess.run(cmd + ["--focal", str(DUCK_FOCAL_PX), "--principal-point", "528,396", "-o", str(tmp_path / "p.csv")],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 5 and "fixes the rotation only to" in r.stderr and not (tmp_path / "p.csv").exists()
