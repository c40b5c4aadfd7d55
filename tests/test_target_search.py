"""Issue 16 item 1, library level: targets found without being named (chessboard of any size, marker dictionaries,
ChArUco boards), the motion from a target's geometry (route ``target``), on rendered views with known poses and on
the ViSP sets (``shared_data``).  The pipeline's default (``--features auto``) is tested in test_features_auto.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ibvsplan.errors import EstimationError
from ibvsplan.synthetic_images import render_pair, render_target_over_background

# rotation tolerances against the rendered truth (deg; measured 0.02-0.06 boards, 0.40-0.48 the 6-tag sheet)
BOARD_ROT_TOL_DEG = 0.3
SHEET_ROT_TOL_DEG = 1.0
# against the ViSP sets' PnP poses (deg; measured max 0.26 and 0.24: the same corners, the same K)
VISP_ROT_TOL_DEG = 0.5


def rot_err_deg(Ra, Rb) -> float:
    R = np.asarray(Ra).T @ np.asarray(Rb)
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


@pytest.fixture(scope="module")
def renders():
    out = {}
    for target in ("chessboard_9x6", "chessboard_7x5", "chessboard_11x8", "apriltag_sheet", "aruco_sheet", "charuco_5x7"):
        for motion in ("turn", "roll"):
            out[target, motion] = render_target_over_background(target, motion)
    return out


# ------------------------------------------------------------------ chessboard of any size
@pytest.mark.parametrize("target,size", [("chessboard_9x6", (9, 6)), ("chessboard_7x5", (7, 5)), ("chessboard_11x8", (11, 8))])
def test_chessboard_size_of_rendered_boards(renders, target, size):
    from ibvsplan.estimation.chessboard_size import chessboard_size

    for motion in ("turn", "roll"):
        p = renders[target, motion]
        assert chessboard_size(p.img0) == size and chessboard_size(p.img1) == size


def test_chessboard_cut_by_the_image_border_has_no_size(renders):
    """A board that goes on beyond the image: its size is unknown (two views of different parts would be numbered
    alike), so none; the full view has one."""
    from ibvsplan.estimation.chessboard_size import chessboard_size

    img = renders["chessboard_11x8", "turn"].img0
    x0, y0, w, h = renders["chessboard_11x8", "turn"].regions[0]
    assert chessboard_size(img) == (11, 8)
    for f in (0.3, 0.45, 0.6, 0.75):                      # the board's right part beyond the image border
        assert chessboard_size(np.ascontiguousarray(img[:, : x0 + int(f * w)])) is None, f
    for f in (0.3, 0.5):                                  # its top part
        assert chessboard_size(np.ascontiguousarray(img[y0 + int(f * h):])) is None, f


def test_no_chessboard_in_texture():
    from ibvsplan.estimation.chessboard_size import chessboard_size

    p = render_pair("two_plane", "general")
    assert chessboard_size(p.img0) is None and chessboard_size(p.img1) is None


def test_chessboard_size_of_every_visp_view(shared_data):
    """Every view of both ViSP sets (9x6 boards, blank card or a black frame, busy background): 9x6.  OpenCV's
    sector-based detector with CALIB_CB_LARGER returns partial or mis-connected grids on 5 of them."""
    from ibvsplan.estimation.chessboard_size import chessboard_size
    from ibvsplan.io.images import read_gray

    for folder in ("visp_franka_eye_in_hand", "visp_eye_in_hand_2022"):
        d = shared_data / folder
        if not d.is_dir():
            pytest.skip(f"{d} absent")
        for f in sorted(d.glob("*.png")):
            assert chessboard_size(read_gray(f)) == (9, 6), f.name


def test_no_target_in_the_shared_scenes_without_one(shared_data):
    """No chessboard, no marker in scenes without a target (clutter, textures, an arm and gripper)."""
    from ibvsplan.estimation.chessboard_size import chessboard_size
    from ibvsplan.estimation.target_search import detect_all_markers
    from ibvsplan.io.images import read_gray

    files = [shared_data / "opencv_graf" / "graf1.png", shared_data / "opencv_graf" / "graf3.png",
             shared_data / "opencv_box" / "box_in_scene.png", shared_data / "opencv_box" / "box.png"]
    files = [f for f in files if f.exists()]
    if not files:
        pytest.skip("opencv scenes absent")
    for f in files:
        img = read_gray(f)
        assert chessboard_size(img) is None, f.name
        assert not any(detect_all_markers(img)), f.name


# ------------------------------------------------------------------ markers, ChArUco, the choice
@pytest.mark.parametrize("target,kind,found", [
    ("apriltag_sheet", "apriltag:36h11", "apriltag 36h11, 6 tags"),
    ("aruco_sheet", "aruco:DICT_5X5_50", "aruco DICT_5X5_50, 9 markers"),
    ("charuco_5x7", "charuco:5x7:DICT_4X4_50", "charuco 5x7 DICT_4X4_50, 24 corners"),
    ("chessboard_9x6", "chessboard:9x6", "chessboard 9x6"),
])
def test_find_target_names_what_it_found(renders, target, kind, found):
    from ibvsplan.estimation.target_search import find_target

    p = renders[target, "turn"]
    c = find_target(p.img0, p.img1)
    assert c is not None and c.exact and c.kind == kind and c.stats["auto"] == found
    assert c.target_xyz.shape == (c.n, 3) and c.target_group.shape == (c.n,)


def test_charuco_layout_and_corners_against_the_render(renders):
    """The inferred board (5 x 7 squares, marker ratio 0.75 as drawn) and its corners where the render put them."""
    from ibvsplan.estimation.target_search import find_target

    p = renders["charuco_5x7", "roll"]
    c = find_target(p.img0, p.img1)
    ch = c.stats["charuco"]
    assert ch["squares"] == [5, 7] and abs(ch["marker_ratio"] - 0.75) <= 0.02 and ch["legacy_pattern"] is False
    # the board's corners: square s = 0.30 m / 7 (the texture's square), centred on the plate
    n = 1024
    sq_tex = n // 9
    s = 0.30 * sq_tex / n
    ox, oy = -0.15 + 0.30 * ((n - 5 * sq_tex) // 2) / n, -0.15 + 0.30 * ((n - 7 * sq_tex) // 2) / n
    X = np.c_[ox + s * c.target_xyz[:, 0], oy + s * c.target_xyz[:, 1], np.zeros(c.n)]
    for T, px in ((p.cMo_0[0], c.p0_px), (p.cMo_1[0], c.p1_px)):
        q = (X @ T[:3, :3].T + T[:3, 3]) @ p.K.T
        assert np.max(np.linalg.norm(q[:, :2] / q[:, 2:3] - px, axis=1)) < 1.5


def test_auto_without_a_target_is_sift():
    """No target: the same matches as --features sift (both after OpenCV's RNG seeded with 0, as in the pipeline)."""
    import cv2

    from ibvsplan.estimation.correspondences import find_correspondences

    p = render_pair("two_plane", "general")
    cv2.setRNGSeed(0)
    a = find_correspondences(p.img0, p.img1, "auto")
    cv2.setRNGSeed(0)
    s = find_correspondences(p.img0, p.img1, "sift")
    assert a.kind == "sift" and a.stats["auto"] == "sift" and not a.exact
    assert np.array_equal(a.p0_px, s.p0_px) and np.array_equal(a.p1_px, s.p1_px) and a.ids == s.ids


def test_a_target_in_one_view_only_falls_back_to_sift(renders):
    from ibvsplan.estimation.correspondences import find_correspondences

    p = renders["apriltag_sheet", "turn"]
    other = render_target_over_background("chessboard_9x6", "turn")
    c = find_correspondences(p.img0, other.img1, "auto")
    assert c.kind == "sift" and c.stats["auto"] == "sift"


def test_a_static_target_leaves_the_pair_to_natural_features():
    """A tag that does not move (a fixed camera, a tag on the wall) says nothing of what moved: SIFT and its motion
    segmentation judge the pair (here: the moving object before the static backdrop)."""
    import cv2

    from ibvsplan.estimation.correspondences import find_correspondences
    from ibvsplan.synthetic_images import render_moving_object_pair

    p = render_moving_object_pair("one")
    tag = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), 5, 60, borderBits=1)
    i0, i1 = p.img0.copy(), p.img1.copy()
    for im in (i0, i1):                       # the same tag at the same pixels: on the static backdrop
        im[20:100, 20:100] = 235
        im[30:90, 30:90] = tag
    c = find_correspondences(i0, i1, "auto")
    assert c.kind == "sift" and c.stats["auto"] == "sift"


def test_quads_decoded_by_two_dictionaries_count_once(renders):
    """An AprilTag 36h11 also decodes as a 16h5 tag (the duckietown image): the first dictionary keeps it."""
    from ibvsplan.estimation.target_search import AUTO_DICTIONARIES, detect_all_markers

    found = detect_all_markers(renders["apriltag_sheet", "turn"].img0)
    names = [n for (n, _, _), f in zip(AUTO_DICTIONARIES, found) if f]
    assert names == ["apriltag 36h11"] and sorted(found[0]) == [3, 4, 5, 6, 7, 8]


# ------------------------------------------------------------------ the motion from the target's geometry
@pytest.mark.parametrize("target,tol", [("chessboard_9x6", BOARD_ROT_TOL_DEG), ("chessboard_11x8", BOARD_ROT_TOL_DEG),
                                        ("charuco_5x7", BOARD_ROT_TOL_DEG), ("apriltag_sheet", SHEET_ROT_TOL_DEG),
                                        ("aruco_sheet", SHEET_ROT_TOL_DEG)])
@pytest.mark.parametrize("motion", ["turn", "roll"])
def test_target_motion_against_the_rendered_pose(renders, target, tol, motion):
    from ibvsplan.estimation.target_pose import target_motion
    from ibvsplan.estimation.target_search import find_target

    p = renders[target, motion]
    c = find_target(p.img0, p.img1)
    m = target_motion(c.p0_px, c.p1_px, p.K, c.target_xyz, c.target_group)
    assert rot_err_deg(m.R_0_from_1, p.R_0_from_1) < tol
    # the translation direction and the depths up to the one scale (median Z0 = 1)
    t = p.t_0_from_1
    assert np.degrees(np.arccos(np.clip(m.t_0_from_1 @ t / np.linalg.norm(m.t_0_from_1) / np.linalg.norm(t), -1, 1))) < 5 * tol
    assert abs(np.median(m.Z0[m.kept]) - 1.0) < 1e-9 and np.all(m.Z1[m.kept] > 0)


def test_target_route_through_the_two_view_stage(renders):
    """Route ``target`` (registered by estimation.target_pose, loaded by estimation.routes) with a calibrated K:
    G = K R K^-1 of the motion; ``pipeline.resolve_route`` takes it for a target's corners when a K is given."""
    from ibvsplan.estimation.calibration import Calibration
    from ibvsplan.estimation.camera import CameraModel
    from ibvsplan.estimation.features import Correspondences
    from ibvsplan.estimation.routes import two_view_model
    from ibvsplan.estimation.target_search import find_target
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import resolve_route

    p = renders["chessboard_9x6", "turn"]
    c = find_target(p.img0, p.img1)
    cal = Calibration(CameraModel(p.K, None, p.image_size, "gt"), "calibrated", True, "not attempted")
    m = two_view_model(c.p0_px, c.p1_px, cal, "target", target_xyz=c.target_xyz, target_group=c.target_group)
    assert m.route == "target" and m.n == 54 and m.depths == "observable"
    R = np.linalg.inv(p.K) @ m.G_0_from_1 @ p.K
    assert rot_err_deg(R, p.R_0_from_1) < BOARD_ROT_TOL_DEG
    opts = EstimationOptions()
    route = resolve_route(opts, p.img0, corr=c, K_given=True)
    assert route.name == "target" and route.needs_K
    assert resolve_route(opts, p.img0, corr=c, K_given=False).name == "essential"   # no K: the homography route
    assert resolve_route(opts, p.img0, "essential", corr=c, K_given=True).name == "essential"   # a caller's choice
    natural = Correspondences(c.p0_px, c.p1_px, c.ids, "sift")   # the same pixels without a target's geometry
    assert resolve_route(opts, p.img0, corr=natural, K_given=True).name == "essential"


def test_a_small_face_on_marker_is_refused_not_guessed():
    """One small marker nearly face-on fits two poses (IPPE's flip) or fixes the rotation poorly: refused (exit 5)
    with the numbers, never a guess."""
    import cv2

    from ibvsplan.estimation.target_pose import target_motion
    from ibvsplan.estimation.targets import MARKER_XYZ

    K = np.array([[700.0, 0, 320], [0, 700.0, 240], [0, 0, 1]])
    rng = np.random.default_rng(3)

    def view(rvec_deg, t):
        R = cv2.Rodrigues(np.radians(np.asarray(rvec_deg, float)).reshape(3, 1))[0]
        q = (0.03 * MARKER_XYZ @ R.T + t) @ K.T      # a 3 cm marker at 0.8 m: about 26 px
        return q[:, :2] / q[:, 2:3] + rng.normal(0, 0.3, (4, 2))

    p0, p1 = view([2, 1, 0], [0.0, 0.0, 0.8]), view([-3, 4, 30], [0.02, 0.0, 0.8])
    with pytest.raises(EstimationError) as ei:
        target_motion(p0, p1, K, MARKER_XYZ / 1.0, np.zeros(4, int))
    assert ei.value.exit_code == 5 and ("ambiguous" in ei.value.what or "fixes the rotation only" in ei.value.what)


def test_a_marker_that_moves_with_the_background_is_left_out(renders):
    """A marker sheet plus one marker that stays put (a sticker on the static background): the sheet's motion, the
    odd marker named in a warning."""
    from ibvsplan.estimation.target_pose import target_motion
    from ibvsplan.estimation.target_search import find_target
    from ibvsplan.estimation.targets import MARKER_XYZ

    p = renders["aruco_sheet", "turn"]
    c = find_target(p.img0, p.img1)
    static = c.p0_px[:4] + [[-120.0, 150.0]]               # a copy of a marker, elsewhere, that does not move
    p0, p1 = np.vstack([c.p0_px, static]), np.vstack([c.p1_px, static])
    m = target_motion(p0, p1, p.K, np.vstack([c.target_xyz, MARKER_XYZ]), np.r_[c.target_group, [99] * 4])
    assert rot_err_deg(m.R_0_from_1, p.R_0_from_1) < SHEET_ROT_TOL_DEG
    assert not m.kept[-4:].any() and any("move differently" in w for w in m.warnings)


def test_visp_chessboards_by_the_target_route(shared_data):
    """All 28 pairs of each ViSP set with its K: within VISP_ROT_TOL_DEG of the PnP poses (the homography of the same
    corners: up to 1.2 and 3.5 deg, 16 of 28 of the 2022 set beyond 1.5)."""
    import itertools

    from ibvsplan.estimation.target_pose import target_motion
    from ibvsplan.estimation.targets import target_correspondences
    from ibvsplan.io.camera_file import load_camera
    from ibvsplan.io.images import read_gray

    for folder, cam in (("visp_franka_eye_in_hand", "franka_camera.xml"), ("visp_eye_in_hand_2022", "camera.xml")):
        d = shared_data / folder
        if not d.is_dir():
            pytest.skip(f"{d} absent")
        frames = json.loads((d / "gt_derived.json").read_text())["frames"]
        K = load_camera(d / cam).K
        imgs = {n: read_gray(d / n) for n in frames}
        for a, b in itertools.combinations(sorted(frames), 2):
            c = target_correspondences(imgs[a], imgs[b], "chessboard:9x6")
            m = target_motion(c.p0_px, c.p1_px, K, c.target_xyz, c.target_group)
            Rg = (np.array(frames[a]["cMo_pnp"]) @ np.linalg.inv(np.array(frames[b]["cMo_pnp"])))[:3, :3]
            assert rot_err_deg(m.R_0_from_1, Rg) < VISP_ROT_TOL_DEG, (folder, a, b)
