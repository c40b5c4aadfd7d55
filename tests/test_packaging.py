"""How the project installs: `make install` (the editable install of cli/ mapped to ibvsplan.cli) prints no
alarming setuptools notice (issue 20).

setuptools implements an editable install of a mapped folder with a meta path finder and, at its end, emits
"Editable installation. ... Please be careful with folders in your working directory with the same name as
your package".  The layout is deliberate (cli/ at the top, installed as ibvsplan.cli, never a top-level
`cli` on sys.path), so the Makefile filters that notice; this runs setuptools' own editable build (the PEP 660
hook pip calls) on a copy of the project, with and without the Makefile's filter.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NOTICE = "be careful with folders in your working directory"


def _makefile_pip_env() -> dict[str, str]:
    text = (REPO / "Makefile").read_text()
    m = re.search(r"^PIP_ENV\s*:=\s*(\w+)=\"([^\"]*)\"\s*$", text, re.M)
    assert m, "Makefile defines no PIP_ENV := NAME=\"VALUE\""
    installs = [ln for ln in text.splitlines() if "pip install" in ln and " -e " in ln]
    assert installs and all(ln.strip().startswith("$(PIP_ENV) ") for ln in installs), installs
    return {m.group(1): m.group(2)}


def _build_editable(src: Path, out: Path, extra_env: dict[str, str]) -> str:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    env.update(extra_env)
    out.mkdir()
    code = f"from setuptools import build_meta as b; b.build_editable({str(out)!r})"
    r = subprocess.run([sys.executable, "-c", code], cwd=src, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert list(out.glob("*.whl")), "no editable wheel built"
    return r.stdout + r.stderr


def test_make_install_prints_no_editable_install_notice(tmp_path):
    setuptools = pytest.importorskip("setuptools")
    from packaging.version import Version

    if Version(setuptools.__version__) < Version("77"):
        pytest.skip(f"setuptools {setuptools.__version__} cannot build this pyproject.toml (needs >= 77)")
    pip_env = _makefile_pip_env()
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    for folder in ("ibvsplan", "cli"):
        shutil.copytree(REPO / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__"))
    plain = _build_editable(src, tmp_path / "plain", {})
    if NOTICE not in plain:
        pytest.skip(f"setuptools {setuptools.__version__} does not print the notice")
    shutil.rmtree(src / "build", ignore_errors=True)
    filtered = _build_editable(src, tmp_path / "filtered", pip_env)
    assert NOTICE not in filtered, filtered
