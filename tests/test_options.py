"""The option bundles (ibvsplan.options): parsed once, defaults in one place, the CLI builds them (issue 18)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import click
import numpy as np
import pytest

from ibvsplan.errors import InputError, UsageError
from ibvsplan.options import (BAG_OPTION_NAMES, ESTIMATION_OPTION_NAMES, EstimationOptions, FrameSelection,
                              PlanRequest, check_usage, options_from_kwargs)


def test_light_constants_equal_the_registries_they_copy():
    """options.py must not import numpy (the CLI's --help), so it copies a few names: they stay equal."""
    from ibvsplan import options as o
    from ibvsplan.core import planner
    from ibvsplan.core.algorithms import ALGORITHMS, DEFAULT_ALGORITHM
    from ibvsplan.estimation import features, motion, registry, selection
    from ibvsplan.io import images

    assert o.ALGORITHM_NAMES == tuple(ALGORITHMS)
    assert o.DEFAULT_ALGORITHM == DEFAULT_ALGORITHM
    assert (o.DEFAULT_SAMPLES, o.DEFAULT_MARGIN_PX) == (planner.DEFAULT_SAMPLES, planner.DEFAULT_MARGIN_PX)
    assert o.MOTION_MODES == motion.MOTION_MODES
    assert o.FEATURE_KINDS == features.FEATURE_KINDS
    assert o.DEFAULT_POINTS == selection.DEFAULT_POINTS
    assert o.DEFAULT_RANSAC_PX == registry.RANSAC_PX
    assert o.DEFAULT_MAX_PIXELS == images.DEFAULT_MAX_PIXELS


def test_options_module_is_cheap_to_import():
    code = ("import sys; import ibvsplan.options as o; o.EstimationOptions(); o.FrameSelection(); o.PlanRequest(); "
            "print(sorted(m for m in ('numpy', 'cv2', 'pycolmap', 'scipy', 'rosbags') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


def test_cli_defaults_are_the_bundles_defaults():
    """Every estimation, bag and planning option of the commands defaults to what the bundle defaults to."""
    from ibvsplan.cli._bag_options import bag_options
    from ibvsplan.cli._estimation_options import estimation_options
    from ibvsplan.cli.plan import plan

    cmd = click.command()(estimation_options(bag_options(lambda **kw: None)))
    names = {p.name for p in cmd.params}
    assert names == set(ESTIMATION_OPTION_NAMES) | set(BAG_OPTION_NAMES)
    defaults = cmd.make_context("cmd", []).params  # as the command function receives them
    from_cli = EstimationOptions(**{n: defaults[n] for n in ESTIMATION_OPTION_NAMES})
    ref = EstimationOptions()
    for n in ESTIMATION_OPTION_NAMES:
        assert getattr(from_cli, n) == getattr(ref, n), n
    assert FrameSelection(**{n: defaults[n] for n in BAG_OPTION_NAMES}) == FrameSelection()
    pdef = plan.make_context("plan", ["-o", "x.csv"]).params
    assert (pdef["algorithm"], pdef["samples"]) == (PlanRequest().algorithm, PlanRequest().samples)


def test_spellings_are_parsed_once_into_typed_fields():
    o = EstimationOptions(roi="10,20,300,200", points="all", principal_point="319.5,239.5", features=" orb ",
                          homography_solution=2, motion="ALL", mask=["m0.png", "m1.png"])
    assert o.roi == ((10.0, 20.0, 300.0, 200.0), (10.0, 20.0, 300.0, 200.0))
    assert o.points is None and o.principal_point == (319.5, 239.5) and o.features == "orb"
    assert o.homography_solution == "2" and o.motion == "all" and o.mask == ("m0.png", "m1.png")
    assert EstimationOptions(roi=[(0, 0, 5, 5), "1,1,2,2"]).roi == ((0.0, 0.0, 5.0, 5.0), (1.0, 1.0, 2.0, 2.0))
    assert EstimationOptions(points=np.int64(8)).points == 8
    again = EstimationOptions(**{n: getattr(o, n) for n in ESTIMATION_OPTION_NAMES})  # idempotent on typed values
    assert again.roi == o.roi and again.points == o.points and again.principal_point == o.principal_point
    for bad in (dict(roi="1,2,3"), dict(points="2"), dict(points="many"), dict(principal_point="1"),
                dict(features="surf"), dict(motion="sometimes"), dict(homography_solution="best"), dict(focal=0),
                dict(ransac_px=float("nan")), dict(roi=["0,0,1,1"] * 3), dict(infinity_roi="0,0,-1,5")):
        with pytest.raises(InputError):
            EstimationOptions(**bad)
    assert FrameSelection(frames="100:400").frames == (100, 400)
    with pytest.raises(InputError):
        FrameSelection(initial_index=1.5)
    with pytest.raises(UsageError):
        PlanRequest(algorithm="d")
    req = PlanRequest(margin="100,100,100,50", duration=10)
    assert req.margin.as_tuple() == (100.0, 100.0, 100.0, 50.0) and req.duration == 10.0


def test_the_old_keyword_form_is_reproduced():
    """``as_kwargs`` gives the keywords as the CLI passed them before the bundles: the batch's options fingerprint
    (stored in every batch plan) is over them, so it is unchanged for the CLI's own spellings."""
    old_cli_defaults = {  # what click passed to the pipeline before (ESTIMATION_OPTION_DEFAULTS; features: auto
        # since issue 16, so the fingerprint of a default batch changed once, with its estimates)
        "camera": None, "focal": None, "principal_point": None, "features": "auto", "matches": None,
        "roi": (), "mask": (), "points": "12", "homography_solution": "auto", "undistorted_output": False,
        "ransac_px": None, "motion": "auto", "probe": None, "infinity_roi": None, "infinity_mask": None,
        "strict": False, "max_pixels": None}
    assert EstimationOptions().as_kwargs() == old_cli_defaults
    given = {"roi": ("0,0,640,200",), "points": "all", "principal_point": "319.5,239.5", "focal": 800.0,
             "infinity_roi": "0,0,640,200", "mask": ("a.png", "b.png")}
    est, frames = options_from_kwargs({**old_cli_defaults, **given, "frames": "10:", "goal_index": -2})
    assert est.as_kwargs() == {**old_cli_defaults, **given}
    assert frames.as_kwargs() == {**dict.fromkeys(BAG_OPTION_NAMES), "frames": "10:", "goal_index": -2}
    assert est.given == {"roi", "points", "principal_point", "focal", "infinity_roi", "mask"}
    req = PlanRequest(margin="15", samples=51, given={"margin"})
    assert req.as_kwargs(given_only=True) == {"margin": "15"}
    assert PlanRequest(margin="30,20,10,40").as_kwargs()["margin"] == "30,20,10,40"
    with pytest.raises(TypeError):
        options_from_kwargs({"point": 8})


def test_usage_checks_in_one_place():
    img, bag = dict(bag=False), dict(bag=True)
    check_usage(EstimationOptions(), FrameSelection(), **img)
    cases = [
        (EstimationOptions(probe="p.png"), FrameSelection(), bag, "--probe names a probe image"),
        (EstimationOptions(), FrameSelection(probe_index=1), img, "--probe-index / --probe-time"),
        (EstimationOptions(), FrameSelection(topic="/x", goal_time=2.0), img, "--topic, --goal-time: bag option"),
        (EstimationOptions(infinity_roi="0,0,9,9", infinity_mask="m.png"), FrameSelection(), img, "both --infinity"),
        (EstimationOptions(probe="p.png", infinity_roi="0,0,9,9"), FrameSelection(), img, "two routes"),
        (EstimationOptions(infinity_roi="0,0,9,9", motion="moving"), FrameSelection(), img, "--motion moving"),
        (EstimationOptions(homography_solution=2), FrameSelection(probe_time=1.0), bag, "--homography-solution"),
    ]
    for opts, frames, kind, needle in cases:
        with pytest.raises(UsageError, match=needle):
            check_usage(opts, frames, **kind)


def test_the_old_estimate_geometry_keywords_still_work(paper_pair):
    """One release: the old keywords map onto EstimationOptions, with a DeprecationWarning, same result as a dict."""
    from ibvsplan.io.images import read_gray
    from ibvsplan.pipeline import estimate_geometry

    d, _ = paper_pair
    a, b = read_gray(d / "a.png"), read_gray(d / "b.png")
    geom, rep = estimate_geometry(a, b, EstimationOptions(points=8, roi=((0, 0, 640, 480), None)))
    with pytest.warns(DeprecationWarning, match="estimate_geometry"):
        g_old, r_old = estimate_geometry(a, b, points=8, roi0=(0, 0, 640, 480))
    assert isinstance(r_old, dict) and r_old == rep.to_dict() | {"timings_s": r_old["timings_s"]}
    assert np.array_equal(g_old.p0_px, geom.p0_px) and g_old.meta == geom.meta
    with pytest.raises(TypeError), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        estimate_geometry(a, b, point=8)


def test_the_old_geometry_from_inputs_keywords_still_work(paper_pair):
    from ibvsplan.pipeline import geometry_from_inputs

    d, _ = paper_pair
    files = [str(d / "a.png"), str(d / "b.png")]
    geom, rep = geometry_from_inputs(files, EstimationOptions(points=10))
    with pytest.warns(DeprecationWarning, match="geometry_from_inputs"):
        g_old, r_old = geometry_from_inputs(files, points="10", roi=(), topic=None)
    r_new = rep.to_dict()
    r_new.pop("timings_s"), r_old.pop("timings_s")
    assert r_old == r_new and r_old["inputs"] == files and g_old.meta == geom.meta
