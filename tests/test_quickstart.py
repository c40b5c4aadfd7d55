"""The README's Quick start block, run literally (read from README.md) in a temporary copy of the repo.

The copy gets the repo's tracked and untracked-but-not-ignored files, is made a git repository, and its
``.venv`` is a symlink to the running virtual environment (no reinstall: pyproject.toml is dated back so
``make`` sees the install stamp as up to date).  Each command of the block runs in one bash session
(``source`` carries over); its exit code is recorded after it, and the outputs it names must exist.  At the
end ``git status`` of the copy must be empty: the Quick start leaves a clone clean.
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def quickstart_commands(readme: str) -> list[str]:
    """The command lines of the first ``sh`` block after the '## Quick start' heading."""
    sec = readme.split("\n## Quick start", 1)
    assert len(sec) == 2, "README has no '## Quick start' section"
    m = re.search(r"```sh\n(.*?)\n```", sec[1].split("\n## ", 1)[0], re.S)
    assert m, "no ```sh block in the Quick start"
    cmds = [ln for ln in m.group(1).splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert not [c for c in cmds if c.rstrip().endswith("\\")], "one command per line, please"
    return cmds


def _files_to_copy() -> list[str]:
    r = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, capture_output=True)
    if r.returncode != 0:  # not a git checkout: everything but the usual generated folders
        skip = {".git", ".venv", "demo_out", "out", "plans", "build", ".pytest_cache", "__pycache__"}
        return [str(p.relative_to(REPO)) for p in REPO.rglob("*")
                if p.is_file() and not (set(p.relative_to(REPO).parts) & skip)]
    return [f for f in r.stdout.decode().split("\0") if f and (REPO / f).is_file()]


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    venv = Path(sys.prefix)
    if sys.prefix == sys.base_prefix or not (venv / "bin" / "ibvsplan").exists() or not (venv / ".installed-stamp").exists():
        # without make's install stamp, `make demo` in the copy would rebuild the (symlinked, real) venv
        pytest.skip("needs the project's virtual environment made by `make install` / `make test`")
    if shutil.which("make") is None or shutil.which("git") is None or shutil.which("bash") is None:
        pytest.skip("needs make, git and bash")
    root = tmp_path_factory.mktemp("clone") / "ibvsplan"
    for f in _files_to_copy():
        dst = root / f
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / f, dst)
    os.utime(root / "pyproject.toml", (0, 0))  # older than the venv's install stamp: make does not reinstall
    (root / ".venv").symlink_to(Path(sys.prefix))
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "init.defaultBranch=main"]
    subprocess.run(git + ["init", "-q"], cwd=root, check=True)
    (root / ".git" / "info" / "exclude").write_text(".venv\n")  # a symlink: the '.venv/' pattern does not match it
    subprocess.run(git + ["add", "-A"], cwd=root, check=True)
    subprocess.run(git + ["commit", "-qm", "clone"], cwd=root, check=True)
    return root


@pytest.fixture(scope="module")
def ran(clone):
    cmds = quickstart_commands((clone / "README.md").read_text())
    script = ["set -o pipefail"]
    for k, c in enumerate(cmds):
        script += [c, f'echo "@@quickstart {k} $?" >&2']
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "MAKEFLAGS", "MAKELEVEL", "MFLAGS")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if not p.startswith(sys.prefix))
    r = subprocess.run(["bash", "-c", "\n".join(script)], cwd=clone, capture_output=True, text=True, env=env,
                       timeout=600)
    codes = {int(k): int(rc) for k, rc in re.findall(r"^@@quickstart (\d+) (\d+)$", r.stderr, re.M)}
    return cmds, codes, r


def test_every_quickstart_command_succeeds(ran):
    cmds, codes, r = ran
    assert len(cmds) >= 8 and cmds[0].startswith("make demo")
    failed = [(cmds[k], rc) for k, rc in codes.items() if rc != 0]
    assert len(codes) == len(cmds) and not failed, f"{failed}\n--- stderr ---\n{r.stderr[-4000:]}"


def test_quickstart_outputs_exist_and_are_valid(ran, clone):
    cmds, codes, r = ran
    named = []
    for c in cmds:
        for flag, path in re.findall(r"(?:^|\s)(-o|--out-dir|--out|--animate)\s+(\S+)", c):
            if path != "-":
                named.append((flag, clone / path))
    assert named
    for flag, p in named:
        assert p.exists(), f"{p} ({flag}) was not written"
        if p.is_file():
            assert p.stat().st_size > 0
    out = r.stdout.splitlines()  # `plan -o - | head -3`: the CSV header and two rows on stdout
    k = out.index("tau,point,id,u,v,Z")
    assert [len(ln.split(",")) for ln in out[k + 1:k + 3]] == [6, 6]
    # the folder form of batch planned every sample bag (ROS1, ROS2 sqlite3, ROS2 mcap, the probe bag)
    batch = [c for c in cmds if c.startswith("ibvsplan batch ")]
    assert batch and " datasets/bags " in batch[0] + " "
    rows = list(csv.DictReader((clone / "plans" / "summary.csv").open()))
    made = sorted(p.name for p in (clone / "datasets" / "bags").iterdir() if not p.name.startswith("."))
    assert {"synth_mcap", "synth_ros1.bag", "synth_sqlite3"} <= set(made)
    assert sorted(Path(row["bag"]).name for row in rows) == made
    assert all(row["status"] == "ok" for row in rows)
    for flag, p in named:
        if p.suffix == ".png":
            assert cv2.imread(str(p)) is not None
        if p.suffix == ".mp4":
            cap = cv2.VideoCapture(str(p))
            assert cap.isOpened() and cap.get(cv2.CAP_PROP_FRAME_COUNT) > 10
            cap.release()


def test_quickstart_leaves_the_clone_clean(ran, clone):
    st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=clone, capture_output=True,
                        text=True, check=True)
    assert st.stdout == "", f"the Quick start leaves files git does not ignore:\n{st.stdout}"


def _readme_log(clone: Path):  # noqa: ANN202 - the module docs/readme_log.py of the clone
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_log", clone / "docs" / "readme_log.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_sample_log_lines_are_what_the_quick_start_prints(ran, clone):
    """The README's sample stderr lines (once 495 matches / 7.49 px, while the Quick start printed 403 / 8.65):
    those of Quick start commands must be in the Quick start's own stderr, and all of them what a real run
    prints now (`make readme-log` rewrites them)."""
    cmds, codes, r = ran
    log = _readme_log(clone)
    lines = log.block((clone / "README.md").read_text())
    assert len(lines) == len(log.COMMANDS)
    quickstart = [c.split("#")[0].split() for c in cmds]
    printed = r.stderr.splitlines()
    shown = 0
    for (cmd, prefix), line in zip(log.COMMANDS, lines):
        assert line.startswith(prefix), line
        if cmd.split() in quickstart:
            assert line in printed, f"README shows {line!r}; the Quick start printed:\n{r.stderr[-3000:]}"
            shown += 1
    assert shown >= 2  # the estimate and the plan summary lines
    assert log.run_lines(clone / "datasets", exe=str(Path(sys.prefix) / "bin" / "ibvsplan")) == lines
