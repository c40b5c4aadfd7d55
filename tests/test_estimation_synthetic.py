"""Image front end against exact ground truth: ray-cast textured synthetic pairs (640x480)."""

from __future__ import annotations

import numpy as np
import pytest

from ibvsplan.estimation.camera import CameraModel
from ibvsplan.options import EstimationOptions
from ibvsplan.pipeline import estimate_geometry, plan_to_output_pixels
from ibvsplan.synthetic_images import render_pair

# Named tolerances (measured values are in docs/accuracy.md; these leave ~3-10x headroom).
ROT_TOL_DEG_CALIBRATED = 0.1
TDIR_TOL_DEG_CALIBRATED = 0.3
DEPTH_RATIO_TOL_CALIBRATED = 0.005     # median relative error of Z / Z_true after fixing zeta
ROT_TOL_DEG_SELFCAL = 0.6
TDIR_TOL_DEG_SELFCAL = 1.5
DEPTH_RATIO_TOL_SELFCAL = 0.01
FOCAL_TOL_SELFCAL = 0.01               # relative
ROT_TOL_DEG_PLANAR = 0.15
G_TOL_ROTATION = 2e-3                  # |G - K R K^-1| (normalised) for a pure rotation
FEASIBILITY_TOL_PX = 1.5               # max PnP residual of planned samples with the true K and object


def rot_err_deg(Ra, Rb):
    R = Ra.T @ Rb
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def angle_deg(a, b):
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


_CACHE: dict = {}


def pair(scene, motion, **kw):
    key = (scene, motion, tuple(sorted((k, str(v)) for k, v in kw.items())))
    if key not in _CACHE:
        _CACHE[key] = render_pair(scene, motion, **kw)
    return _CACHE[key]


def gt_camera(p):
    return CameraModel(p.K, p.dist, p.image_size, "ground-truth")


def errors(p, geom):
    K = geom.K
    R = np.linalg.inv(K) @ geom.G_0_from_1 @ K
    t = np.linalg.inv(K) @ geom.g_0_from_1
    zt = p.true_depth0(geom.p0_px)
    ratio = geom.Z0_rel / zt
    depth = float(np.median(np.abs(ratio / np.median(ratio) - 1)))
    zt1 = p.true_depth1(geom.p1_px)
    ratio1 = geom.Z1_rel / zt1
    depth1 = float(np.median(np.abs(ratio1 / np.median(ratio) - 1)))  # same zeta for both views
    return rot_err_deg(R, p.R_0_from_1), angle_deg(t, p.t_0_from_1), max(depth, depth1)


@pytest.mark.parametrize("motion", ["general", "paper"])
def test_calibrated_two_plane(motion):
    p = pair("two_plane", motion)
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p), points="all"))
    assert rep.model == "essential"
    r, t, d = errors(p, geom)
    assert r < ROT_TOL_DEG_CALIBRATED and t < TDIR_TOL_DEG_CALIBRATED and d < DEPTH_RATIO_TOL_CALIBRATED, (r, t, d)
    # eq. 3 holds for the kept points: Z0 p0 = G Z1 p1 + g (up to pixel noise)
    w0 = geom.Z0_rel[:, None] * np.c_[geom.p0_px, np.ones(geom.m)]
    w = (geom.Z1_rel[:, None] * np.c_[geom.p1_px, np.ones(geom.m)]) @ geom.G_0_from_1.T + geom.g_0_from_1
    assert np.median(np.linalg.norm(w[:, :2] / w[:, 2:] - w0[:, :2] / w0[:, 2:], axis=1)) < 0.5
    assert np.allclose(w[:, 2], w0[:, 2], rtol=0.02)


@pytest.mark.parametrize("motion", ["general", "paper"])
def test_self_calibration_two_plane(motion):
    p = pair("two_plane", motion)
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=None, points="all"))
    assert rep.focal_source == "self-calibration", rep.warnings
    assert abs(rep.focal_px / p.K[0, 0] - 1) < FOCAL_TOL_SELFCAL
    r, t, d = errors(p, geom)
    assert r < ROT_TOL_DEG_SELFCAL and t < TDIR_TOL_DEG_SELFCAL and d < DEPTH_RATIO_TOL_SELFCAL, (r, t, d)


def test_planar_scene_from_images():
    p = pair("planar", "general")
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p), points="all"))
    assert rep.model == "homography"
    # the whole plate is visible: cheirality leaves one valid decomposition
    assert len(rep.homography_solutions) >= 1 and rep.homography_choice == 1
    r, t, d = errors(p, geom)
    assert r < ROT_TOL_DEG_PLANAR and t < 0.5 and d < DEPTH_RATIO_TOL_CALIBRATED, (r, t, d)


def _small_planar_target(p, noise_px=0.0, seed=0):
    """A 6 cm x 6 cm planar 5x5 grid (like a marker) projected into both views."""
    from ibvsplan.synthetic import project

    g = np.linspace(-0.03, 0.03, 5)
    X = np.array([[x, y, 0.0] for y in g for x in g])
    p0, _ = project(p.K, p.cMo_0, X)
    p1, _ = project(p.K, p.cMo_1, X)
    rng = np.random.default_rng(seed)
    return p0 + noise_px * rng.normal(size=p0.shape), p1 + noise_px * rng.normal(size=p1.shape)


def test_small_planar_target_two_solutions_rule_and_user_choice():
    p = pair("planar", "general")
    p0, p1 = _small_planar_target(p, noise_px=0.1)
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=gt_camera(p), matches=(p0, p1), points="all"))
    assert rep.model == "homography"
    assert len(rep.homography_solutions) == 2 and rep.homography_choice == 1
    assert any("valid decompositions" in w for w in rep.warnings)
    r, t, d = errors(p, geom)
    assert r < 3.0 and t < 8.0, (r, t)  # a 6 cm target is ill-conditioned: 0.1 px noise -> ~2 deg
    g2, rep2 = estimate_geometry(p.img0, p.img1,
                                 EstimationOptions(camera=gt_camera(p), matches=(p0, p1), points="all",
                                                   homography_solution=2))
    assert rep2.homography_choice == 2
    assert errors(p, g2)[0] > 5.0  # the other solution is physically different
    from ibvsplan.errors import EstimationError

    with pytest.raises(EstimationError):
        estimate_geometry(p.img0, p.img1,
                          EstimationOptions(camera=gt_camera(p), matches=(p0, p1), homography_solution=3))


def test_planar_scene_without_calibration_is_refused_its_rotation_depends_on_the_focal():
    """A plane does not fix the focal, and its homography's decomposition (hence G = K R K^-1) depends on it:
    the coarse guess is refused with the numbers (before: planned with a warning, 2.1 deg off here and 10-19 deg on
    the ViSP boards).  With the true focal it plans (the guess was 9 % off here)."""
    from ibvsplan.errors import EstimationError

    p = pair("planar", "general")
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(p.img0, p.img1, EstimationOptions(points=8))
    assert ei.value.exit_code == 5 and "focal is not observable" in ei.value.what and "--camera" in ei.value.hint
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(points=8, focal=float(p.K[0, 0]),
                                                    principal_point=(p.K[0, 2], p.K[1, 2])))
    assert rep.method == "calibrated" and geom.m == 8 and not rep.focal_sensitivity


def test_pure_rotation_gives_g_zero_and_exact_G_without_calibration():
    p = pair("two_plane", "rotation")
    for cam in (None, gt_camera(p)):
        geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam))
        assert rep.model == "rotation"
        assert np.all(geom.g_0_from_1 == 0)
        assert any("g = 0" in w for w in rep.warnings)
        G_true = p.K @ p.R_0_from_1 @ np.linalg.inv(p.K)
        G = geom.G_0_from_1 / np.cbrt(np.linalg.det(geom.G_0_from_1))
        assert np.abs(G - G_true).max() / np.abs(G_true).max() < G_TOL_ROTATION


def test_forward_motion_self_calibration_fails_and_says_so():
    p = pair("two_plane", "forward")
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions())
    assert rep.focal_source == "coarse-guess"
    assert rep.model == "essential"
    _, t, _ = errors(p, geom)
    assert t < 2.0  # the translation direction (the focus of expansion) is still right


def test_known_focal_option():
    p = pair("two_plane", "general")
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(focal=p.K[0, 0], principal_point=(p.K[0, 2], p.K[1, 2])))
    assert rep.focal_source == "option:--focal"
    r, t, d = errors(p, geom)
    assert r < ROT_TOL_DEG_CALIBRATED and t < TDIR_TOL_DEG_CALIBRATED


def test_selection_is_stable_spread_and_sized():
    p = pair("two_plane", "general")
    g1, _ = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p), points=10))
    g2, _ = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p), points=10))
    assert g1.m == 10 and g1.ids == g2.ids
    assert np.array_equal(g1.p0_px, g2.p0_px)
    w, h = g1.image_size
    span = g1.p0_px.max(0) - g1.p0_px.min(0)
    assert span[0] > 0.5 * w and span[1] > 0.5 * h


def test_roi_restricts_features():
    p = pair("two_plane", "general")
    roi = (200, 120, 240, 200)
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=gt_camera(p), points="all", roi=(roi, roi)))
    x, y, w, h = roi
    assert np.all((geom.p0_px[:, 0] >= x - 1) & (geom.p0_px[:, 0] <= x + w) & (geom.p0_px[:, 1] >= y - 1) & (geom.p0_px[:, 1] <= y + h))


def test_orb_features():
    p = pair("two_plane", "general")
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=gt_camera(p), features="orb", points="all"))
    r, t, d = errors(p, geom)
    assert r < 3 * ROT_TOL_DEG_CALIBRATED and t < 3 * TDIR_TOL_DEG_CALIBRATED and d < 3 * DEPTH_RATIO_TOL_CALIBRATED


def test_user_matches_skip_detection():
    p = pair("two_plane", "general")
    from ibvsplan.synthetic import project

    rng = np.random.default_rng(0)
    X = np.c_[rng.uniform(-0.18, 0.18, 40), rng.uniform(-0.13, 0.13, 40), np.zeros(40)]
    X[:20, 2] = -0.08
    X[:20, :2] *= 0.45
    p0, _ = project(p.K, p.cMo_0, X)
    p1, _ = project(p.K, p.cMo_1, X)
    ids = [f"pt{i}" for i in range(40)]
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=gt_camera(p), matches=(p0, p1, ids), points="all"))
    assert rep.features == "matches-file" and geom.m == 40 and set(geom.ids) == set(ids)
    r, t, d = errors(p, geom)
    assert r < 0.01 and t < 0.05


def test_distortion_undistorts_and_plans_in_raw_pixels():
    dist = np.array([-0.25, 0.08, 0.0, 0.0, 0.0])
    p = pair("two_plane", "general", dist=dist)
    cam = gt_camera(p)
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam, points=12))
    assert rep.pixels == "undistorted" and rep.output_pixels == "raw"
    r, t, d = errors(p, geom)
    assert r < 2 * ROT_TOL_DEG_CALIBRATED and t < 2 * TDIR_TOL_DEG_CALIBRATED and d < 2 * DEPTH_RATIO_TOL_CALIBRATED
    fov = geom.fov
    assert fov is not None and fov.contains(geom.p0_px).all() and fov.contains(geom.p1_px).all()
    # the FOV rectangle lies inside the undistorted image of the sensor: its border re-distorts onto the sensor
    n = 50
    u = np.linspace(fov.u_min, fov.u_max, n)
    v = np.linspace(fov.v_min, fov.v_max, n)
    border = np.vstack([np.c_[u, np.full(n, fov.v_min)], np.c_[u, np.full(n, fov.v_max)],
                        np.c_[np.full(n, fov.u_min), v], np.c_[np.full(n, fov.u_max), v]])
    raw = cam.distort_px(border)
    W, H = p.image_size
    assert raw[:, 0].min() >= -1e-3 and raw[:, 0].max() <= W - 1 + 1e-3 and raw[:, 1].min() >= -1e-3 and raw[:, 1].max() <= H - 1 + 1e-3
    import ibvsplan

    plan = ibvsplan.plan(geom, algorithm="cmin")
    out = plan_to_output_pixels(plan, geom)
    assert out.info["pixels"] == "raw"
    assert np.allclose(cam.undistort_px(out.p_px[0]), plan.p_px[0], atol=1e-6)
    g_u, rep_u = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam, points=12, undistorted_output=True))
    assert rep_u.output_pixels == "undistorted"
    out_u = plan_to_output_pixels(plan, g_u)
    assert out_u.info["pixels"] == "undistorted" and np.array_equal(out_u.p_px, plan.p_px)


def _pnp_residual_px(K, X0, p_px):
    """Max reprojection residual of the best rigid pose mapping object points X0 (frame 0) to p_px."""
    import cv2

    ok, rv, tv = cv2.solvePnP(X0, p_px, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
    ok, rv, tv = cv2.solvePnP(X0, p_px, K, None, rv, tv, useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
    q, _ = cv2.projectPoints(X0, rv, tv, K, None)
    return float(np.linalg.norm(q.reshape(-1, 2) - p_px, axis=1).max())


@pytest.mark.parametrize("calibrated", [True, False])
@pytest.mark.parametrize("algorithm", ["a", "cmin"])
def test_plan_from_images_is_feasible(calibrated, algorithm):
    """Every planned sample is the projection of the true object under one rigid pose (true K)."""
    import ibvsplan

    p = pair("two_plane", "paper")
    geom, _ = estimate_geometry(p.img0, p.img1,
                                EstimationOptions(camera=gt_camera(p) if calibrated else None, points=12))
    plan = ibvsplan.plan(geom, algorithm=algorithm, samples=21)
    if algorithm == "cmin":
        assert plan.visible  # (a may leave the FOV on this motion; it is still feasible)
    Kt = p.K
    z = p.true_depth0(geom.p0_px)
    X0 = (np.c_[geom.p0_px, np.ones(geom.m)] @ np.linalg.inv(Kt).T) * z[:, None]
    worst = max(_pnp_residual_px(Kt, X0, plan.p_px[k]) for k in range(plan.T))
    assert worst < FEASIBILITY_TOL_PX, worst


TARGET_ROT_TOL_DEG = 0.5   # marker/board corners on a rendered 640x480 image


@pytest.mark.parametrize("motion", ["general", "roll"])
def test_aruco_markers(motion):
    p = pair("aruco", motion)
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=gt_camera(p), features="aruco:DICT_4X4_50", points="all"))
    # a calibrated target: the motion from its geometry (route target, issue 16)
    assert rep.model == "target" and rep.route == "target" and geom.m == 16
    assert set(geom.ids) == {f"m{i}.{k}" for i in range(4) for k in range(4)}
    assert errors(p, geom)[0] < TARGET_ROT_TOL_DEG


def test_chessboard_large_roll_resolved():
    p = pair("chessboard", "roll")  # 140 deg: beyond the 180-deg symmetry of the corner grid
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=gt_camera(p), features="chessboard:9x6", points="all"))
    assert rep.target["board_orientation_rule"] == "square-colours"
    assert not any("ambiguous" in w for w in rep.warnings)
    assert errors(p, geom)[0] < TARGET_ROT_TOL_DEG
    assert geom.ids[:3] == ("c0", "c1", "c2")


def _board_views(scene, rolls_deg):
    """A plain board (no texture around it, as in the ViSP calibration sets): initial view and goal views
    rolled by ``rolls_deg`` about the line of sight; (K, img0, [(img1, R_0_from_1), ...])."""
    from ibvsplan.synthetic import look_at
    from ibvsplan.synthetic_images import SCENES, render_view

    W, H = 640, 480
    K = np.array([[704.0, 0, (W - 1) / 2 + 3], [0, 704.0, (H - 1) / 2 - 2], [0, 0, 1]])
    planes = SCENES[scene]()
    c0 = look_at([0.03, -0.02, -0.62], [0, 0, 0], roll_rad=np.radians(-10))
    img0, _ = render_view(K, c0, (W, H), planes)
    goals = []
    for roll in rolls_deg:
        c1 = look_at([-0.06, 0.05, -0.58], [0, 0, 0], roll_rad=np.radians(roll))
        goals.append((render_view(K, c1, (W, H), planes)[0], c0[:3, :3] @ c1[:3, :3].T))
    return K, img0, goals


def test_plain_9x6_board_orientation_from_the_square_colours():
    """A 9x6 board (C + R odd) swaps its square colours under a half turn: the colours tell rolls > 90 deg,
    with nothing around the board, and no warning.  (Before: > 90 deg came out 180 deg wrong, and every
    pair, right or wrong, was warned.)"""
    K, img0, goals = _board_views("chessboard_plain", (140, 175, -120))
    cam = CameraModel(K, None, (640, 480), "t")
    for img1, R in goals:
        geom, rep = estimate_geometry(img0, img1,
                                      EstimationOptions(camera=cam, features="chessboard:9x6", points="all"))
        R_est = np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K
        assert rot_err_deg(R_est, R) < TARGET_ROT_TOL_DEG, rot_err_deg(np.eye(3), R)
        assert rep.target["board_orientation_rule"] == "square-colours"
        assert not any("orientation" in w for w in rep.warnings)


def test_symmetric_8x6_board_warns_and_flip_takes_the_other_numbering():
    """An 8x6 board (C + R even) is truly symmetric: with blank surroundings the tool assumes < 90 deg and warns;
    :flip takes the half turn.  :flip is refused for a C + R odd board."""
    from ibvsplan.errors import InputError
    from ibvsplan.estimation.targets import parse_target

    K, img0, [(img1, R)] = _board_views("chessboard_8x6_plain", (140,))
    cam = CameraModel(K, None, (640, 480), "t")
    geom, rep = estimate_geometry(img0, img1, EstimationOptions(camera=cam, features="chessboard:8x6", points="all"))
    assert any("orientation is ambiguous" in w for w in rep.warnings)
    assert rot_err_deg(np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K, R) > 170  # the assumption is wrong here
    geom, rep = estimate_geometry(img0, img1,
                                  EstimationOptions(camera=cam, features="chessboard:8x6:flip", points="all"))
    assert rot_err_deg(np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K, R) < TARGET_ROT_TOL_DEG
    with pytest.raises(InputError, match="not symmetric"):
        parse_target("chessboard:9x6:flip")


KEYPOINT_BIAS_TOL_PX = 0.1   # median SIFT keypoint offset against rendered truth (measured < 0.01)


@pytest.mark.parametrize("size", [(640, 480), (1280, 960)])
def test_sift_keypoints_are_unbiased(size):
    """Detected vs true position of the matched keypoint in the other view.  With the same bias b in both views
    the offset is (I - J) b (J: the transfer's Jacobian), large under the paper's 60 deg roll.  Before:
    median offset (+0.37, -0.15) px and b = +0.25 px at 640x480 (+0.74 and +0.5 px at 1280x960, the
    half-resolution path): OpenCV's SIFT without enable_precise_upscale."""
    from ibvsplan.estimation.features import match_features

    p = pair("two_plane", "paper") if size == (640, 480) else pair("two_plane", "paper", size=size)
    corr = match_features(p.img0, p.img1, "sift")
    med, b, n = p.keypoint_bias(corr.p0_px, corr.p1_px)
    assert n > 500
    assert np.abs(med).max() < KEYPOINT_BIAS_TOL_PX, med
    assert np.abs(b).max() < KEYPOINT_BIAS_TOL_PX, b
