"""`ibvsplan plan` end to end (subprocesses): outputs, summary, warnings, bad input, import hygiene."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import run_cli as run
from ibvsplan.io.geometry_file import geometry_to_dict
from ibvsplan.io.yamlio import to_plain
from ibvsplan.synthetic import paper_replica, rotation_from_axis_angle


def geometry_dict():
    return to_plain(geometry_to_dict(paper_replica().geometry()))


def write_geometry(path: Path, d) -> Path:
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


@pytest.fixture()
def geom_file(tmp_path):
    return write_geometry(tmp_path / "geometry.yaml", geometry_dict())


def test_plan_csv_and_summary(tmp_path, geom_file):
    out = tmp_path / "plan.csv"
    r = run("plan", "--geometry", geom_file, "--margin", "100,100,100,50", "-o", out)
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"plan[{geom_file}]: algorithm cmin")  # names its input
    assert "visible" in lines[0] and "min FOV clearance" in lines[0] and "endpoint residual" in lines[0]
    assert lines[0].endswith(f" -> {out}")
    text = out.read_text().splitlines()
    assert text[0] == "tau,point,id,u,v,Z" and len(text) == 1 + 101 * 8


def test_algorithm_a_warns_not_visible_and_stdout_csv(tmp_path, geom_file):
    r = run("plan", "--geometry", geom_file, "--algorithm", "a", "--margin", "100,100,100,50", "-o", "-")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0] == "tau,point,id,u,v,Z"
    err = r.stderr.splitlines()
    label = f"plan[{geom_file}]: "
    assert any(ln.startswith(f"warning: {label}plan is not visible") for ln in err)
    assert err[-1].startswith(f"{label}algorithm a") and "NOT visible" in err[-1] and err[-1].endswith("-> stdout")
    assert all(ln.startswith((f"warning: {label}", label)) for ln in err)  # every line names the input


def test_options_duration_samples_select_point_yaml(tmp_path, geom_file):
    out = tmp_path / "plan.yaml"
    r = run("plan", "--geometry", geom_file, "-a", "b", "--select-point", "3", "--samples", "11", "--duration", "5",
            "--margin", "0", "-o", out)
    assert r.returncode == 0, r.stderr
    d = yaml.safe_load(out.read_text())
    assert d["algorithm"] == "b" and d["samples"] == 11 and d["duration_s"] == 5.0
    assert d["info"]["selected_point"] == 3 and d["margins"]["left"] == 0.0
    assert d["t_s"][-1] == 5.0 and len(d["u"]) == 11


def test_geometry_from_stdin(tmp_path, geom_file):
    r = run("plan", "--geometry", "-", "-o", "-", input=geom_file.read_text())
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.splitlines()) == 1 + 101 * 8


def test_same_input_same_bytes(tmp_path, geom_file):
    outs = []
    for n in range(2):
        for suffix in ("csv", "yaml"):
            f = tmp_path / f"p{n}.{suffix}"
            assert run("plan", "--geometry", geom_file, "-a", "c", "-o", f).returncode == 0
            outs.append(f.read_bytes())
    assert outs[0] == outs[2] and outs[1] == outs[3]


def _K():
    return paper_replica().K


BAD = {
    "nan": (lambda d: d["p0"][0].__setitem__(0, float("nan")), 4, "NaN"),
    "inf": (lambda d: d["G"][1].__setitem__(2, float("inf")), 4, "NaN or inf"),
    "shape": (lambda d: d.__setitem__("p1", d["p1"][:-1]), 4, "shape"),
    "shape_G": (lambda d: d.__setitem__("G", d["G"][:2]), 4, "shape"),
    "Z_zero": (lambda d: d["Z0"].__setitem__(2, 0.0), 4, "<= 0"),
    "Z_negative": (lambda d: d["Z1"].__setitem__(0, -0.3), 4, "<= 0"),
    "outside": (lambda d: d["p1"].__setitem__(4, [700.0, 20.0]), 4, "outside the field of view"),
    "not_rotation": (lambda d: d.__setitem__("G", np.diag([2.0, 1.0, 0.5]).tolist()), 4, "not similar to a rotation"),
    "near_pi": (lambda d: d.__setitem__("G", (_K() @ rotation_from_axis_angle(np.radians(177.0) * np.array([0.0, 0.6, 0.8])) @ np.linalg.inv(_K())).tolist()), 4, "too close to 180"),
    "missing_key": (lambda d: d.pop("g"), 3, "lacks key"),
    "not_numeric": (lambda d: d.__setitem__("g", ["a", "b", "c"]), 4, "not numeric"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_geometry_one_error_line_exit_code_no_output(tmp_path, case):
    mutate, code, msg = BAD[case]
    d = geometry_dict()
    mutate(d)
    g = write_geometry(tmp_path / "geometry.yaml", d)
    out = tmp_path / "plan.csv"
    r = run("plan", "--geometry", g, "-o", out)
    assert r.returncode == code, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert msg in lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["geometry.yaml"]  # no temp files either


@pytest.mark.parametrize(
    "content, code, msg",
    [(None, 3, "not found"), ("p0: [[1, 2]\nZ0: :\n", 3, "not valid YAML"), ("- 1\n- 2\n", 3, "mapping")],
)
def test_missing_or_malformed_file(tmp_path, content, code, msg):
    g = tmp_path / "geometry.yaml"
    if content is not None:
        g.write_text(content)
    out = tmp_path / "plan.yaml"
    r = run("plan", "--geometry", g, "-o", out)
    assert r.returncode == code
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and msg in lines[0]
    assert not out.exists()


def test_near_pi_warning_but_plans(tmp_path):
    d = geometry_dict()
    K = _K()
    d["G"] = (K @ rotation_from_axis_angle(np.radians(172.0) * np.array([0.0, 0.6, 0.8])) @ np.linalg.inv(K)).tolist()
    # a consistent geometry for that rotation is not needed for this check; keep the points and depths
    g = write_geometry(tmp_path / "g.yaml", d)
    r = run("plan", "--geometry", g, "-a", "a", "-o", tmp_path / "p.csv")
    assert r.returncode == 0, r.stderr
    assert any(ln.startswith(f"warning: plan[{g}]: rotation of 172.0 deg") for ln in r.stderr.splitlines())


@pytest.mark.parametrize(
    "args",
    [
        ["plan", "-o", "x.csv"],  # neither --geometry nor inputs
        ["plan", "a.png", "b.png", "--geometry", "g.yaml", "-o", "x.csv"],
        ["plan", "--geometry", "g.yaml", "--algorithm", "z", "-o", "x.csv"],
        ["plan", "--geometry", "g.yaml", "--samples", "1", "-o", "x.csv"],
        ["plan", "--geometry", "g.yaml"],  # no -o
    ],
)
def test_usage_errors_exit_2(tmp_path, args):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert not (tmp_path / "x.csv").exists()


def test_bad_margin_and_suffix(tmp_path, geom_file):
    # malformed values are usage errors (2); margins that leave no FOV for this image are geometry errors (4)
    for args, code in ((["--margin", "1,2"], 2), (["--margin", "300"], 4), (["--margin", "-5"], 2)):
        r = run("plan", "--geometry", geom_file, *args, "-o", tmp_path / "p.csv")
        assert r.returncode == code and len(r.stderr.splitlines()) == 1 and r.stderr.startswith("error: ")
    r = run("plan", "--geometry", geom_file, "-o", tmp_path / "p.txt")
    assert r.returncode == 3 and r.stderr.startswith(f"error: plan[{geom_file}]: unknown plan format")
    assert not list(tmp_path.glob("p.*"))


def test_inputs_go_through_the_pipeline(tmp_path):
    r = run("plan", tmp_path / "missing_a.png", tmp_path / "missing_b.png", "-o", tmp_path / "p.csv")
    assert r.returncode == 3
    assert r.stderr.startswith("error: ") and "not found" in r.stderr
    assert len(r.stderr.splitlines()) == 1, r.stderr
    assert not (tmp_path / "p.csv").exists()


def test_help_has_example():
    r = run("plan", "--help")
    assert r.returncode == 0 and "Example:" in r.stdout
    for name in ("--geometry", "--algorithm", "--samples", "--margin", "--duration", "--select-point", "--output"):
        assert name in r.stdout


def test_plan_from_geometry_imports_no_heavy_modules(tmp_path, geom_file):
    code = f"""
import sys
from ibvsplan.cli.main import cli
try:
    cli(["plan", "--geometry", {str(geom_file)!r}, "-o", {str(tmp_path / 'p.yaml')!r}], prog_name="ibvsplan")
except SystemExit as e:
    assert not e.code, e.code
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("cv2", "pycolmap", "rosbags") or m.startswith("scipy.optimize"))
print(",".join(heavy))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""
    assert (tmp_path / "p.yaml").exists()


def test_top_level_help_does_not_import_numpy():
    code = """
import sys
from ibvsplan.cli.main import cli
try:
    cli(["--help"], prog_name="ibvsplan")
except SystemExit:
    pass
print("numpy" in sys.modules)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip().splitlines()[-1] == "False"


def test_select_point_out_of_range_and_ignored_warning(tmp_path, geom_file):
    r = run("plan", "--geometry", geom_file, "-a", "b", "--select-point", "8", "-o", tmp_path / "p.csv")
    assert r.returncode == 4 and r.stderr.startswith(f"error: plan[{geom_file}]: select point 8 is out of range")
    assert len(r.stderr.splitlines()) == 1 and not (tmp_path / "p.csv").exists()
    r = run("plan", "--geometry", geom_file, "-a", "cmin", "--select-point", "2", "-o", tmp_path / "p.csv")
    assert r.returncode == 0
    assert f"warning: plan[{geom_file}]: select point is used by algorithm b only (ignored for cmin)" in r.stderr.splitlines()
