"""examples/mvtb_track.py's command line and inputs, in the project's own venv (issue 20: it only ran the
built-in replica).  The toolbox itself (extra ``interop``) is not needed: ``--help`` and the inputs import
only ibvsplan; the tracking with MVTB is tests/test_interop_mvtb.py's (skipped without the extra)."""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mvtb_track.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("mvtb_track_cli", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mvtb_track_cli"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_help_lists_plan_and_geometry_with_help_texts_without_the_toolbox():
    code = (f"import runpy, sys; sys.argv = ['mvtb_track.py', '--help']\n"
            f"try:\n    runpy.run_path({str(EXAMPLE)!r}, run_name='__main__')\n"
            "except SystemExit as e:\n    assert e.code == 0\n"
            "print('toolbox imported:', 'machinevisiontoolbox' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.rstrip().endswith("toolbox imported: False")
    opts = re.findall(r"^  (--[a-z-]+)(?: [A-Z_]+)?(.*)$", r.stdout, re.M)
    names = {o for o, _ in opts}
    assert {"--plan", "--geometry", "--duration", "--gain", "--dt", "--zeta-error"} <= names
    for o in names:  # every option has a help text (on its line or the next)
        block = r.stdout.split(o, 1)[1].split("\n  --", 1)[0]
        assert len(block.split()) >= 4, (o, block)
    assert "Example:" in r.stdout


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from ibvsplan.core.planner import plan
    from ibvsplan.io.geometry_file import save_geometry
    from ibvsplan.io.plan_file import write_plan
    from ibvsplan.synthetic import paper_replica

    d = tmp_path_factory.mktemp("mvtb")
    sc = paper_replica()
    g = sc.geometry(zeta=1.0)
    save_geometry(dataclasses.replace(g, K=sc.K), d / "g.yaml")
    p = plan(dataclasses.replace(g, K=sc.K), "cmin", samples=101, margin=sc.margins, duration=10.0)
    write_plan(p, d / "plan.yaml")
    untimed = plan(dataclasses.replace(g, K=sc.K), "cmin", samples=51, margin=sc.margins)
    write_plan(untimed, d / "untimed.yaml")
    return d, sc


def test_plan_file_tracked_in_the_world_of_the_geometry_file_reaches_the_goal(example, files):
    d, sc = files
    a = example.parser().parse_args(["--plan", str(d / "plan.yaml"), "--geometry", str(d / "g.yaml")])
    world, p, what = example.load_inputs(a)
    assert what.startswith(f"plan {d / 'plan.yaml'} (cmin, 10 s)")
    assert float(p.t_s[-1]) == pytest.approx(10.0)
    # the world rebuilt from the geometry file is the replica's, in frame 0 (zeta = 1: metres)
    assert np.allclose(world.goal_centre_0, sc.t_0_from_1, atol=1e-6)
    run = example.track_with_ibvsplan(world, p, gain=1.0, dt=0.05, zeta_error=0.2)
    assert run.failure is None and run.final_error_px < 1e-2
    rows = example.table_rows(world, [run])
    assert rows[0]["visible (sensor)"] and "camera path zeta" in rows[0]


def test_plan_file_alone_uses_its_own_end_points(example, files):
    d, sc = files
    world, p, _ = example.load_inputs(example.parser().parse_args(["--plan", str(d / "plan.yaml")]))
    assert np.allclose(world.goal_centre_0, sc.t_0_from_1, atol=1e-6)
    with pytest.raises(SystemExit, match="not timed"):
        example.load_inputs(example.parser().parse_args(["--plan", str(d / "untimed.yaml")]))


def test_geometry_file_alone_is_planned_with_the_options(example, files):
    d, _ = files
    a = example.parser().parse_args(["--geometry", str(d / "g.yaml"), "--algorithm", "b", "--duration", "6",
                                     "--samples", "41", "--margin", "30"])
    world, p, what = example.load_inputs(a)
    assert (p.algorithm, p.T, float(p.t_s[-1])) == ("b", 41, pytest.approx(6.0))
    assert p.margins.as_tuple() == (30.0, 30.0, 30.0, 30.0) and world.margins == p.margins
