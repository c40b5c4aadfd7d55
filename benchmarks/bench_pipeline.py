"""Image-pipeline benchmark: end-to-end `ibvsplan plan INITIAL GOAL -o plan.csv` on a 1280x960 pair.

Targets: SIFT without calibration < 1.5 s, ORB < 0.5 s (wall clock, whole command incl. Python start-up).
Stage breakdown (load, detect, match, estimate, plan, write) from an in-process run of the same steps.

Run:  python benchmarks/bench_pipeline.py [--write docs/benchmarks.md] [--repeat 3]
The machine is shared, so the best of the repeats is the value to compare with the target.
The "Image pipeline" section of the markdown file is replaced (other sections are kept).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import write_section  # noqa: E402

TARGETS = {"sift": 1.5, "orb": 0.5}


def make_pair(d: Path) -> tuple[Path, Path]:
    import cv2

    from ibvsplan.synthetic_images import render_pair

    p = render_pair("two_plane", "general", size=(1280, 960))
    a, b = d / "initial.png", d / "goal.png"
    cv2.imwrite(str(a), p.img0)
    cv2.imwrite(str(b), p.img1)
    return a, b


def stages(a: Path, b: Path, features: str, out: Path) -> dict[str, float]:
    from ibvsplan.core.planner import plan
    from ibvsplan.io.plan_file import write_plan
    from ibvsplan.options import EstimationOptions
    from ibvsplan.pipeline import geometry_from_inputs

    t0 = time.perf_counter()
    geom, rep = geometry_from_inputs([str(a), str(b)], EstimationOptions(features=features))
    t1 = time.perf_counter()
    p = plan(geom)
    t2 = time.perf_counter()
    write_plan(p, out)
    t3 = time.perf_counter()
    tm = dict(rep.timings_s)
    return {"load": tm.get("load", 0.0), "detect": tm.get("detect", 0.0), "match": tm.get("match", 0.0),
            "estimate": tm.get("estimate", 0.0), "plan": t2 - t1, "write": t3 - t2, "in-process total": t3 - t0,
            "_inliers": rep.inliers, "_matches": rep.matches, "_focal": rep.focal_source}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", type=Path, default=None, help="update the 'Image pipeline' section of this markdown file")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    lines: list[str] = []
    out = lines.append
    with tempfile.TemporaryDirectory() as td:
        d = Path(td)
        a, b = make_pair(d)
        import cv2

        out(f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}, "
            f"OpenCV {cv2.__version__}; {time.strftime('%Y-%m-%d')}. Input: synthetic two-plane pair, 1280x960 PNG, "
            "no calibration (focal self-calibration), default options (12 points, cmin, 101 samples).")
        out("")
        out("### End to end: `ibvsplan plan initial.png goal.png -o plan.csv` (wall clock, subprocess)")
        out("")
        out("| features | median s | best s | target s | meets target (best) |")
        out("|---|---:|---:|---:|---|")
        cases = [(feat, [], target) for feat, target in TARGETS.items()]
        cases += [(feat, ["--focal", "1100"], None) for feat in TARGETS]  # known focal: no pycolmap import
        for feat, extra, target in cases:
            ts = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                r = subprocess.run([sys.executable, "-m", "ibvsplan.cli.main", "plan", str(a), str(b), "--features", feat,
                                    *extra, "-o", str(d / f"plan_{feat}.csv")], capture_output=True, text=True)
                ts.append(time.perf_counter() - t0)
                if r.returncode != 0:
                    raise SystemExit(f"plan failed: {r.stderr}")
            label = feat + (" " + " ".join(extra) if extra else "")
            verdict = "-" if target is None else ("yes" if min(ts) < target else "NO")
            out(f"| {label} | {statistics.median(ts):.3f} | {min(ts):.3f} | {'-' if target is None else f'{target:g}'} | {verdict} |")
        ts = []
        geo = d / "g.yaml"
        subprocess.run([sys.executable, "-m", "ibvsplan.cli.main", "estimate", str(a), str(b), "-o", str(geo)], capture_output=True)
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "ibvsplan.cli.main", "plan", "--geometry", str(geo), "-o", str(d / "pg.csv")], capture_output=True)
            ts.append(time.perf_counter() - t0)
        out(f"| (reference: `plan --geometry`, no images) | {statistics.median(ts):.3f} | {min(ts):.3f} | - | - |")
        out("")
        out("### Stage breakdown (in-process, best run, seconds)")
        out("")
        names = ["load", "detect", "match", "estimate", "plan", "write", "in-process total"]
        out("| features | " + " | ".join(names) + " | matches | inliers | focal |")
        out("|---|" + "---:|" * len(names) + "---:|---:|---|")
        for feat in TARGETS:
            runs = [stages(a, b, feat, d / f"p_{feat}.csv") for _ in range(args.repeat)]
            best = min(runs, key=lambda r: r["in-process total"])
            out(f"| {feat} | " + " | ".join(f"{best[n]:.3f}" for n in names)
                + f" | {best['_matches']} | {best['_inliers']} | {best['_focal']} |")
        out("")
        out("`estimate` = focal self-calibration (pycolmap) + E/H estimation + triangulation + selection. "
            "The subprocess time adds Python start-up and imports: the reference row (`plan --geometry`: "
            "Python + numpy + the planner) plus cv2 and pycolmap (~0.1-0.15 s: the self-calibration, and with "
            "--camera/--focal the focal check; see the `--focal` rows and the Start-up section). With ORB the in-process pipeline "
            "is well under 0.2 s, so the 0.5 s target hinges on start-up time on the shared machine.")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write is not None:
        write_section(args.write, 'Image pipeline', 'bench_pipeline.py', text)


if __name__ == "__main__":
    main()
