"""Shared fixtures.  Real fixtures live in ../shared/data beside the checkout (CI has it; a user machine may not)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("IBVSPLAN_SHARED_DATA", REPO.parent / "shared" / "data"))
#: the command in a fresh interpreter (tests where the process boundary matters: exit codes, fd 2, imports)
CLI = [sys.executable, "-m", "ibvsplan.cli.main"]


def run_cli(*args, cwd=None, input=None, timeout=180):
    """``ibvsplan ARGS...`` as a subprocess; the completed process with text stdout and stderr."""
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True, cwd=cwd, input=input,
                          timeout=timeout)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path to ../shared/data; skips the test cleanly when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real fixtures not found at {SHARED_DATA} (set IBVSPLAN_SHARED_DATA)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def paper_pair(tmp_path_factory):
    """The rendered two-plane scene under the paper's motion, as files (read-only use): ``a.png``, ``b.png``
    (640x480), ``small.png`` (a 320x240 crop of b), ``blank.png`` (uniform grey), ``text.png`` (not an image).
    Returns (folder, the ``render_pair`` result with its ground truth)."""
    import cv2
    import numpy as np

    from ibvsplan.synthetic_images import render_pair

    d = tmp_path_factory.mktemp("paper_pair")
    p = render_pair("two_plane", "paper")
    cv2.imwrite(str(d / "a.png"), p.img0)
    cv2.imwrite(str(d / "b.png"), p.img1)
    cv2.imwrite(str(d / "small.png"), p.img1[:240, :320])
    cv2.imwrite(str(d / "blank.png"), np.full((480, 640), 128, np.uint8))
    (d / "text.png").write_text("not an image")
    return d, p
