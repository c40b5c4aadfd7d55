"""The estimation stages one by one (contracts, rules) and the failures of issue 8 that they fix.

Each ``test_item*`` reproduces an observed failure on rendered data with exact ground truth; they fail on
the code before the stages (checked against main) and pass now.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from ibvsplan.errors import EstimationError
from ibvsplan.estimation.camera import CameraModel
from ibvsplan.options import EstimationOptions
from ibvsplan.pipeline import estimate_geometry
from ibvsplan.synthetic_images import render_pair

ROT_TOL_DEG_MOVING_CALIBRATED = 0.5    # moving object before a static background, K known (measured 0.08)
ROT_TOL_DEG_MOVING_COARSE = 3.0        # same, K unknown but the true focal given as --focal (the guess is refused)
ROT_TOL_DEG_SMALL_OBJECT = 2.5         # one of two 0.18 m objects picked by --roi, K known (measured 0.8, 2.1: the homography of its plate)
FOCAL_ERROR = 0.2                      # the wrong --focal of item 8 (20 % off)

_CACHE: dict = {}


def cached(key, make):
    if key not in _CACHE:
        _CACHE[key] = make()
    return _CACHE[key]


def rot_err_deg(Ra, Rb):
    R = Ra.T @ Rb
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def R_est(geom):
    return np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K


def gt_camera(p):
    return CameraModel(p.K, None, p.image_size, "ground-truth")


def moving_pair(objects="one"):
    from ibvsplan.synthetic_images import render_moving_object_pair

    return cached(("moving", objects), lambda: render_moving_object_pair(objects))


# ---------------------------------------------------------------------------------------------- contracts
def test_stage_contracts_validate_shapes():
    from ibvsplan.estimation.calibration import Calibration
    from ibvsplan.estimation.motion import MotionSegmentation
    from ibvsplan.estimation.selection import Selection
    from ibvsplan.estimation.twoview import TwoViewModel
    from ibvsplan.estimation.verification import Verification
    from ibvsplan.errors import GeometryError

    cam = CameraModel(np.diag([500.0, 500.0, 1.0]), None, (640, 480), "t")
    with pytest.raises(ValueError):
        Calibration(cam, "guessed", True)
    with pytest.raises(TypeError):
        Calibration(np.eye(3), "calibrated", True)
    with pytest.raises(ValueError):
        MotionSegmentation("auto", "all", np.array([2, 1]), np.zeros(3))       # unsorted
    with pytest.raises(ValueError):
        MotionSegmentation("auto", "all", np.array([0, 5]), np.zeros(3))       # out of range
    ok = dict(route="essential", model="essential", G_0_from_1=np.eye(3), g_0_from_1=np.zeros(3),
              inliers=np.array([0, 1]), Z0_rel=np.ones(2), Z1_rel=np.ones(2), residual_px=np.zeros(2), theta_deg=0.0)
    TwoViewModel(**ok)
    with pytest.raises(ValueError):
        TwoViewModel(**{**ok, "Z0_rel": np.array([1.0, -1.0])})
    with pytest.raises(GeometryError):
        TwoViewModel(**{**ok, "Z1_rel": np.ones(3)})
    with pytest.raises(GeometryError):
        TwoViewModel(**{**ok, "g_0_from_1": np.array([0.0, np.nan, 0.0])})
    with pytest.raises(ValueError):
        Verification(np.ones(3, bool), np.zeros(2))
    with pytest.raises(ValueError):
        Selection(np.array([], int))


def test_two_view_routes_are_pluggable():
    """A route that returns G, g, Z0, Z1 without using K plugs in beside the essential one (issue 9)."""
    from ibvsplan.estimation import twoview

    p = cached(("two_plane", "general"), lambda: render_pair("two_plane", "general"))
    calls = {}

    @twoview.register_route("test-identity")
    def _route(p0, p1, calibration, **options):
        calls["options"] = options
        n = p0.shape[0]
        return twoview.TwoViewModel(route="test-identity", model="test", G_0_from_1=np.eye(3), g_0_from_1=np.zeros(3),
                                    inliers=np.arange(n), Z0_rel=np.ones(n), Z1_rel=np.ones(n), residual_px=np.zeros(n),
                                    theta_deg=0.0, depths="unobservable", method="probe")

    try:
        geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p), features="sift", points=8),
                                      route="test-identity", route_options={"probe": "x"})
    finally:
        twoview.TWO_VIEW_ROUTES.pop("test-identity")
    assert calls["options"]["probe"] == "x"
    assert rep.route == "test-identity" and rep.method == "probe" and rep.depths == "unobservable"
    assert geom.m == 8
    with pytest.raises(EstimationError):
        estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p)), route="nope")


def test_report_records_the_calibration_method():
    p = cached(("two_plane", "general"), lambda: render_pair("two_plane", "general"))
    assert estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p)))[1].method == "calibrated"
    assert estimate_geometry(p.img0, p.img1, EstimationOptions())[1].method == "self-calibrated"
    q = cached(("two_plane", "forward"), lambda: render_pair("two_plane", "forward"))
    rep = estimate_geometry(q.img0, q.img1, EstimationOptions())[1]
    assert rep.method == "coarse-guess" and rep.focal_sensitivity["verdict"] == "independent"


def test_duplicate_matches_count_once():
    from ibvsplan.estimation.correspondences import drop_duplicates
    from ibvsplan.estimation.features import Correspondences

    p0 = np.array([[10.0, 10.0], [10.1, 10.0], [50.0, 60.0]])
    p1 = np.array([[12.0, 11.0], [12.1, 11.1], [52.0, 61.0]])
    c = drop_duplicates(Correspondences(p0, p1, ["a", "b", "c"], "sift", np.array([0.5, 0.3, 0.6]), {}))
    assert c.ids == ("b", "c") and c.stats["duplicates_dropped"] == 1


# ---------------------------------------------------------------------------------------------- item 2
@pytest.mark.parametrize("translation_m", [0.0, 0.0005])
def test_item2_near_identical_views_plan_the_pure_rotation(translation_m):
    """Two frames of a static camera (sensor noise only), or a 0.5 mm translation: g = 0, depths unobservable,
    one warning, no numpy warning.  (Before: a homography decomposition of noise, g != 0.)"""
    from ibvsplan.synthetic_images import render_static_camera_pair

    p = cached(("static", translation_m), lambda: render_static_camera_pair(translation_m))
    for cam in (None, gt_camera(p)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")          # any RuntimeWarning fails the test
            geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam))
        assert np.all(geom.g_0_from_1 == 0)
        assert sum("identical" in w or "unobservable" in w for w in rep.warnings) == 1, rep.warnings
        assert np.all(np.isfinite(geom.Z0_rel)) and np.all(geom.Z1_rel == geom.Z1_rel[0])
        assert rot_err_deg(R_est(geom), np.eye(3)) < 0.05
        assert rep.depths == "unobservable" and rep.model == "rotation"
        assert rep.motion["decision"] == "static"


def test_item2_unobservable_translation_after_the_fit():
    """A translation whose image effect is below a pixel is unobservable whatever the model: g = 0."""
    from ibvsplan.synthetic import look_at, project

    rng = np.random.default_rng(3)
    X = np.c_[rng.uniform(-0.3, 0.3, 60), rng.uniform(-0.2, 0.2, 60), rng.uniform(-0.1, 0.1, 60)]
    K = np.array([[700.0, 0, 320], [0, 700, 240], [0, 0, 1]])
    c0 = look_at([0.0, 0.0, -1.0], [0, 0, 0])
    c1 = c0.copy()
    c1[:3, 3] += [0.0004, 0.0, 0.0]                       # 0.4 mm at 1 m: 0.3 px
    p0, _ = project(K, c0, X)
    p1, _ = project(K, c1, X)
    img = np.zeros((480, 640), np.uint8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        opts = EstimationOptions(camera=CameraModel(K, None, (640, 480), "t"),
                                 matches=(p0 + 0.05 * rng.normal(size=p0.shape), p1), points="all")
        geom, rep = estimate_geometry(img, img, opts)
    assert np.all(geom.g_0_from_1 == 0)
    assert rep.depths == "unobservable"


# ---------------------------------------------------------------------------------------------- item 4
@pytest.mark.parametrize("calibrated", [True, False])
def test_item4_moving_object_before_a_static_background(calibrated):
    """Fixed camera, the object turns 16 deg: auto plans for the object and says so (before: R ~ I).  Without K
    (``calibrated`` False) the object, a plane, does not fix the focal and its rotation depends on it: refused
    (exit 5, the focal-sensitivity numbers); with the true focal given as --focal it plans."""
    p = moving_pair("one")
    cam = gt_camera(p) if calibrated else None
    if not calibrated:
        with pytest.raises(EstimationError) as ei:
            estimate_geometry(p.img0, p.img1, EstimationOptions(points="all"))
        assert "focal is not observable" in ei.value.what and "--focal" in ei.value.hint
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=cam, focal=None if calibrated else float(p.K[0, 0]),
                                                    points="all"))
    tol = ROT_TOL_DEG_MOVING_CALIBRATED if calibrated else ROT_TOL_DEG_MOVING_COARSE
    assert rot_err_deg(R_est(geom), p.R_0_from_1) < tol
    assert rep.motion["decision"] == "moving"
    assert sum(w.startswith("motion:") for w in rep.warnings) == 1
    x, y, w, h = p.regions[0]
    inside = (geom.p0_px[:, 0] >= x - 2) & (geom.p0_px[:, 0] <= x + w + 2) & (geom.p0_px[:, 1] >= y - 2) & (geom.p0_px[:, 1] <= y + h + 2)
    assert inside.all()                                      # only the object's points are planned for
    sets = {s["label"]: s for s in rep.motion["sets"]}
    assert sets["static"]["matches"] > sets["moving-1"]["matches"]   # the background dominates the matches


def test_item4_motion_modes():
    p = moving_pair("one")
    cam = gt_camera(p)
    g_all, r_all = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam, motion="all"))
    assert r_all.motion == {"mode": "all", "decision": "all", "matches_used": r_all.matches, "sets": []}
    assert rot_err_deg(R_est(g_all), np.eye(3)) < 1.0        # one motion for everything: the static background
    g_mov, r_mov = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam, motion="moving"))
    assert r_mov.motion["decision"] == "moving"
    assert rot_err_deg(R_est(g_mov), p.R_0_from_1) < ROT_TOL_DEG_MOVING_CALIBRATED
    from ibvsplan.errors import InputError

    with pytest.raises(InputError):
        estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam, motion="sometimes"))


def test_item4_competing_moving_objects_are_refused_with_a_listing():
    p = moving_pair("two")
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p)))
    msg = ei.value.one_line()
    assert "compete" in msg and "--roi" in msg and "moving-1" in msg and "moving-2" in msg and "rotation" in msg
    # the listed regions are --roi spellings: each picks one object, which then plans
    import re

    regions = [tuple(int(v) for v in m) for m in re.findall(r"moving-\d: \d+ matches, rotation [\d.]+ deg, region (\d+),(\d+),(\d+),(\d+)", msg)]
    assert len(regions) >= 2
    for k in range(2):
        geom, rep = estimate_geometry(p.img0, p.img1,
                                      EstimationOptions(camera=gt_camera(p), roi=(regions[k], regions[k])))
        errs = [rot_err_deg(R_est(geom), p.motion(j)[0]) for j in range(2)]
        assert min(errs) < ROT_TOL_DEG_SMALL_OBJECT, (errs, rep.motion)


# ---------------------------------------------------------------------------------------------- item 5
def test_item5_false_matches_on_their_epipolar_line_are_not_kept(monkeypatch):
    """Slide true matches along their (true) epipolar lines by 12-60 px: they satisfy the epipolar constraint
    but contradict their neighbours' depths; none may be kept (before: all kept, wrong depths)."""
    import ibvsplan.estimation.features as features

    p = cached(("two_plane", "general"), lambda: render_pair("two_plane", "general"))
    real = features.match_features
    c = real(p.img0, p.img1, "sift")
    # true correspondences: p1 reprojects p0 with the true depth within 0.5 px
    Z = p.true_depth0(c.p0_px)
    Kinv = np.linalg.inv(p.K)
    X0 = (np.c_[c.p0_px, np.ones(c.n)] @ Kinv.T) * Z[:, None]
    R, t = p.R_0_from_1, p.t_0_from_1
    X1 = (X0 - t) @ R                       # x1 = R^T (x0 - t)
    q = X1 @ p.K.T
    good = np.flatnonzero(np.linalg.norm(q[:, :2] / q[:, 2:] - c.p1_px, axis=1) < 0.5)
    rng = np.random.default_rng(5)
    victims = rng.choice(good, 8, replace=False)
    F = Kinv.T @ np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]]) @ R @ Kinv   # p0^T F p1 = 0
    p0 = c.p0_px.copy()
    for v, s in zip(victims, [12.0, -15.0, 20.0, -25.0, 30.0, -40.0, 50.0, -60.0]):
        a, b, cc = F @ np.r_[c.p1_px[v], 1.0]
        d = np.array([-b, a]) / np.hypot(a, b)
        on_line = c.p0_px[v] - (a * c.p0_px[v, 0] + b * c.p0_px[v, 1] + cc) / (a * a + b * b) * np.array([a, b])
        p0[v] = on_line + s * d
        assert abs(np.r_[p0[v], 1.0] @ F @ np.r_[c.p1_px[v], 1.0]) / np.hypot(a, b) < 1e-6   # still on its line
    inside = (p0[:, 0] >= 0) & (p0[:, 0] <= 639) & (p0[:, 1] >= 0) & (p0[:, 1] <= 479)
    victims = [v for v in victims if inside[v]]
    slid = features.Correspondences(p0, c.p1_px, c.ids, c.kind, c.score, dict(c.stats))
    monkeypatch.setattr(features, "match_features", lambda *a, **k: slid)
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p), points="all"))
    kept = set(geom.ids)
    assert not kept & {c.ids[v] for v in victims}, sorted(kept & {c.ids[v] for v in victims})
    assert rot_err_deg(R_est(geom), p.R_0_from_1) < 0.1
    assert len(victims) >= 6


def test_item5_true_matches_are_supported():
    """The neighbour check keeps (nearly) every true match, depth edges included."""
    p = cached(("two_plane", "paper"), lambda: render_pair("two_plane", "paper"))
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=gt_camera(p), points="all"))
    ev = rep.evidence
    assert ev["support_checked"] and ev["unsupported"] <= 0.01 * ev["inliers"]


# ---------------------------------------------------------------------------------------------- item 7
@pytest.mark.parametrize("scenes", [(("chessboard", "general"), ("two_plane", "general")),
                                    (("planar", "general"), ("chessboard", "roll"))])
def test_item7_unrelated_images_are_refused_with_the_numbers(scenes):
    """Views of different scenes: a few chance inliers, a big 'motion' (before: exit 0 with a plan)."""
    a = cached(scenes[0], lambda: render_pair(*scenes[0]))
    b = cached(scenes[1], lambda: render_pair(*scenes[1]))
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(a.img0, b.img1, EstimationOptions())
    msg = ei.value.one_line()
    assert ei.value.exit_code == 5
    # the numbers: the evidence test (inliers, ratio, spread, NFA), or the two-view stage's own count
    assert ("inliers of" in msg and "log10 NFA" in msg and "spread" in msg and "same scene" in msg) or \
        re.search(r"only \d+ inliers .* among \d+ matches; the images may show different scenes", msg), msg


def test_item7_user_matches_and_targets_keep_their_own_rules():
    """Eight exact user matches of a plane plan (no minimum of 12), as before."""
    from ibvsplan.synthetic import project

    p = cached(("planar", "general"), lambda: render_pair("planar", "general"))
    g = np.linspace(-0.1, 0.1, 4)
    X = np.array([[x, y, 0.0] for x in g for y in g[:2]])
    p0, _ = project(p.K, p.cMo_0, X)
    p1, _ = project(p.K, p.cMo_1, X)
    geom, rep = estimate_geometry(p.img0, p.img1,
                                  EstimationOptions(camera=gt_camera(p), matches=(p0, p1), points="all"))
    assert geom.m == 8
    assert rot_err_deg(R_est(geom), p.R_0_from_1) < 0.1
    assert rep.evidence["inliers"] == 8


def test_evidence_nfa():
    from ibvsplan.estimation.evidence import alpha_epipolar, log10_nfa

    a = alpha_epipolar(1.5, (640, 480))
    assert log10_nfa(62, 8, 7, a) > 0            # 8 of 62: chance
    assert log10_nfa(62, 40, 7, a) < -20         # 40 of 62: no chance
    assert log10_nfa(10, 5, 5, a) == float("inf")


# ---------------------------------------------------------------------------------------------- item 8
def test_item8_wrong_focal_is_noticed():
    """--focal 20 % off on views that make the focal observable: a warning with both numbers (before: silent)."""
    p = cached(("two_plane", "general"), lambda: render_pair("two_plane", "general"))
    pp = (p.K[0, 2], p.K[1, 2])
    _, rep = estimate_geometry(p.img0, p.img1,
                               EstimationOptions(focal=(1 + FOCAL_ERROR) * p.K[0, 0], principal_point=pp))
    hits = [w for w in rep.warnings if "differs by" in w]
    assert len(hits) == 1 and "+2" in hits[0], rep.warnings
    assert rep.focal_check["difference_pct"] == pytest.approx(100 * FOCAL_ERROR, abs=2.0)
    _, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(focal=p.K[0, 0], principal_point=pp))
    assert not any("differs by" in w for w in rep.warnings)
    assert abs(rep.focal_check["difference_pct"]) < 1.0


def test_item8_unobservable_focal_is_not_checked():
    p = cached(("planar", "general"), lambda: render_pair("planar", "general"))
    _, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(focal=1.2 * p.K[0, 0]))
    assert not rep.focal_check and not any("differs by" in w for w in rep.warnings)
