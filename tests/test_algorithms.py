"""Algorithms a, b, c, cmin on the paper replica and on hand-checked sub-problems."""

from __future__ import annotations

import numpy as np
import pytest

from ibvsplan.core.algorithms import ALGORITHMS, DEFAULT_ALGORITHM
from ibvsplan.core.algorithms.b import default_select_point
from ibvsplan.core.algorithms.c import correction_c
from ibvsplan.core.algorithms.cmin import correction_cmin, fov_normals, metric_matrix
from ibvsplan.core.metrics import camera_path, plan_metrics, straight_line_deviation
from ibvsplan.core.planner import plan
from ibvsplan.synthetic import paper_replica
from ibvsplan.types import FOV


@pytest.fixture(scope="module")
def replica():
    sc = paper_replica()
    geom = sc.geometry()
    plans = {a: plan(geom, a, samples=401, margin=sc.margins) for a in ALGORITHMS}
    return sc, geom, plans


def test_registry_and_default():
    assert set(ALGORITHMS) == {"a", "b", "c", "cmin"}
    assert DEFAULT_ALGORITHM == "cmin"


def test_replica_matches_the_paper_setup(replica):
    sc, _, _ = replica
    assert sc.rotation_deg == pytest.approx(134, abs=1.5)
    assert sc.distance_m == pytest.approx(0.26, abs=0.015)
    assert sc.margins.as_tuple() == (100, 100, 100, 50)


def test_replica_visibility(replica):
    _, _, plans = replica
    assert not plans["a"].visible
    assert plans["a"].min_clearance_px < -20
    for name in ("b", "c", "cmin"):
        assert plans[name].visible, name


def test_replica_c_jumps_cmin_is_continuous_and_closer_to_the_line_than_b(replica):
    sc, _, plans = replica
    step = {n: p.max_image_step_px for n, p in plans.items()}
    assert step["c"] > 20 * step["cmin"]
    assert step["c"] > 100.0  # the jump of the paper's C (about 160-200 px in this scene)
    m = {n: plan_metrics(p, sc.K) for n, p in plans.items()}
    assert m["a"]["camera_max_deviation_m"] < 1e-9  # A: straight line for the camera centre
    assert m["cmin"]["camera_max_deviation_m"] < m["b"]["camera_max_deviation_m"]
    assert m["cmin"]["camera_max_deviation_m"] < m["c"]["camera_max_deviation_m"]
    assert m["cmin"]["camera_path_length_m"] < m["b"]["camera_path_length_m"]
    assert m["c"]["camera_max_step_m"] > 0.05  # the camera jumps too


def test_c_and_cmin_equal_a_wherever_a_is_visible(replica):
    _, _, plans = replica
    a = plans["a"]
    vis = (a.clearance_px >= -1e-9).all(axis=1)
    assert vis.any() and (~vis).any()
    for name in ("c", "cmin"):
        p = plans[name]
        assert np.array_equal(p.delta_g[vis], np.zeros((vis.sum(), 3)))
        assert np.allclose(p.p_px[vis], a.p_px[vis], atol=1e-9)
        assert (np.abs(p.delta_g[~vis]).max(axis=1) > 0).all()


def test_corrections_put_points_exactly_on_the_border(replica):
    _, _, plans = replica
    a = plans["a"]
    out = ~(a.clearance_px >= -1e-9).all(axis=1)
    for name in ("c", "cmin"):
        cl = plans[name].clearance_px[out].min(axis=1)
        assert np.abs(cl).max() < 1e-6, name  # touching, never crossing


def test_c_apex_touches_opposite_borders(replica):
    """Right after A leaves the FOV, C puts the camera at a cone apex: points on two opposite borders."""
    _, _, plans = replica
    a, c = plans["a"], plans["c"]
    k = int(np.flatnonzero(~(a.clearance_px >= -1e-9).all(axis=1))[0])
    p = c.p_px[k]
    f = c.fov
    touch = lambda x: np.abs(x).min() < 1e-6  # noqa: E731
    assert (touch(p[:, 0] - f.u_min) and touch(p[:, 0] - f.u_max)) or (touch(p[:, 1] - f.v_min) and touch(p[:, 1] - f.v_max))


def _slsqp_reference(w_A: np.ndarray, fov: FOV) -> np.ndarray:
    """Independent check: min ||A_n d|| s.t. every point of w_A - d inside the FOV (all 4m constraints)."""
    from scipy.optimize import minimize

    A = metric_matrix(fov)
    A_inv = np.linalg.inv(A)
    N = fov_normals(fov) @ A_inv  # constraints on x = A_n d
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    out = []
    for w in w_A:
        wx = w @ A.T
        cons = {"type": "ineq", "fun": lambda x, wx=wx: ((N @ x)[:, None] - N @ wx.T).ravel()}
        x0 = np.array([0.0, 0.0, -3 * np.abs(w[:, 2]).max()])
        r = minimize(lambda x: float(x @ x), x0, jac=lambda x: 2 * x, constraints=[cons], method="SLSQP",
                     options={"ftol": 1e-15, "maxiter": 1000})
        out.append(A_inv @ r.x)
    return np.array(out)


def test_cmin_is_the_minimal_correction(replica):
    _, geom, plans = replica
    a = plans["a"]
    ks = np.flatnonzero(~(a.clearance_px >= -1e-9).all(axis=1))[::10]
    w_A = a.Z_rel[ks][..., None] * np.concatenate([a.p_px[ks], np.ones(a.p_px[ks].shape[:-1] + (1,))], axis=-1)
    fov = plans["cmin"].fov
    d_ours = correction_cmin(w_A, fov)
    d_ref = _slsqp_reference(w_A, fov)
    A = metric_matrix(fov)
    n_ours = np.linalg.norm(d_ours @ A.T, axis=1)
    n_ref = np.linalg.norm(d_ref @ A.T, axis=1)
    assert np.all(n_ours <= n_ref * (1 + 1e-6) + 1e-12)
    assert np.allclose(d_ours, d_ref, atol=1e-5 * np.abs(w_A[..., 2]).max())


def test_cmin_zero_when_visible_and_c_uses_the_consistent_reading():
    fov = FOV(100.0, 539.0, 100.0, 429.0)
    rng = np.random.default_rng(0)
    p = np.column_stack([rng.uniform(150, 500, 10), rng.uniform(150, 400, 10)])
    Z = rng.uniform(0.5, 1.0, 10)
    w = (Z[:, None] * np.column_stack([p, np.ones(10)]))[None]
    assert np.array_equal(correction_cmin(w, fov), np.zeros((1, 3)))
    assert np.array_equal(correction_c(w, fov), np.zeros((1, 3)))
    # shift the points far right: both must bring every point back, touching a border
    w2 = w.copy()
    w2[..., 0] += 300 * w2[..., 2]
    for corr in (correction_c, correction_cmin):
        d = corr(w2, fov)
        q = w2 - d[:, None, :]
        assert (q[..., 2] > 0).all()
        cl = fov.clearance(q[..., :2] / q[..., 2:3])
        assert cl.min() > -1e-6 and cl.min() < 1e-6, corr.__name__
    # the paper's typeset signs (delta := -point) would not restore visibility
    d = correction_c(w2, fov)
    q = w2 + d[:, None, :]
    assert fov.clearance(q[..., :2] / q[..., 2:3]).min() < -1.0 or (q[..., 2] <= 0).any()


def test_b_selected_point_moves_on_a_straight_image_line(replica):
    sc, geom, _ = replica
    s_default = default_select_point(geom.p0_px, geom.p1_px)
    for s in (None, 2, "5"):
        p = plan(geom, "b", samples=51, margin=sc.margins, select_point=s)
        i = s_default if s is None else int(s)
        assert p.info["selected_point"] == i
        t = p.tau[:, None]
        assert np.allclose(p.p_px[:, i], geom.p0_px[i] + t * (geom.p1_px[i] - geom.p0_px[i]), atol=1e-9)
        assert np.allclose(p.Z_rel[:, i], geom.Z0_rel[i] + p.tau * (geom.Z1_rel[i] - geom.Z0_rel[i]), atol=1e-12)


def test_default_select_point_is_nearest_the_centroids():
    p0 = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 1.0], [5.0, 10.0]])
    p1 = p0 + 3.0
    assert default_select_point(p0, p1) == 2


def test_camera_path_metrics_on_a_straight_plan(replica):
    sc, _, plans = replica
    C, R = camera_path(plans["a"], sc.K)
    assert np.allclose(C[-1], sc.t_0_from_1, atol=1e-12)
    assert np.allclose(R[-1], sc.R_0_from_1, atol=1e-9)
    assert straight_line_deviation(C).max() < 1e-12
    n = np.cross(C[-1], [1.0, 0.0, 0.0])
    bent = C + np.sin(np.pi * plans["a"].tau)[:, None] * (0.1 * n / np.linalg.norm(n))
    assert straight_line_deviation(bent).max() == pytest.approx(0.1, rel=1e-3)
