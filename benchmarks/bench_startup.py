"""Start-up of the common commands: what they import and what it costs (``python -X importtime``).

Run:  python benchmarks/bench_startup.py [--runs 7] [--write docs/benchmarks.md]

Inputs: the sample data of ``datasets/make_datasets.py`` (made in a temporary folder: a 640x480 pair, its
``camera_info.yaml``, a ROS1 bag).  Every command runs ``--runs`` times (after one warm-up run that writes the
bytecode caches, into a temporary ``PYTHONPYCACHEPREFIX``: the figures are those of an installed package, not
of compiling the sources); the table gives medians.  ``imports`` is the whole import time of the run; a package's
figure is the cumulative time of its first import (its own imports included); ``ibvsplan`` is the self time of
ibvsplan's own modules.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import write_section  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
#: packages whose import cost is reported (first import, cumulative)
PACKAGES = ("click", "numpy", "yaml", "cv2", "pycolmap", "scipy", "rosbags")
LINE = re.compile(r"^import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)")


def commands(d: Path, out: Path) -> dict[str, list[str]]:
    pair = [str(d / "pairs" / "synth_initial.png"), str(d / "pairs" / "synth_goal.png")]
    return {
        "ibvsplan --help": ["--help"],
        "plan --geometry G": ["plan", "--geometry", str(out / "g.yaml"), "-o", str(out / "p.csv")],
        "plan I0 I1 --camera cam.yaml": ["plan", *pair, "--camera", str(d / "camera_info.yaml"), "-o", str(out / "p.csv")],
        "plan I0 I1": ["plan", *pair, "-o", str(out / "p.csv")],
        "estimate BAG": ["estimate", str(d / "bags" / "synth_ros1.bag"), "-o", str(out / "b.yaml")],
    }


def _root(name: str) -> str | None:
    r = name.split(".")[0]
    return r if r in PACKAGES or r == "ibvsplan" else None


def measure(argv: list[str], env: dict) -> tuple[int, float, dict[str, float]]:
    """One run: (exit code, wall s, {what: ms}) from the ``-X importtime`` lines (post-order: an entry's parent is
    the next entry with a smaller depth)."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "ibvsplan", *argv], capture_output=True, text=True,
                       env=env)
    wall = time.perf_counter() - t0
    rows = [(len(m.group(3)) // 2, m.group(4), int(m.group(2)), int(m.group(1)))
            for m in map(LINE.match, r.stderr.splitlines()) if m]
    ms = {"imports": sum(c for d, _, c, _ in rows if d == 0) / 1000,
          "ibvsplan": sum(s for _, n, _, s in rows if _root(n) == "ibvsplan") / 1000}
    for i, (depth, name, cum, _) in enumerate(rows):
        rt = _root(name)
        if rt is None or rt == "ibvsplan":
            continue
        parent = next((n for d, n, _, _ in rows[i + 1:] if d < depth), None)
        if parent is None or _root(parent) != rt:
            ms[rt] = ms.get(rt, 0.0) + cum / 1000
    return r.returncode, wall, ms


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--write", type=Path, default=None, help="update the 'Start-up' section of this markdown file")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = tmp / "data"
        shutil.copytree(REPO / "datasets", data, ignore=shutil.ignore_patterns("bags", "pairs", "out"))
        subprocess.run([sys.executable, str(data / "make_datasets.py"), "--force"], cwd=data, check=True,
                       capture_output=True)
        out = tmp / "out"
        out.mkdir()
        env = dict(os.environ, PYTHONPYCACHEPREFIX=str(tmp / "pycache"), OPENCV_LOG_LEVEL="SILENT")
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        cmds = commands(data, out)
        subprocess.run([sys.executable, "-m", "ibvsplan", "estimate", *cmds["plan I0 I1 --camera cam.yaml"][1:3],
                        "--camera", str(data / "camera_info.yaml"), "-o", str(out / "g.yaml")], env=env, check=True,
                       capture_output=True)
        results = {}
        for name, argv in cmds.items():
            measure(argv, env)  # warm-up: bytecode caches
            runs = [measure(argv, env) for _ in range(a.runs)]
            if any(rc != 0 for rc, _, _ in runs):
                raise SystemExit(f"{name}: exit {runs[0][0]}")
            keys = {k for _, _, ms in runs for k in ms}
            results[name] = (statistics.median(w for _, w, _ in runs),
                             {k: statistics.median(ms.get(k, 0.0) for _, _, ms in runs) for k in keys})
    text = table(results, a.runs)
    print(text)
    if a.write:
        write_section(a.write, "Start-up", "bench_startup.py", text)
    return 0


def table(results: dict, runs: int) -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    head = ["command", "wall s", "imports ms", "ibvsplan ms", *(f"{p} ms" for p in PACKAGES)]
    lines = [f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared; load average {load:.1f} during the run), "
             f"Python {platform.python_version()}; {time.strftime('%Y-%m-%d')}. Medians of {runs} runs of "
             "`python -X importtime -m ibvsplan ...` on the sample data (640x480), bytecode cached; a package's "
             "figure is its first import (cumulative), - = not imported.", "",
             "| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for name, (wall, ms) in results.items():
        cells = [f"{wall:.3f}", f"{ms['imports']:.0f}", f"{ms['ibvsplan']:.0f}",
                 *(f"{ms[p]:.0f}" if ms.get(p) else "-" for p in PACKAGES)]
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    lines += ["", "What each run needs: `--help` only click; `plan --geometry` numpy and yaml (the planner, no cv2, "
              "pycolmap, scipy.optimize, rosbags: tested); images add cv2 and, with natural features, pycolmap: the "
              "focal self-calibration without a calibration, and with `--camera` / `--focal` the focal check (the "
              "given focal against the one the views imply, `estimation.focal_check`), which a target (`--features "
              "chessboard:...`) with a calibration skips. A bag adds rosbags. An estimate imports the module of the one "
              "two-view route it runs (`estimation/routes.py`)."]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
