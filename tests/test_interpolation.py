"""G(tau) on the geodesic (eq. 4): exactness, normalisation, noise, near identity, near 180 deg."""

from __future__ import annotations

import numpy as np
import pytest

from ibvsplan.core.interpolation import (
    THETA_MAX_DEG,
    THETA_SMALL_RAD,
    THETA_WARN_DEG,
    interpolate_G,
    normalise_G,
)
from ibvsplan.errors import GeometryError
from ibvsplan.synthetic import rotation_from_axis_angle

TAU = np.linspace(0.0, 1.0, 21)


def _K(rng):
    f = rng.uniform(400, 1200)
    return np.array([[f, rng.uniform(-2, 2), rng.uniform(200, 500)], [0, f * rng.uniform(0.95, 1.05), rng.uniform(150, 350)], [0, 0, 1.0]])


def _axis(rng):
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


def _geodesic(K, rotvec, tau):
    Ki = np.linalg.inv(K)
    return np.stack([K @ rotation_from_axis_angle(t * rotvec) @ Ki for t in tau])


@pytest.mark.parametrize("seed", range(8))
def test_exact_geodesic_equals_K_R_tau_K_inv(seed):
    rng = np.random.default_rng(seed)
    K = _K(rng)
    theta = rng.uniform(0.05, np.radians(165))
    r = theta * _axis(rng)
    G = K @ rotation_from_axis_angle(r) @ np.linalg.inv(K)
    it = interpolate_G(G)
    assert it.route == "eigen"
    assert it.theta_rad == pytest.approx(theta, abs=1e-9)
    Gt = it.G(TAU)
    ref = _geodesic(K, r, TAU)
    scale = np.abs(ref).max()
    assert np.abs(Gt - ref).max() < 1e-11 * scale
    assert np.array_equal(Gt[0], np.eye(3))
    assert np.array_equal(Gt[-1], it.G_n)
    assert np.abs(it.G_n - G).max() < 1e-12 * scale  # det(K R K^-1) = 1 already
    # inverse and one-parameter group: G(a) G(b) = G(a + b)
    assert np.abs(np.einsum("tij,tjk->tik", it.G_inv(TAU), Gt) - np.eye(3)).max() < 1e-10
    a, b = 0.3, 0.45
    assert np.abs(it.G([a])[0] @ it.G([b])[0] - it.G([a + b])[0]).max() < 1e-10 * scale


@pytest.mark.parametrize("c", [-1.0, -3.7, 0.01, 250.0])
def test_scale_and_sign_are_normalised(c):
    rng = np.random.default_rng(3)
    K = _K(rng)
    G = K @ rotation_from_axis_angle(1.2 * _axis(rng)) @ np.linalg.inv(K)
    assert np.abs(normalise_G(c * G) - G).max() < 1e-12 * np.abs(G).max()
    assert np.allclose(interpolate_G(c * G).G(TAU), interpolate_G(G).G(TAU), rtol=0, atol=1e-10 * np.abs(G).max())


def test_noisy_G_keeps_end_points_exactly_and_stays_real_and_smooth():
    rng = np.random.default_rng(7)
    K = _K(rng)
    R = rotation_from_axis_angle(2.0 * _axis(rng))
    G = K @ R @ np.linalg.inv(K)
    Gn = K @ R @ (np.eye(3) + 0.02 * rng.normal(size=(3, 3))) @ np.linalg.inv(K)  # noise in the rotation
    it = interpolate_G(Gn)
    lam = np.abs(np.linalg.eigvals(it.G_n))
    assert np.abs(lam - 1).max() > 1e-3  # really not unit modulus
    Gt = it.G(np.linspace(0, 1, 1001))
    assert np.isrealobj(Gt) and np.all(np.isfinite(Gt))
    assert np.array_equal(Gt[-1], normalise_G(Gn))
    # the formula itself (without the exact end-point assignment) reaches G at tau = 1
    assert np.abs(it.G([1.0 - 1e-12])[0] - normalise_G(Gn)).max() < 1e-8 * np.abs(G).max()
    steps = np.abs(np.diff(Gt, axis=0)).max()
    assert steps < 5e-3 * np.abs(G).max()  # no jumps


def test_identity_and_near_identity_routes_are_continuous():
    rng = np.random.default_rng(11)
    K = _K(rng)
    axis = _axis(rng)
    assert np.array_equal(interpolate_G(np.eye(3)).G(TAU), np.broadcast_to(np.eye(3), (len(TAU), 3, 3)))
    outs = {}
    for theta in (THETA_SMALL_RAD * (1 - 1e-6), THETA_SMALL_RAD * (1 + 1e-6)):
        G = K @ rotation_from_axis_angle(theta * axis) @ np.linalg.inv(K)
        it = interpolate_G(G)
        outs[it.route] = it.G(TAU)
        ref = _geodesic(K, theta * axis, TAU)
        assert np.abs(outs[it.route] - ref).max() < 1e-10 * np.abs(ref).max()
    assert set(outs) == {"eigen", "logm"}
    assert np.abs(outs["eigen"] - outs["logm"]).max() < 1e-6 * np.abs(K).max()  # continuous across the switch
    for theta in (1e-9, 1e-6, 1e-4):
        G = K @ rotation_from_axis_angle(theta * axis) @ np.linalg.inv(K)
        it = interpolate_G(G)
        assert it.route == "logm"
        ref = _geodesic(K, theta * axis, TAU)
        assert np.abs(it.G(TAU) - ref).max() < 1e-10 * np.abs(ref).max()


@pytest.mark.parametrize("theta_deg", [30.0, 90.0, 150.0])
def test_both_routes_compute_the_same_function(theta_deg):
    rng = np.random.default_rng(int(theta_deg))
    K = _K(rng)
    R = rotation_from_axis_angle(np.radians(theta_deg) * _axis(rng))
    G = K @ R @ (np.eye(3) + 0.005 * rng.normal(size=(3, 3))) @ np.linalg.inv(K)  # noisy too
    a = interpolate_G(G, route="eigen").G(TAU)
    b = interpolate_G(G, route="logm").G(TAU)
    assert np.abs(a - b).max() < 1e-7 * np.abs(a).max()


@pytest.mark.parametrize(
    "G",
    [
        np.diag([2.0, 1.0, 0.5]),
        np.diag([1.3, 1.3, 1 / 1.69]),
        np.array([[1.0, 0.0, 0.0], [0.0, 1.5, -1.5], [0.0, 1.5, 1.5]]),  # complex pair of modulus 2.1
        np.diag([-1.0, 2.0, 0.5]),
    ],
)
def test_G_not_similar_to_a_rotation_is_refused(G):
    with pytest.raises(GeometryError, match="not similar to a rotation"):
        interpolate_G(G)


def test_singular_G_is_refused():
    with pytest.raises(GeometryError, match="singular"):
        interpolate_G(np.zeros((3, 3)))


def test_near_180_degrees_warns_then_refuses():
    rng = np.random.default_rng(5)
    K = _K(rng)
    axis = _axis(rng)

    def G_of(deg):
        return K @ rotation_from_axis_angle(np.radians(deg) * axis) @ np.linalg.inv(K)

    assert interpolate_G(G_of(THETA_WARN_DEG - 1)).warnings == ()
    w = interpolate_G(G_of(THETA_WARN_DEG + 2)).warnings
    assert len(w) == 1 and "180" in w[0]
    assert interpolate_G(G_of(THETA_MAX_DEG - 0.5)).theta_deg == pytest.approx(THETA_MAX_DEG - 0.5)
    for deg in (THETA_MAX_DEG + 0.5, 179.9, 180.0):
        with pytest.raises(GeometryError, match="too close to 180"):
            interpolate_G(G_of(deg))
    assert THETA_WARN_DEG >= 170.0 and THETA_MAX_DEG >= THETA_WARN_DEG
