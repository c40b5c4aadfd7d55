"""Refusals the CLI owes unattended runs: `--strict` (an estimate that carries a warning: exit 5; a clean one
plans unchanged) and bag options given with two images (exit 2, not silently ignored)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from _bagkit import write_image_bag

CLI = [sys.executable, "-m", "ibvsplan"]


def run(*args):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True, timeout=180)


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    """A forward move (focal not observable, but the rotation does not depend on it: planned with the coarse-guess
    warning), a planar scene (focal not observable and the rotation depends on it: refused) and a two-plane one
    (self-calibrates)."""
    import cv2

    from ibvsplan.synthetic_images import render_pair

    d = tmp_path_factory.mktemp("strict")
    out = {}
    for name, scene, motion in (("planar", "planar", "general"), ("two_plane", "two_plane", "general"),
                                ("forward", "two_plane", "forward")):
        p = render_pair(scene, motion, size=(640, 480))
        cv2.imwrite(str(d / f"{name}0.png"), p.img0)
        cv2.imwrite(str(d / f"{name}1.png"), p.img1)
        out[name] = (d / f"{name}0.png", d / f"{name}1.png", p)
    return out


def test_strict_refuses_a_guessed_focal_with_the_warning_as_reason(tmp_path, pairs):
    a, b, _ = pairs["forward"]   # (the planar pair is refused without --strict now: its rotation depends on the focal)
    loose = run("plan", a, b, "-o", tmp_path / "loose.csv")
    assert loose.returncode == 0, loose.stderr
    assert "coarse guess" in loose.stderr  # the premise: without --strict the plan goes out, warned
    out = tmp_path / "strict.csv"
    r = run("plan", a, b, "-o", out, "--strict")
    lines = r.stderr.splitlines()
    assert r.returncode == 5, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and "refused (--strict)" in lines[0]
    assert "coarse guess" in lines[0] and "drop --strict" in lines[0]
    assert "Traceback" not in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [tmp_path / "loose.csv"]
    r = run("estimate", a, b, "-o", tmp_path / "g.yaml", "--strict")
    assert r.returncode == 5 and not (tmp_path / "g.yaml").exists()


def test_strict_keeps_a_clean_estimate_byte_for_byte(tmp_path, pairs):
    a, b, p = pairs["two_plane"]
    r0 = run("plan", a, b, "-o", tmp_path / "loose.yaml")
    r1 = run("plan", a, b, "-o", tmp_path / "strict.yaml", "--strict")
    assert r0.returncode == 0 and r1.returncode == 0, r0.stderr + r1.stderr
    assert "warning" not in r0.stderr  # the premise: a clean estimate
    assert (tmp_path / "loose.yaml").read_bytes() == (tmp_path / "strict.yaml").read_bytes()


def test_batch_strict_refuses_only_the_warned_bag(tmp_path, pairs):
    """An uncalibrated CameraInfo (K = 0, common with ROS drivers) is a note, not a doubt: that bag self-calibrates
    and plans; the forward-moving bag without calibration gets the coarse guess (warned) and is refused."""
    import cv2

    src = tmp_path / "bags"
    src.mkdir()
    for scene, K_ in (("forward", None), ("two_plane", np.zeros((3, 3)))):
        a, b, _ = pairs[scene]
        frames = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in (a, b)]
        write_image_bag(src / f"{scene}.bag", frames, camera_info=K_ is not None, K_=K_)
    premise = run("plan", src / "two_plane.bag", "-o", tmp_path / "premise.csv")
    assert premise.returncode == 0 and "uncalibrated" in premise.stderr, premise.stderr
    r = run("batch", src, "-o", tmp_path / "out", "--strict", "-q")
    assert r.returncode == 1, r.stderr
    rows = {ln.split(",")[0]: ln for ln in (tmp_path / "out" / "summary.csv").read_text().splitlines()[1:]}
    assert ",ok," in rows[str(src / "two_plane.bag")]
    assert ",error," in rows[str(src / "forward.bag")] and "refused (--strict)" in rows[str(src / "forward.bag")]
    assert not (tmp_path / "out" / "forward.csv").exists()


@pytest.mark.parametrize("opts", [("--topic", "/cam/image_raw"), ("--goal-time", "3"), ("--initial-index", "1"),
                                  ("--frames", "0:2")])
def test_bag_options_with_two_images_are_a_usage_error(tmp_path, pairs, opts):
    """Silently ignored before: a user asking for frame 3 s got a plan for the two images, exit 0."""
    a, b, _ = pairs["two_plane"]
    r = run("plan", a, b, *opts, "-o", tmp_path / "p.csv")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and opts[0] in lines[0] and "two images" in lines[0]
    assert not (tmp_path / "p.csv").exists()
