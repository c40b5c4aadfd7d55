"""Trust in an estimate without calibration: the focal-sensitivity stage (a coarse-guess focal is refused where
the rotation depends on it), the fold check's translation direction and failed folds, the summary's route label."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ibvsplan.errors import EstimationError
from ibvsplan.estimation.calibration import (FOCAL_SENSITIVITY_MAX_DEG, Calibration, focal_range_px,
                                             focal_sensitivity)
from ibvsplan.estimation.camera import CameraModel
from ibvsplan.options import EstimationOptions
from ibvsplan.pipeline import estimate_geometry
from ibvsplan.synthetic_images import render_pair

FORWARD_ROT_TOL_DEG = 0.1      # forward motion with the coarse guess (measured 0.005)
SMALL_ROT_TOL_DEG = 0.5


def rot_err_deg(Ra, Rb):
    R = Ra.T @ Rb
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def R_est(geom):
    return np.linalg.inv(geom.K) @ geom.G_0_from_1 @ geom.K


# ---------------------------------------------------------------------------------------------- A: focal sensitivity
@pytest.mark.parametrize("focal_px", [350.0, 1500.0])
def test_planar_pair_with_a_far_off_guess_is_refused_with_the_numbers(focal_px):
    """A plane, true f 350 px (wide) or 1500 px (narrow), guess 768 px: before, planned 25 / 11 deg off with a
    warning.  Now exit 5: the angles at the ends of the focal range, and the ways out."""
    p = render_pair("planar", "general", focal_px=focal_px)
    with pytest.raises(EstimationError) as ei:
        estimate_geometry(p.img0, p.img1, EstimationOptions())
    e = ei.value
    assert e.exit_code == 5
    assert "focal is not observable" in e.what and "rotation depends on it" in e.what
    lo, hi = focal_range_px((640, 480))
    assert f"f = {lo:.0f} px" in e.what and f"f = {hi:.0f} px" in e.what
    for way in ("--camera", "--focal", "--probe", "--infinity-roi"):
        assert way in e.hint
    # with the true K the same pair plans, accurately
    cam = CameraModel(p.K, None, (640, 480), "truth")
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions(camera=cam))
    assert rep.method == "calibrated" and rot_err_deg(R_est(geom), p.R_0_from_1) < SMALL_ROT_TOL_DEG


def test_forward_motion_with_the_guess_still_plans_and_records_the_check():
    """Forward motion: the rotation (~0) does not depend on f; planned as before, with the coarse-guess warning
    and the check in the geometry file (estimation.focal_sensitivity)."""
    p = render_pair("two_plane", "forward")
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions())
    assert rep.method == "coarse-guess"
    fs = rep.focal_sensitivity
    assert fs["verdict"] == "independent" and fs["rotation_spread_deg"] <= FOCAL_SENSITIVITY_MAX_DEG
    assert fs["guess_px"] == 768.0 and fs["guess_px"] in fs["focals_px"] and len(fs["theta_deg"]) == len(fs["focals_px"])
    assert min(fs["focals_px"]) == pytest.approx(focal_range_px((640, 480))[0], abs=0.01)
    assert any("coarse guess" in w for w in rep.warnings)
    assert rot_err_deg(R_est(geom), p.R_0_from_1) < FORWARD_ROT_TOL_DEG
    assert geom.meta["estimation"]["focal_sensitivity"] == fs


def test_planar_forward_move_plans_with_the_guess():
    """A plane approached head-on (tiny rotation): the decomposition's rotation barely depends on f."""
    p = render_pair("planar", "forward")
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions())
    assert rep.method == "coarse-guess" and rep.focal_sensitivity["verdict"] == "independent"
    assert rot_err_deg(R_est(geom), p.R_0_from_1) < SMALL_ROT_TOL_DEG


def test_pure_rotation_is_not_checked_G_does_not_use_K():
    p = render_pair("two_plane", "rotation")
    geom, rep = estimate_geometry(p.img0, p.img1, EstimationOptions())
    assert rep.model == "rotation" and rep.focal_sensitivity["verdict"] == "not-applicable"


def test_stage_function_on_arrays():
    """focal_sensitivity on in-memory matches: a plane seen under a 25 deg rotation depends on f, the true focal's
    rotation is among the re-fits."""
    from ibvsplan.estimation.twoview import two_view_model

    rng = np.random.default_rng(0)
    W, H, f = 640, 480, 500.0
    K = np.array([[f, 0, 319.5], [0, f, 239.5], [0, 0, 1.0]])
    X1 = np.c_[rng.uniform(-0.3, 0.3, (80, 2)), np.full(80, 1.0)]            # a plane in the goal frame
    a = np.radians(25.0)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    t = np.array([-0.35, 0.05, 0.1])
    X0 = X1 @ R.T + t
    proj = lambda X: (X @ K.T)[:, :2] / X[:, 2:3]  # noqa: E731
    p0, p1 = proj(X0), proj(X1)
    guess = K.copy()
    guess[0, 0] = guess[1, 1] = 1.2 * W
    cal = Calibration(CameraModel(guess, None, (W, H), "coarse-guess"), "coarse-guess", False)
    model = two_view_model(p0, p1, cal)
    assert model.model == "homography"
    fs = focal_sensitivity(model, p0, p1, guess, (W, H), 1.5)
    assert fs.verdict == "dependent" and fs.rotation_spread_deg > FOCAL_SENSITIVITY_MAX_DEG
    assert np.all(np.diff(fs.focals_px) > 0) and fs.guess_px == 768.0
    assert np.nanmin(fs.theta_deg) < 25.0 < np.nanmax(fs.theta_deg)       # the truth lies within the range
    assert "deg at f =" in fs.message()


# ---------------------------------------------------------------------------------------------- B, C: the folds
def _model_and_points(noise=0.3):
    from ibvsplan.estimation.twoview import two_view_model

    rng = np.random.default_rng(1)
    W, H, f = 640, 480, 600.0
    K = np.array([[f, 0, 319.5], [0, f, 239.5], [0, 0, 1.0]])
    uv = rng.uniform(-0.4, 0.4, (300, 2))
    Z = 2.0 + 0.8 * uv[:, 0] + 1.5 * uv[:, 1] ** 2                           # a smooth curved surface
    X1 = np.c_[uv * Z[:, None], Z]
    a = np.radians(8.0)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    t = np.array([0.3, -0.05, 0.05])
    X0 = X1 @ R.T + t
    proj = lambda X: (X @ K.T)[:, :2] / X[:, 2:3]  # noqa: E731
    p0 = proj(X0) + rng.normal(0, noise, (300, 2))
    p1 = proj(X1) + rng.normal(0, noise, (300, 2))
    cal = Calibration(CameraModel(K, None, (W, H), "truth"), "calibrated", True)
    model = two_view_model(p0, p1, cal)
    assert model.model == "essential"
    return model, p0, p1, (lambda q0, q1: two_view_model(q0, q1, cal)), (W, H)


def test_a_fold_without_a_model_is_reported_as_such_never_inf():
    """Before: 'rotation varies by inf deg' (franka eye-in-hand, ORB).  A fold that gives no model is evidence:
    'k of 3 folds of the inliers give no model', refused, and no inf in the line or the file."""
    from ibvsplan.estimation.verification import verify

    model, p0, p1, refit, size = _model_and_points()
    calls = []

    def failing(q0, q1):
        calls.append(1)
        if len(calls) == 2:
            raise EstimationError("only 3 inliers in front of both cameras")
        return refit(q0, q1)

    with pytest.raises(EstimationError) as ei:
        verify(model, p0, p1, size, kind="sift", exact=False, ransac_px=1.5, refit=failing)
    line = ei.value.one_line()
    assert "1 of 3 folds of the inliers give no model" in line and "inf" not in line


def test_translation_direction_across_folds_is_measured_and_warned():
    from ibvsplan.estimation.verification import TRANSLATION_SPREAD_WARN_DEG, verify

    model, p0, p1, refit, size = _model_and_points()
    ver = verify(model, p0, p1, size, kind="sift", exact=False, ransac_px=1.5, refit=refit)
    assert ver.evidence["translation_spread_deg"] < TRANSLATION_SPREAD_WARN_DEG
    assert ver.evidence["folds_without_model"] == 0
    assert not any("translation direction" in w for w in ver.warnings)
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])

    def tilted(q0, q1):   # the folds agree on R but not on the direction of t
        m = refit(q0, q1)
        return dataclasses.replace(m, t_0_from_1=Rz @ m.t_0_from_1)

    ver = verify(model, p0, p1, size, kind="sift", exact=False, ransac_px=1.5, refit=tilted)
    assert 29.0 < ver.evidence["translation_spread_deg"] < 31.0
    w = [x for x in ver.warnings if "translation direction varies by" in x]
    assert len(w) == 1 and "across 3 folds" in w[0] and "px beyond the rotation" in w[0]


# ---------------------------------------------------------------------------------------------- D: the summary
@pytest.mark.parametrize("model,shown", [("homography", "route homography (calibrated)"),
                                         ("essential", "route essential (calibrated)"),
                                         ("rotation", "route rotation (calibrated)")])
def test_summary_names_the_model_the_calibrated_route_used(model, shown):
    from ibvsplan.cli.estimate import summary_line

    r = {"method": "calibrated", "route": "essential", "model": model, "matches": 54, "features": "chessboard:9x6",
         "inliers": 54, "points": 12, "theta_deg": 20.0, "residual_median_px": 0.3, "focal_px": 607.0,
         "focal_source": "file:camera.xml"}
    assert summary_line(r).endswith(shown)
