"""Properties of plans on random seeded scenes (ground truth from ibvsplan.synthetic.random_scene)."""

from __future__ import annotations

import cmath

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ibvsplan.core.planner import plan
from ibvsplan.errors import GeometryError
from ibvsplan.synthetic import project, random_scene
from ibvsplan.types import Geometry, Margins

SEEDS = st.integers(min_value=0, max_value=100_000)
FEW = settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
ALGS = ("a", "b", "c", "cmin")


def _scene(seed):
    return random_scene(seed, m=8, margin_px=20.0)


@FEW
@given(SEEDS)
def test_compatible_exact_end_points(seed):
    g = _scene(seed).geometry()
    for a in ALGS:
        p = plan(g, a, samples=31, margin=20)
        assert np.array_equal(p.p_px[0], g.p0_px) and np.array_equal(p.p_px[-1], g.p1_px)
        assert np.array_equal(p.Z_rel[0], g.Z0_rel) and np.array_equal(p.Z_rel[-1], g.Z1_rel)
        assert p.tau[0] == 0.0 and p.tau[-1] == 1.0
        assert p.endpoint_residual_px < 1e-6  # exact data: the model reaches p1 by itself
        assert (p.Z_rel > 0).all()


@FEW
@given(SEEDS)
def test_c_and_cmin_visible_when_both_end_points_are(seed):
    g = _scene(seed).geometry()
    for a in ("c", "cmin"):
        p = plan(g, a, samples=101, margin=20)
        assert p.visible, (a, p.min_clearance_px)
        assert not any("relaxed" in w for w in p.warnings)


@FEW
@given(SEEDS)
def test_feasible_every_sample_is_a_rigid_projection(seed):
    """With the true K and object, each planned sample is the projection of the object under one pose."""
    import cv2

    sc = _scene(seed)
    g = sc.geometry()
    for a in ALGS:
        p = plan(g, a, samples=21, margin=20)
        for k in range(0, p.T, 4):
            img = p.p_px[k].astype(np.float64)
            ok, rvec, tvec = cv2.solvePnP(sc.X_obj, img, sc.K, None, flags=cv2.SOLVEPNP_ITERATIVE)
            assert ok
            rvec, tvec = cv2.solvePnPRefineLM(sc.X_obj, img, sc.K, None, rvec, tvec)
            proj, _ = cv2.projectPoints(sc.X_obj, rvec, tvec, sc.K, None)
            assert np.abs(proj[:, 0, :] - img).max() < 1e-4, (a, k)
        # and the pose is the one the plan encodes: R = K^-1 G K, centre = K^-1 g
        K_inv = np.linalg.inv(sc.K)
        for k in (p.T // 3, 2 * p.T // 3):
            R = K_inv @ p.G_0_from_tau[k] @ sc.K
            t = K_inv @ p.g_0_from_tau[k]
            T_tau_from_0 = np.eye(4)
            T_tau_from_0[:3, :3] = R.T
            T_tau_from_0[:3, 3] = -R.T @ t
            q, Z = project(sc.K, T_tau_from_0 @ sc.cMo_0, sc.X_obj)
            assert np.abs(q - p.p_px[k]).max() < 1e-6
            assert np.allclose(Z, p.Z_rel[k], rtol=1e-9)


@FEW
@given(SEEDS)
def test_c_equals_a_wherever_a_is_visible(seed):
    g = _scene(seed).geometry()
    pa, pc, pm = (plan(g, a, samples=61, margin=20) for a in ("a", "c", "cmin"))
    vis = (pa.clearance_px >= -1e-9).all(axis=1)
    for p in (pc, pm):
        assert np.allclose(p.p_px[vis], pa.p_px[vis], atol=1e-9)
        assert np.array_equal(p.delta_g[vis], np.zeros((int(vis.sum()), 3)))


@FEW
@given(SEEDS)
def test_cmin_is_continuous_step_shrinks_like_1_over_N(seed):
    g = _scene(seed).geometry()
    s1 = plan(g, "cmin", samples=201, margin=20).max_image_step_px
    s2 = plan(g, "cmin", samples=2001, margin=20).max_image_step_px
    assert s2 < 0.15 * s1  # ~0.1 for a continuous path, ~1 with a jump


def test_c_is_not_continuous_on_some_scene():
    """The faithful C jumps when A leaves the FOV, however fine tau is (this is why cmin exists)."""
    for seed in range(200):
        g = _scene(seed).geometry()
        if plan(g, "a", samples=101, margin=20).visible:
            continue
        s1 = plan(g, "c", samples=201, margin=20).max_image_step_px
        s2 = plan(g, "c", samples=2001, margin=20).max_image_step_px
        if s2 > 0.5 * s1 and s2 > 5.0:
            return
    pytest.fail("no scene where C jumps")


@FEW
@given(SEEDS, st.sampled_from([0.05, 0.7, 3.0]), st.sampled_from([1.0, -1.0, 1e-3, -42.0]))
def test_image_paths_independent_of_zeta_and_G_scale_sign(seed, zeta, G_scale):
    sc = _scene(seed)
    ref = {a: plan(sc.geometry(), a, samples=41, margin=20) for a in ALGS}
    g2 = sc.geometry(zeta=zeta, G_scale=G_scale)
    for a in ALGS:
        p = plan(g2, a, samples=41, margin=20)
        assert np.allclose(p.p_px, ref[a].p_px, atol=1e-7, rtol=0), a
        assert np.allclose(p.Z_rel, zeta * ref[a].Z_rel, rtol=1e-9), a


def _reference_loop(geom: Geometry, algorithm: str, samples: int, margin: float) -> np.ndarray:
    """A plain, unvectorised re-implementation (a, b, c) from the paper's formulas: (T, m, 2)."""
    G = np.array(geom.G_0_from_1, dtype=float)
    det = np.linalg.det(G)
    G = G / (abs(det) ** (1 / 3) * (1 if det > 0 else -1))
    lam, V = np.linalg.eig(G)
    Vi = np.linalg.inv(V)
    fov = geom.full_fov.shrink(Margins.parse(margin))
    m = geom.m
    w0 = [geom.Z0_rel[i] * np.array([geom.p0_px[i][0], geom.p0_px[i][1], 1.0]) for i in range(m)]
    g = np.array(geom.g_0_from_1)
    out = []
    for k in range(samples):
        tau = k / (samples - 1)
        D = np.diag([cmath.exp(tau * cmath.log(l)) for l in lam])
        Gt = (V @ D @ Vi).real
        if algorithm == "b":
            c = geom.p0_px.mean(axis=0)
            c1 = geom.p1_px.mean(axis=0)
            s = min(range(m), key=lambda i: np.hypot(*(geom.p0_px[i] - c)) + np.hypot(*(geom.p1_px[i] - c1)))
            ps = geom.p0_px[s] + tau * (geom.p1_px[s] - geom.p0_px[s])
            Zs = geom.Z0_rel[s] + tau * (geom.Z1_rel[s] - geom.Z0_rel[s])
            gt = w0[s] - Gt @ (Zs * np.array([ps[0], ps[1], 1.0]))
        else:
            gt = tau * g
        w = [np.linalg.solve(Gt, w0[i] - gt) for i in range(m)]
        if algorithm == "c":
            visible = all(fov.u_min - 1e-9 <= wi[0] / wi[2] <= fov.u_max + 1e-9 and fov.v_min - 1e-9 <= wi[1] / wi[2] <= fov.v_max + 1e-9 for wi in w)
            if not visible:
                # Pi_uz: tightest lines x - u_min z = d1, u_max z - x = d2; apex = their intersection
                d1 = min(wi[0] - fov.u_min * wi[2] for wi in w)
                d2 = min(fov.u_max * wi[2] - wi[0] for wi in w)
                e1 = min(wi[1] - fov.v_min * wi[2] for wi in w)
                e2 = min(fov.v_max * wi[2] - wi[1] for wi in w)
                lu = np.cross([1.0, -fov.u_min, -d1], [-1.0, fov.u_max, -d2])
                au = lu / lu[2]  # (x_u, z_u, 1)
                lv = np.cross([1.0, -fov.v_min, -e1], [-1.0, fov.v_max, -e2])
                av = lv / lv[2]  # (y_v, z_v, 1)
                if au[1] < av[1]:
                    cands = [np.cross([0.0, 1.0, -au[1]], ln) for ln in ([1.0, -fov.v_min, -e1], [-1.0, fov.v_max, -e2])]
                    cands = [c_ / c_[2] for c_ in cands]
                    yg = min(cands, key=lambda c_: np.linalg.norm(c_))[0]
                    dg = np.array([au[0], yg, au[1]])
                else:
                    cands = [np.cross([0.0, 1.0, -av[1]], ln) for ln in ([1.0, -fov.u_min, -d1], [-1.0, fov.u_max, -d2])]
                    cands = [c_ / c_[2] for c_ in cands]
                    xg = min(cands, key=lambda c_: np.linalg.norm(c_))[0]
                    dg = np.array([xg, av[0], av[1]])
                w = [wi - dg for wi in w]
        out.append([[wi[0] / wi[2], wi[1] / wi[2]] for wi in w])
    return np.array(out)


@FEW
@given(SEEDS)
def test_vectorised_equals_a_plain_reference_loop(seed):
    g = _scene(seed).geometry()
    for a in ("a", "b", "c"):
        p = plan(g, a, samples=25, margin=20)
        ref = _reference_loop(g, a, 25, 20)
        assert np.allclose(p.p_px, ref, atol=1e-6, rtol=0), a


def test_noisy_geometry_blends_the_residual_and_warns():
    sc = _scene(3)
    g = sc.geometry()
    rng = np.random.default_rng(0)
    noisy = Geometry(p0_px=g.p0_px, p1_px=np.clip(g.p1_px + rng.normal(0, 3, g.p1_px.shape), 25, 455),
                     Z0_rel=g.Z0_rel, Z1_rel=g.Z1_rel * 1.02, G_0_from_1=g.G_0_from_1, g_0_from_1=g.g_0_from_1,
                     image_size=g.image_size)
    for a in ALGS:
        p = plan(noisy, a, samples=201, margin=20)
        assert np.array_equal(p.p_px[-1], noisy.p1_px) and np.array_equal(p.Z_rel[-1], noisy.Z1_rel)
        assert p.endpoint_residual_px > 2.0
        assert any("misses the measured goal" in w for w in p.warnings)
        assert p.max_image_step_px < 0.2 * plan(noisy, a, samples=21, margin=20).max_image_step_px or a == "c"
        if a in ("c", "cmin"):
            assert p.visible


def test_end_points_in_the_margin_band_relax_the_fov_with_a_warning():
    g = _scene(1).geometry()
    ends = np.concatenate([g.p0_px, g.p1_px])
    band = float(g.full_fov.clearance(ends).min()) + 10.0  # at least one end point 10 px inside the band
    p = plan(g, "cmin", samples=51, margin=band)
    assert any("relaxed" in w for w in p.warnings)
    assert p.visible
    assert p.fov.contains(ends).all()
    reduced = g.full_fov.shrink(Margins.parse(band))
    assert p.fov.u_min <= reduced.u_min and p.fov.u_max >= reduced.u_max
    assert p.fov.v_min <= reduced.v_min and p.fov.v_max >= reduced.v_max
    assert p.fov.clearance(ends).min() == pytest.approx(0.0, abs=1e-9)  # relaxed just enough
    with pytest.raises(GeometryError, match="outside the field of view"):
        plan(Geometry(p0_px=g.p0_px + [700.0, 0.0], p1_px=g.p1_px, Z0_rel=g.Z0_rel, Z1_rel=g.Z1_rel,
                      G_0_from_1=g.G_0_from_1, g_0_from_1=g.g_0_from_1, image_size=g.image_size))


def test_duration_gives_a_smooth_start_and_stop():
    g = _scene(2).geometry()
    p = plan(g, "cmin", samples=101, duration=4.0)
    assert p.t_s is not None and p.t_s[0] == 0.0 and p.t_s[-1] == pytest.approx(4.0)
    assert np.allclose(np.diff(p.t_s), 0.04)
    v = np.linalg.norm(np.diff(p.p_px, axis=0), axis=-1).max(axis=1) / 0.04
    assert v[0] < 0.05 * v.max() and v[-1] < 0.05 * v.max()
    assert np.all(np.diff(p.tau) >= 0)


def _brute_force_min_correction(w: np.ndarray, fov) -> np.ndarray:
    """Plain loop: every point's four constraints separately (4m), every active set of size <= 3, in the
    normalised metric; the feasible KKT point of least norm.  No 'tightest point' shortcut."""
    from itertools import combinations

    uc, vc = fov.centre
    A = np.array([[1 / fov.width, 0, -uc / fov.width], [0, 1 / fov.height, -vc / fov.height], [0, 0, 1.0]])
    A_inv = np.linalg.inv(A)
    rows, rhs = [], []
    for wi in w:
        for n in ([-1.0, 0.0, fov.u_min], [1.0, 0.0, -fov.u_max], [0.0, -1.0, fov.v_min], [0.0, 1.0, -fov.v_max]):
            n = np.array(n) @ A_inv
            s = np.linalg.norm(n)
            rows.append(n / s)
            rhs.append((np.array(n) @ (A @ wi)) / s)
    N, b = np.array(rows), np.array(rhs)
    best, best_norm = None, np.inf
    for k in range(4):
        for S in combinations(range(len(b)), k):
            if k == 0:
                x = np.zeros(3)
                lam = np.zeros(0)
            else:
                NS = N[list(S)]
                Gm = NS @ NS.T
                if abs(np.linalg.det(Gm)) < 1e-12:
                    continue
                lam = np.linalg.solve(Gm, b[list(S)])
                x = NS.T @ lam
            if (lam >= -1e-9).all() and (N @ x - b >= -1e-9).all() and x @ x < best_norm:
                best, best_norm = x, x @ x
    return A_inv @ best


def test_cmin_equals_a_brute_force_loop_over_every_point_constraint():
    checked = 0
    for seed in range(60):
        g = _scene(seed).geometry()
        pa = plan(g, "a", samples=41, margin=60)
        pm = plan(g, "cmin", samples=41, margin=60)
        ks = np.flatnonzero(np.any(pm.delta_g != 0, axis=1))
        if ks.size == 0:
            continue
        for k in ks[:: max(1, len(ks) // 3)][:3]:
            w = pa.Z_rel[k][:, None] * np.c_[pa.p_px[k], np.ones(pa.m)]
            ref = _brute_force_min_correction(w, pm.fov)
            assert np.allclose(pm.delta_g[k], ref, atol=1e-7 * np.abs(w).max()), (seed, k)
            checked += 1
        if checked >= 9:
            break
    assert checked >= 9


@pytest.mark.parametrize("sx, sy, a, b", [(1.0, 1.0, 500.0, -300.0), (2.0, 0.5, -40.0, 77.0)])
def test_cmin_is_invariant_to_the_pixel_frame(sx, sy, a, b):
    """cmin's metric is centred on the FOV and normalised by its size: an affine change of pixel
    coordinates p' = T p (origin shift, axis scales) maps the plan to T p(tau)."""
    from ibvsplan.synthetic import paper_replica
    from ibvsplan.types import FOV

    sc = paper_replica()
    g = sc.geometry()
    fov = FOV.from_image_size(*g.image_size).shrink(sc.margins)
    T = np.array([[sx, 0.0, a], [0.0, sy, b], [0.0, 0.0, 1.0]])
    tr = lambda p: p * [sx, sy] + [a, b]  # noqa: E731
    lo, hi = tr(np.array([fov.u_min, fov.v_min])), tr(np.array([fov.u_max, fov.v_max]))
    g2 = Geometry(p0_px=tr(g.p0_px), p1_px=tr(g.p1_px), Z0_rel=g.Z0_rel, Z1_rel=g.Z1_rel,
                  G_0_from_1=T @ g.G_0_from_1 @ np.linalg.inv(T), g_0_from_1=T @ g.g_0_from_1,
                  image_size=(4000, 4000), fov=FOV(lo[0], hi[0], lo[1], hi[1]))
    p1 = plan(g, "cmin", samples=201, margin=sc.margins)
    p2 = plan(g2, "cmin", samples=201, margin=0)
    assert p1.info["corrected_samples"] > 0
    assert np.allclose(p2.p_px, tr(p1.p_px), atol=1e-6 * max(sx, sy))
    assert np.allclose(p2.Z_rel, p1.Z_rel, rtol=1e-9)
