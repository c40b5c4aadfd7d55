"""`ibvsplan demo`: files, table, and the paper's qualitative result."""

from __future__ import annotations

import subprocess
import sys

from ibvsplan.demo import comparison_rows, format_table, run_demo
from ibvsplan.io.geometry_file import load_geometry
from ibvsplan.io.plan_file import read_plan


def test_run_demo_writes_plans_and_reproduces_the_paper(tmp_path):
    res = run_demo(tmp_path / "out", samples=201)
    names = {f.name for f in (tmp_path / "out").iterdir()}
    assert {"geometry.yaml"} | {f"plan_{a}.{s}" for a in ("a", "b", "c", "cmin") for s in ("csv", "yaml")} <= names
    load_geometry(tmp_path / "out" / "geometry.yaml")
    assert read_plan(tmp_path / "out" / "plan_cmin.yaml").algorithm == "cmin"
    rows = {r["algorithm"]: r for r in res["rows"]}
    assert not rows["a"]["visible"] and rows["c"]["visible"] and rows["cmin"]["visible"] and rows["b"]["visible"]
    assert rows["c"]["max_image_step_px"] > 20 * rows["cmin"]["max_image_step_px"]
    assert rows["cmin"]["camera_max_deviation_cm"] < rows["b"]["camera_max_deviation_cm"]
    assert rows["a"]["camera_max_deviation_cm"] < 1e-6
    assert abs(rows["a"]["camera_path_length_cm"] - 100 * res["scene"].distance_m) < 1e-6
    lines = res["table"].splitlines()
    assert lines[0].split()[0] == "algorithm" and len(lines) == 2 + 4


def test_table_functions_are_reusable():
    from ibvsplan.core.planner import plan
    from ibvsplan.synthetic import paper_replica

    sc = paper_replica()
    p = plan(sc.geometry(), "b", samples=11, margin=sc.margins)
    rows = comparison_rows([p])  # without K: image numbers only
    assert "camera_max_deviation_cm" not in rows[0]
    t = format_table(rows)
    assert "camera" not in t and t.splitlines()[2].startswith("b")


def test_demo_cli(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ibvsplan.cli.main", "demo", "--out", str(tmp_path / "d")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0].startswith("algorithm")
    assert [ln.split()[0] for ln in r.stdout.splitlines()[2:]] == ["a", "b", "c", "cmin"]
    assert all(ln.startswith(("demo:", "warning:")) for ln in r.stderr.splitlines())
    r2 = subprocess.run([sys.executable, "-m", "ibvsplan.cli.main", "demo", "--help"], capture_output=True, text=True)
    assert "Example" in r2.stdout
