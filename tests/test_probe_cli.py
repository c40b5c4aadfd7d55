"""The calibration-free routes end to end (issue 9): `estimate`/`plan` with --probe, --probe-index, --matches u2,v2,
--infinity-roi / --infinity-mask, against the renderer's ground truth (the estimator never sees K)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from _routes import G_rel_err, angle_deg, pair, plan_feasibility_px, rot_err_deg, truth

CLI = [sys.executable, "-m", "ibvsplan.cli.main"]
ROT_TOL_DEG = 0.5
G_TOL = 0.01
TDIR_TOL_DEG = 1.0
FEASIBLE_PX = 2.0


class _Result:
    def __init__(self, returncode: int, stdout: str, stderr: str):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run(*args):
    """The command in this process (click's runner: no interpreter start-up per call)."""
    from click.testing import CliRunner

    from ibvsplan.cli.main import cli

    r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return _Result(r.exit_code, r.stdout, r.stderr)


def run_process(*args):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True, timeout=300)


def lines(r):
    return [ln for ln in r.stderr.splitlines() if ln.strip()]


def one_error_line(r):
    ls = lines(r)
    assert len(ls) == 1 and ls[0].startswith("error: "), r.stderr
    return ls[0]


def _normalised(G):
    G = np.asarray(G, float)
    return G / np.cbrt(np.linalg.det(G))


@pytest.fixture(scope="module")
def probe_set(tmp_path_factory):
    """datasets/make_datasets.py's probe triplet and probe bag (poster_box: self-calibration fails there)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("make_datasets", Path(__file__).parents[1] / "datasets" / "make_datasets.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    d = tmp_path_factory.mktemp("probe_set")
    (d / "pairs").mkdir()
    (d / "bags").mkdir()
    info = mk.write_probe_set(d, 3, (320, 240), lambda p: p)
    t = truth("poster_box")  # the same poses, ground truth only (its depth lookups)
    c = [np.asarray(x) for x in info["cMo"]]
    assert np.allclose(c[0], t.cMo_0) and np.allclose(c[1], t.cMo_2) and np.allclose(c[-1], t.cMo_1)
    assert np.allclose(info["K"], t.K)
    return d, info, t


def _check_G(g: dict, t) -> None:
    G = _normalised(g["G"])
    assert rot_err_deg(G, t.K, t.R_0_from_1) < ROT_TOL_DEG
    assert G_rel_err(G, t.K, t.R_0_from_1) < G_TOL
    assert angle_deg(np.linalg.inv(t.K) @ np.asarray(g["g"]), t.t_0_from_1) < TDIR_TOL_DEG


def _rounded(v) -> bool:
    """Every float of a report section has at most 4 significant digits (deterministic bytes)."""
    if isinstance(v, dict):
        return all(_rounded(x) for x in v.values())
    if isinstance(v, list):
        return all(_rounded(x) for x in v)
    return not isinstance(v, float) or float(f"{v:.4g}") == v


def test_estimate_with_a_probe_image_needs_no_K(probe_set, tmp_path):
    d, info, t = probe_set
    out = tmp_path / "g.yaml"
    r = run("estimate", d / "pairs/probe_initial.png", d / "pairs/probe_goal.png", "--probe", d / "pairs/probe_probe.png",
            "-o", out)
    assert r.returncode == 0, r.stderr
    summary = lines(r)[-1]
    assert "route probe (G without K: the probe is a pure translation" in summary and summary.endswith(f"no K -> {out}")
    assert "tracks in 3 views" in summary and not [ln for ln in lines(r) if ln.startswith("warning:")]
    g = yaml.safe_load(out.read_text())
    e = g["estimation"]
    assert e["method"] == "probe" and e["route"] == "probe" and e["model"] == "probe" and e["depths"] == "observable"
    assert e["focal_px"] is None and e["focal_source"] == "none" and "K" not in g and g["camera"] is None
    pr = e["probe"]
    assert pr["image"] == str(d / "pairs/probe_probe.png") and pr["probe_is_translation"] is True
    assert pr["tracks"] == e["matches"] <= min(pr["matches_initial_goal"], pr["matches_initial_probe"])
    assert pr["off_plane_tracks"] >= 6 and 0 < pr["G_rel_std"] < 0.05 and pr["translation_excess_px"] < 0.15
    assert _rounded(pr)
    # the verification ran on the kept tracks (neighbour support, evidence against chance)
    ev = e["evidence"]
    assert ev["support_checked"] and ev["log10_nfa"] < -100 and ev["inliers"] == e["inliers"] == pr["kept"]
    _check_G(g, t)
    from ibvsplan.io.geometry_file import load_geometry

    geom = load_geometry(out)
    assert geom.m == 12 and plan_feasibility_px(geom, t.K, t.true_depth0(geom.p0_px)) < FEASIBLE_PX
    z0 = t.true_depth0(geom.p0_px)
    ratio = geom.Z0_rel / z0
    assert np.max(np.abs(ratio / np.median(ratio) - 1)) < 0.02  # depths up to one scale


def test_plan_from_a_bag_with_a_probe_frame(probe_set, tmp_path):
    """--probe-index 1: the bag's CameraInfo is not used for G, only written for the camera path."""
    d, info, t = probe_set
    bag = d / info["bag"]
    geo = tmp_path / "g.yaml"
    r = run("estimate", bag, "--probe-index", "1", "-o", geo)
    assert r.returncode == 0, r.stderr
    assert "route probe" in lines(r)[-1] and "K for the camera path: f 704.0 px (bag:/camera/camera_info)" in lines(r)[-1]
    g = yaml.safe_load(geo.read_text())
    assert g["estimation"]["method"] == "probe" and np.allclose(g["K"], t.K)
    assert g["estimation"]["bag"]["probe_index"] == 1 and g["estimation"]["bag"]["probe_stamp_ns"] > 0
    _check_G(g, t)
    csv, tum = tmp_path / "p.csv", tmp_path / "cam.tum"
    r = run("plan", "--geometry", geo, "-o", csv, "--camera-path", tum)
    assert r.returncode == 0, r.stderr
    assert tum.read_text().count("\n") > 100 and csv.read_text().startswith("tau,point,id,u,v,Z")
    # a frame of the approach (rotated; here by time: 0.2 s after the first frame is frame 2) is no probe:
    # refused, one line, nothing written
    r = run("plan", bag, "--probe-time", "0.2", "-o", tmp_path / "x.csv")
    assert r.returncode == 5 and "not a pure translation" in one_error_line(r) and not (tmp_path / "x.csv").exists()


def _tracks_csv(path, scene="two_plane", rot=0.0, noise=0.2, n=150, seed=1, probe_columns=True):
    from ibvsplan.synthetic_images import sample_tracks

    t = truth(scene, rot=rot)
    _, (p0, p2, p1) = sample_tracks(t, n, seed=seed)
    rng = np.random.default_rng(seed)
    cols = [p0, p1] + ([p2] if probe_columns else [])
    q = np.hstack([c + noise * rng.normal(size=c.shape) for c in cols])
    head = "id,u0,v0,u1,v1" + (",u2,v2" if probe_columns else "")
    path.write_text(head + "\n" + "".join(f"t{i}," + ",".join(f"{v:.3f}" for v in row) + "\n" for i, row in enumerate(q)))
    return t


@pytest.fixture(scope="module")
def blank(tmp_path_factory):
    """Three 640x480 images: with --matches they only give the image size."""
    import cv2

    d = tmp_path_factory.mktemp("blank")
    for n in ("a", "b", "c"):
        cv2.imwrite(str(d / f"{n}.png"), np.full((480, 640), 128, np.uint8))
    cv2.imwrite(str(d / "small.png"), np.full((240, 320), 128, np.uint8))
    return d


def test_matches_file_with_probe_columns(blank, tmp_path):
    m = tmp_path / "m.csv"
    t = _tracks_csv(m)
    outs = [tmp_path / "g1.yaml", tmp_path / "g2.yaml"]
    for out in outs:  # two processes
        r = run_process("estimate", blank / "a.png", blank / "b.png", "--probe", blank / "c.png", "--matches", m, "-o", out)
        assert r.returncode == 0, r.stderr
    assert outs[0].read_bytes() == outs[1].read_bytes()  # same input -> same bytes
    g = yaml.safe_load(outs[0].read_text())
    assert g["estimation"]["features"] == "matches-file" and g["estimation"]["method"] == "probe"
    assert g["estimation"]["probe"]["tracks"] == 150 and set(g["ids"]) <= {f"t{i}" for i in range(150)}
    _check_G(g, t)
    # without a probe option the u2,v2 columns are not used (said once), and the calibrated route runs
    r = run("estimate", blank / "a.png", blank / "b.png", "--matches", m, "-o", tmp_path / "e.yaml")
    assert r.returncode == 0, r.stderr
    assert "u2,v2 columns (probe points) are not used" in r.stderr and "route essential (self-calibrated)" in lines(r)[-1]
    # --probe with a matches file without u2,v2: a bad file (exit 3)
    m2 = tmp_path / "m2.csv"
    _tracks_csv(m2, probe_columns=False)
    r = run("estimate", blank / "a.png", blank / "b.png", "--probe", blank / "c.png", "--matches", m2, "-o", tmp_path / "x.yaml")
    assert r.returncode == 3 and "no u2,v2 columns" in one_error_line(r)
    # no K: the camera path and normalised coordinates are refused before any work
    r = run("plan", blank / "a.png", blank / "b.png", "--probe", blank / "c.png", "--matches", m, "--camera-path",
            tmp_path / "c.tum", "-o", tmp_path / "p.csv")
    assert r.returncode == 3 and "needs the camera intrinsics K" in one_error_line(r) and not (tmp_path / "p.csv").exists()
    # ... and work with a K given (used for the camera path only: G is the same)
    cam = tmp_path / "cam.yaml"
    cam.write_text(yaml.safe_dump({"camera_matrix": {"rows": 3, "cols": 3, "data": t.K.ravel().tolist()},
                                   "image_width": 640, "image_height": 480}))
    gk = tmp_path / "gk.yaml"
    r = run("estimate", blank / "a.png", blank / "b.png", "--probe", blank / "c.png", "--matches", m, "--camera", cam, "-o", gk)
    assert r.returncode == 0, r.stderr
    gk_ = yaml.safe_load(gk.read_text())
    assert gk_["G"] == g["G"] and np.allclose(gk_["K"], t.K) and gk_["estimation"]["focal_source"].startswith("file:")
    # G checks the given K (K^-1 G K must be a rotation): the true focal passes, a 12 % wrong one is warned about
    fc = gk_["estimation"]["focal_check"]
    assert abs(fc["observed_px"] / t.K[0, 0] - 1) < 0.01 and not [ln for ln in lines(r) if ln.startswith("warning:")]
    r = run("estimate", blank / "a.png", blank / "b.png", "--probe", blank / "c.png", "--matches", m, "--camera", cam,
            "--focal", f"{0.88 * t.K[0, 0]:.1f}", "-o", gk)
    assert r.returncode == 0, r.stderr
    warns = [ln for ln in lines(r) if ln.startswith("warning:")]
    assert len(warns) == 1 and "does not fit G" in warns[0] and yaml.safe_load(gk.read_text())["G"] == g["G"]


def test_rotated_probe_is_refused_through_the_cli(blank, tmp_path):
    """A 1 deg rotation during the probe is caught: exit 5, one line with the reason and the hint, nothing written."""
    m = tmp_path / "m.csv"
    _tracks_csv(m, rot=1.0, noise=0.3, n=250, seed=0)
    out = tmp_path / "g.yaml"
    r = run("plan", blank / "a.png", blank / "b.png", "--probe", blank / "c.png", "--matches", m, "-o", out)
    assert r.returncode == 5
    line = one_error_line(r)
    assert "the probe was not a pure translation" in line and "without any rotation" in line
    assert "plan without the probe, with --camera FILE" in line and not out.exists()


def test_coplanar_tracks_are_refused_through_the_cli(blank, tmp_path):
    m = tmp_path / "m.csv"
    _tracks_csv(m, scene="planar", noise=0.2, n=200)
    r = run("estimate", blank / "a.png", blank / "b.png", "--probe", blank / "c.png", "--matches", m, "-o", tmp_path / "g.yaml")
    assert r.returncode == 5
    line = one_error_line(r)
    assert "coplanar" in line and "--camera" in line


@pytest.mark.parametrize("args,text", [
    (["BAG", "--probe", "c.png"], "--probe names a probe image, and the input is a bag"),
    (["a.png", "b.png", "--probe-index", "1"], "pick a bag's probe frame, and the inputs are images"),
    (["a.png", "b.png", "--probe-time", "0.5"], "pick a bag's probe frame"),
    (["a.png", "b.png", "--probe", "c.png", "--infinity-roi", "0,0,10,10"], "two routes to G: give one"),
    (["BAG", "--probe-index", "1", "--infinity-mask", "c.png"], "two routes to G"),
    (["a.png", "b.png", "--infinity-roi", "0,0,10,10", "--infinity-mask", "c.png"], "both --infinity-roi and --infinity-mask"),
    (["a.png", "b.png", "--infinity-roi", "0,0,10"], "bad --infinity-roi"),
    (["a.png", "b.png", "--infinity-roi", "0,0,10,10", "--motion", "moving"], "--motion moving does not apply"),
    (["a.png", "b.png", "--probe", "c.png", "--homography-solution", "2"], "--homography-solution applies to the calibrated"),
])
def test_usage_errors(blank, probe_set, tmp_path, args, text):
    d, info, _ = probe_set
    args = [str(d / info["bag"]) if a == "BAG" else (str(blank / a) if a.endswith(".png") else a) for a in args]
    r = run("estimate", *args, "-o", tmp_path / "g.yaml")
    assert r.returncode == 2 and text in one_error_line(r)
    assert not (tmp_path / "g.yaml").exists()


def test_batch_probe_options(probe_set, tmp_path):
    d, info, t = probe_set
    r = run("batch", d / info["bag"], "--probe", d / "pairs/probe_probe.png", "-o", tmp_path / "o")
    assert r.returncode == 2 and "--probe-index I or --probe-time S" in one_error_line(r) and not (tmp_path / "o").exists()
    r = run("batch", d / info["bag"], "--probe-index", "1", "-q", "-o", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    import csv

    rows = list(csv.DictReader((tmp_path / "o" / "summary.csv").open()))
    assert [row["status"] for row in rows] == ["ok"] and int(rows[0]["inliers"]) > 500
    plan = yaml.safe_load((tmp_path / "o" / "synth_probe_ros1.yaml").read_text())
    assert plan["visible"] and np.allclose(plan["K"], t.K)  # the bag's CameraInfo, for the camera path


def test_bad_probe_files(blank, tmp_path):
    r = run("estimate", blank / "a.png", blank / "b.png", "--probe", blank / "nope.png", "-o", tmp_path / "g.yaml")
    assert r.returncode == 3 and "probe image not found" in one_error_line(r)
    r = run("estimate", blank / "a.png", blank / "b.png", "--probe", blank / "small.png", "-o", tmp_path / "g.yaml")
    assert r.returncode == 3 and "the probe image is 320x240, the initial image 640x480" in one_error_line(r)
    r = run("estimate", blank / "a.png", blank / "b.png", "--infinity-mask", blank / "small.png", "-o", tmp_path / "g.yaml")
    assert r.returncode == 3 and "infinity mask is 320x240" in one_error_line(r)
    r = run("estimate", blank / "a.png", blank / "b.png", "--infinity-roi", "700,0,10,10", "-o", tmp_path / "g.yaml")
    assert r.returncode == 3 and "does not overlap" in one_error_line(r)
    assert not (tmp_path / "g.yaml").exists()


@pytest.fixture(scope="module")
def far_images(tmp_path_factory):
    import cv2

    d = tmp_path_factory.mktemp("far")
    for scene in ("far_background", "far_parallax"):
        p = pair(scene)
        cv2.imwrite(str(d / f"{scene}_0.png"), p.img0)
        cv2.imwrite(str(d / f"{scene}_1.png"), p.img1)
    mask = np.zeros((480, 640), np.uint8)
    mask[:200] = 255  # the same far region as --infinity-roi 0,0,640,200
    cv2.imwrite(str(d / "far_mask.png"), mask)
    return d


def test_points_at_infinity_through_the_cli(far_images, tmp_path):
    d = far_images
    p = pair("far_background")
    out = tmp_path / "g.yaml"
    r = run("estimate", d / "far_background_0.png", d / "far_background_1.png", "--infinity-roi", "0,0,640,200", "-o", out)
    assert r.returncode == 0, r.stderr
    assert not [ln for ln in lines(r) if ln.startswith("warning:")]
    assert "route infinity (G without K from" in lines(r)[-1] and "not planned" in lines(r)[-1]
    g = yaml.safe_load(out.read_text())
    e = g["estimation"]
    assert e["method"] == "infinity" and e["route"] == "infinity" and "K" not in g
    inf = e["infinity"]
    assert inf["region"] == "roi 0,0,640,200" and inf["far_planned"] == 0 and inf["far_inliers"] >= 8
    assert inf["far_log10_nfa"] < -10 and _rounded(inf)
    # the far matches fix G and are not planned: every planned point is below the far region
    assert min(v for _, v in g["p0"]) >= 199.5
    # evidence on the near matches only (they are the candidates of the depths)
    assert e["evidence"]["candidates"] == inf["near_matches"] and e["evidence"]["support_checked"]
    G = _normalised(g["G"])
    assert rot_err_deg(G, p.K, p.R_0_from_1) < ROT_TOL_DEG and G_rel_err(G, p.K, p.R_0_from_1) < G_TOL
    assert angle_deg(np.linalg.inv(p.K) @ np.asarray(g["g"]), p.t_0_from_1) < TDIR_TOL_DEG
    # the same region as a mask: the same far matches, the same estimate
    om = tmp_path / "gm.yaml"
    r = run("estimate", d / "far_background_0.png", d / "far_background_1.png", "--infinity-mask", d / "far_mask.png",
            "-o", om)
    assert r.returncode == 0, r.stderr
    gm = yaml.safe_load(om.read_text())
    assert gm["G"] == g["G"] and gm["p0"] == g["p0"] and gm["estimation"]["infinity"]["region"] == "mask"


def test_far_region_with_parallax_warns_through_the_cli(far_images, tmp_path):
    d = far_images
    r = run("estimate", d / "far_parallax_0.png", d / "far_parallax_1.png", "--infinity-roi", "0,0,640,200",
            "-o", tmp_path / "g.yaml")
    assert r.returncode == 0, r.stderr
    warns = [ln for ln in lines(r) if ln.startswith("warning:")]
    assert len(warns) == 1 and "not far enough" in warns[0]


def test_probe_route_goes_through_the_evidence_stage():
    """Stage 5 on the probe's kept tracks: the calibrated route's evidence rules refuse a weak probe estimate."""
    from ibvsplan.errors import EstimationError
    from ibvsplan.estimation.features import Correspondences
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import estimate_geometry
    from ibvsplan.synthetic_images import sample_tracks

    t = truth("two_plane")
    _, (p0, p2, p1) = sample_tracks(t, 400, seed=3)
    rng = np.random.default_rng(0)
    p0, p2, p1 = (p + 0.2 * rng.normal(size=p.shape) for p in (p0, p2, p1))
    img = np.zeros((480, 640), np.uint8)

    def corr(q0, q1):  # as SIFT would give them (natural features: the evidence rules apply)
        n = q0.shape[0]
        return Correspondences(q0, q1, [f"k{i}" for i in range(n)], "sift", np.full(n, 0.5),
                               {"keypoints0": n, "keypoints1": n, "matches": n})

    geom, rep = estimate_geometry(img, img, EstimationOptions(), correspondences=corr(p0[:200], p1[:200]),
                                  route="probe", route_options={"p2_px": p2[:200]})
    assert rep.method == "probe" and rep.evidence["support_checked"] and rep.evidence["inliers"] >= 190
    assert geom.K is None and rep.focal_px is None
    # 60 true tracks among 260 (the other goal points anywhere): the probe fits them, the evidence does not suffice
    q1 = p1[:260].copy()
    q1[60:] = rng.uniform([20, 20], [620, 460], (200, 2))
    with pytest.raises(EstimationError, match="inlier ratio below 25 %") as ei:
        estimate_geometry(img, img, EstimationOptions(), correspondences=corr(p0[:260], q1), route="probe",
                          route_options={"p2_px": p2[:260]})
    assert ei.value.exit_code == 5 and "of 260 matches" in ei.value.what
