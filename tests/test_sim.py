"""Closed-loop IBVS simulator: properties against ground truth (issue 5)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from ibvsplan.sim import ControllerConfig, baseline, feasibility_test, interaction_matrix, track_plan, world_from_scene
from ibvsplan.sim.camera import SimWorld, integrate_twist, invert_pose, pose, se3_exp, world_from_geometry
from ibvsplan.sim.experiment import format_table, run_experiment
from ibvsplan.synthetic import paper_replica, random_scene, rotation_from_axis_angle
from ibvsplan.types import FOV

K = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])


@pytest.fixture(scope="module")
def replica():
    return world_from_scene(paper_replica())


@pytest.fixture(scope="module")
def cmin_plan(replica):
    from ibvsplan.core.planner import plan

    return plan(replica.geometry(), algorithm="cmin", samples=101, margin=replica.margins)


def test_se3_exp_rotation_and_inverse():
    rng = np.random.default_rng(1)
    for _ in range(20):
        xi = rng.normal(size=6)
        T = se3_exp(xi)
        assert np.allclose(T[:3, :3], rotation_from_axis_angle(xi[3:]), atol=1e-12)
        assert np.allclose(se3_exp(-xi) @ T, np.eye(4), atol=1e-12)
        assert np.allclose(invert_pose(T) @ T, np.eye(4), atol=1e-12)
    xi = np.array([1e-9, -2e-9, 3e-9, 1e-9, 2e-9, -1e-9])  # small-angle branch: T = I + hat(xi) to first order
    T = se3_exp(xi)
    assert np.allclose(T[:3, 3], xi[:3], atol=1e-17) and np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-15)


def test_interaction_matrix_matches_finite_differences():
    """s_dot = L v for a small camera twist (the sign conventions of L and of integrate_twist agree)."""
    rng = np.random.default_rng(2)
    w = SimWorld(K=K, X_obj=rng.uniform(-0.1, 0.1, (6, 3)), cMo_0=pose(np.eye(3), [0, 0, 0.8]),
                 cMo_1=pose(np.eye(3), [0, 0, 0.8]), image_size=(640, 480), fov_full=FOV.from_image_size(640, 480))
    p, Z = w.project(w.cMo_0)
    x = (p - K[:2, 2]) / 600.0
    for _ in range(5):
        v = rng.normal(size=6) * 0.1
        h = 1e-6
        p2, _ = w.project(integrate_twist(w.cMo_0, v, h))
        x2 = (p2 - K[:2, 2]) / 600.0
        assert np.allclose((x2 - x).ravel() / h, interaction_matrix(x, Z) @ v, atol=1e-5)


def test_converges_on_an_easy_case():
    sc = random_scene(3, max_rotation_deg=20.0)
    w = world_from_scene(sc)
    b = baseline(w, ControllerConfig(zeta_error=0.2))
    assert b.failure is None and b.info["converged"]
    assert b.final_error_px < 0.01
    # the final pose is the goal pose (8 points in general position: the goal is unique)
    assert np.linalg.norm(b.centre_0[-1] - w.goal_centre_0) < 1e-4


@pytest.mark.parametrize("deg", [90.0, 120.0])
def test_pure_rotation_about_optical_axis_makes_plain_ibvs_retreat(deg):
    """Chaumette's classic: straight-line image motion of a rotated square shrinks it, so the camera backs
    away along its optical axis (with no lateral motion) before coming back."""
    c0 = pose(np.eye(3), [0.0, 0.0, 1.0])
    c1 = invert_pose(pose(rotation_from_axis_angle([0.0, 0.0, np.radians(deg)]), np.zeros(3))) @ c0
    w = SimWorld(K=K, X_obj=SQUARE, cMo_0=c0, cMo_1=c1, image_size=(640, 480), fov_full=FOV.from_image_size(640, 480))
    b = baseline(w, ControllerConfig(zeta_error=0.0))
    C = b.centre_0
    assert b.info["converged"] and b.final_error_px < 0.01
    assert C[:, 2].min() < -0.3  # retreats more than 30 % of the 1 m distance ...
    assert np.abs(C[:, :2]).max() < 1e-6  # ... purely along the optical axis
    assert np.linalg.norm(C[-1]) < 1e-4  # and ends where it started (a pure rotation)


def test_tracking_cmin_plan_of_paper_replica_stays_visible_and_ends_at_goal(replica, cmin_plan):
    tr = track_plan(replica, cmin_plan, ControllerConfig(zeta_error=0.2))
    assert tr.failure is None
    assert replica.fov_full.contains(tr.p_px, tol=0.0).all()  # every point on the sensor, all the time
    assert tr.final_error_px < 1.0
    # the camera followed the plan's camera path (up to the tracking lag)
    from ibvsplan.core.metrics import camera_path

    C_plan, _ = camera_path(cmin_plan, replica.K)
    d = np.linalg.norm(tr.centre_0[:, None, :] - C_plan[None, :, :], axis=2).min(axis=1)
    assert d.max() < 0.03


def test_tracking_without_feed_forward_lags_more(replica, cmin_plan):
    ff = track_plan(replica, cmin_plan, ControllerConfig(zeta_error=0.0, settle_s=0.5))
    fb = track_plan(replica, cmin_plan, ControllerConfig(zeta_error=0.0, feed_forward=False, settle_s=0.5))
    assert ff.max_error_px < 5.0 < fb.max_error_px


def test_fig8_small_for_exact_geometry_and_grows_with_depth_error(replica, cmin_plan):
    from ibvsplan.core.planner import plan

    cfg = ControllerConfig(zeta_error=0.2, tol_px=1e-2)
    exact = feasibility_test(replica, cmin_plan, cfg)
    assert exact.failure is None and len(exact.tau) == 26 and exact.converged.all()
    assert exact.worst_max_px < 0.05
    worst = []
    for noise in (0.03, 0.1):
        p = plan(replica.geometry(depth_noise=noise, seed=0), algorithm="cmin", margin=replica.margins)
        worst.append(feasibility_test(replica, p, cfg).worst_max_px)
    assert 0.5 < worst[0] < worst[1]


def test_fig8_invariant_to_a_common_zeta_error(replica, cmin_plan):
    """A common depth-scale error in L changes the transient only: the settled error stays ~0."""
    f = feasibility_test(replica, cmin_plan, ControllerConfig(zeta_error=-0.3, tol_px=1e-2))
    assert f.worst_max_px < 0.05


def test_noise_is_seeded(replica, cmin_plan):
    cfg = ControllerConfig(noise_px=0.5, seed=7, settle_s=1.0)
    a, b = track_plan(replica, cmin_plan, cfg), track_plan(replica, cmin_plan, cfg)
    c = track_plan(replica, cmin_plan, ControllerConfig(noise_px=0.5, seed=8, settle_s=1.0))
    assert np.array_equal(a.p_px, b.p_px) and not np.array_equal(a.p_px, c.p_px)
    assert a.final_error_px < 2.0


def test_world_from_geometry_reproduces_the_goal_view():
    sc = random_scene(5)
    g = sc.geometry(zeta=3.0)
    w = world_from_geometry(g)
    p1, Z1 = w.project(w.cMo_1)
    assert np.allclose(p1, g.p1_px, atol=1e-8) and np.allclose(Z1, g.Z1_rel, rtol=1e-9)


def test_baseline_on_paper_replica_strays_far_from_the_line(replica):
    from ibvsplan.sim import line_deviation

    b = baseline(replica, ControllerConfig())
    dev = line_deviation(b.centre_0, np.zeros(3), replica.goal_centre_0).max()
    assert dev > 0.3  # > 30 cm, vs ~4 cm for the cmin plan


def test_experiment_table(replica):
    exp = run_experiment(replica, ("a", "cmin"), ControllerConfig(settle_s=1.0), fig8=False)
    text = format_table(exp)
    lines = text.splitlines()
    assert lines[0].split()[0] == "run" and [ln.split()[0] for ln in lines[2:]] == ["a", "cmin", "baseline"]
    rows = {r.name: r for r in exp.runs}
    assert not rows["a"].plan.visible and rows["cmin"].plan.visible and rows["cmin"].summary.visible


def _cli(args, **kw):
    from ibvsplan.cli.main import cli

    return CliRunner().invoke(cli, args, catch_exceptions=False, **kw)


def test_cli_simulate_writes_table_and_files(tmp_path):
    out = tmp_path / "sim"
    r = _cli(["simulate", "-a", "cmin", "--no-fig8", "--no-baseline", "--duration", "4", "--out", str(out)])
    assert r.exit_code == 0, r.stderr
    assert r.stdout.splitlines()[2].split()[0] == "cmin"
    names = sorted(p.name for p in out.iterdir())
    assert names == ["camera.csv", "sim_cmin.png", "summary.csv", "track_cmin.csv"]
    import cv2

    assert cv2.imread(str(out / "sim_cmin.png")) is not None


def test_cli_simulate_geometry_file(tmp_path):
    from ibvsplan.io.geometry_file import save_geometry

    gpath = tmp_path / "g.yaml"
    save_geometry(random_scene(4).geometry(zeta=2.0), gpath)
    r = _cli(["simulate", "--geometry", str(gpath), "-a", "cmin", "--no-fig8", "--duration", "3"])
    assert r.exit_code == 0, r.stderr
    assert "zeta" in r.stdout.splitlines()[0]


@pytest.mark.parametrize("case", ["missing", "no_k", "bad_zeta"])
def test_cli_simulate_bad_input(tmp_path, case):
    from ibvsplan.io.geometry_file import save_geometry

    out = tmp_path / "out"
    args = ["simulate", "--out", str(out), "--no-fig8"]
    if case == "missing":
        args += ["--geometry", str(tmp_path / "nope.yaml")]
    elif case == "no_k":
        import dataclasses

        g = dataclasses.replace(random_scene(4).geometry(), camera=None)
        save_geometry(g, tmp_path / "g.yaml")
        args += ["--geometry", str(tmp_path / "g.yaml")]
    else:
        args += ["--zeta-error", "-2"]
    r = _cli(args)
    assert r.exit_code in (3, 4)
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert not out.exists()
