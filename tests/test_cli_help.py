"""`--help` grouped under headings (cli/_help.py) and stderr lines that name their input (issue 12)."""

from __future__ import annotations

import re
import subprocess
import sys

import click
import pytest
from click.testing import CliRunner

from conftest import CLI, run_cli as _run
from ibvsplan.cli._help import BAG, ESTIMATION, OTHER, OUTPUT, PLANNING, GroupedCommand, in_group, option
from ibvsplan.cli.main import cli


def _help(*cmd: str) -> str:
    r = CliRunner().invoke(cli, [*cmd, "--help"], terminal_width=100)
    assert r.exit_code == 0, r.output
    return r.output


def _sections(text: str) -> dict[str, list[str]]:
    """heading -> option flags listed under it (first flag of each row)."""
    out: dict[str, list[str]] = {}
    cur = None
    for ln in text.splitlines():
        if ln and not ln.startswith(" ") and ln.endswith(":"):
            cur = ln[:-1]
            out[cur] = []
        elif cur is not None and re.match(r"^  -", ln):
            out[cur].append(ln.split()[0].rstrip(","))
    return out


@pytest.mark.parametrize("cmd", ["plan", "estimate", "batch"])
def test_every_option_listed_once_under_a_heading(cmd):
    command = cli.get_command(None, cmd)
    text = _help(cmd)
    secs = _sections(text)
    listed = [f for flags in secs.values() for f in flags]
    for p in command.params:
        if isinstance(p, click.Option) and not p.hidden:
            names = set(p.opts) | set(p.secondary_opts)
            assert sum(f in names for f in listed) == 1, (cmd, p.opts)
    assert secs[OTHER] == ["-h"]  # nothing of ours is left ungrouped
    assert list(secs)[-1] == OTHER
    assert "--camera" in secs[ESTIMATION] and "--ransac-px" in secs[ESTIMATION]
    assert "--topic" in secs[BAG] and "--frames" in secs[BAG]


def test_plan_and_batch_headings_and_examples_first():
    plan = _sections(_help("plan"))
    assert plan[PLANNING] == ["-a", "-n", "--margin", "--duration", "--select-point"]
    assert plan[OUTPUT] == ["-o", "--normalized", "--camera-path", "--write-bag", "--force"] and plan["Input options"] == ["--geometry", "--max-pixels"]
    assert list(plan)[:4] == ["Input options", PLANNING, OUTPUT, ESTIMATION]
    text = _help("batch")
    assert text.index("Example:") < text.index(PLANNING + ":")  # examples before the option table
    assert "ibvsplan batch datasets/bags --out-dir plans" in text
    assert "Batch options" in _sections(text) and "--jobs" not in _sections(text)[OTHER]


def test_one_column_width_across_sections():
    text = _help("plan")
    starts = {len(m.group(1)) for m in re.finditer(r"^(  -\S.*?  +)\S", text, re.M) if len(m.group(1)) <= 34}
    assert len(starts) == 1  # all help texts start in the same column


def test_mechanism_one_liners_and_ungrouped_fallback():
    @click.command(cls=GroupedCommand, help_groups={PLANNING: ("alpha",)})
    @option("--probe", group="Probe options", help="new option, own heading")
    @click.option("--alpha", help="grouped by the command's table")
    @in_group(BAG, click.option("--beta", help="b"), click.option("--gamma", help="g"))
    @click.option("--stray", help="nobody grouped me")
    def cmd(**kw):
        pass

    r = CliRunner().invoke(cmd, ["--help"])
    secs = _sections(r.output)
    assert secs == {PLANNING: ["--alpha"], BAG: ["--beta", "--gamma"], "Probe options": ["--probe"],
                    OTHER: ["--stray", "--help"]}
    assert r.output.index(PLANNING) < r.output.index(BAG) < r.output.index("Probe options") < r.output.index(OTHER)
    assert CliRunner().invoke(cmd, ["--probe", "1", "--beta", "2"]).exit_code == 0  # options still work


def test_help_does_not_import_heavy_modules():
    code = ("import sys; from ibvsplan.cli.main import cli; from click.testing import CliRunner; "
            "[CliRunner().invoke(cli, [c, '--help']) for c in ('plan', 'estimate', 'batch', 'render')]; "
            "print(sorted(m for m in ('cv2', 'pycolmap', 'rosbags', 'scipy.optimize') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


# --- stderr lines name their input -----------------------------------------------------------------


def test_estimate_and_plan_lines_name_their_inputs(tmp_path, paper_pair):
    pair, _ = paper_pair
    a, b = pair / "a.png", pair / "b.png"
    g = tmp_path / "g.yaml"
    r = _run("estimate", a, b, "-o", g)
    assert r.returncode == 0, r.stderr
    label = f"estimate[{a} {b}]: "
    lines = r.stderr.splitlines()
    assert lines and all(ln.startswith((label, f"warning: {label}")) for ln in lines), r.stderr
    assert lines[-1].endswith(f"-> {g}") and "inliers" in lines[-1]
    # plan from the images: its estimation summary and its plan summary both carry plan[INPUTS]
    r = _run("plan", a, b, "--features", "orb", "-o", tmp_path / "p.csv")
    assert r.returncode == 0, r.stderr
    label = f"plan[{a} {b}]: "
    lines = r.stderr.splitlines()
    assert all(ln.startswith((label, f"warning: {label}")) for ln in lines), r.stderr
    assert any(ln.startswith(label + "estimate: orb") for ln in lines)
    # errors too (and stdin is named)
    r = _run("estimate", a, pair / "blank.png", "-o", tmp_path / "x.yaml")
    assert r.returncode == 5 and r.stderr.startswith(f"error: estimate[{a} {pair / 'blank.png'}]: "), r.stderr
    r = subprocess.run(CLI + ["plan", "--geometry", "-", "-o", str(tmp_path / "y.csv")], input="[1, 2]\n",
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 3 and r.stderr.startswith("error: plan[stdin]: "), r.stderr
