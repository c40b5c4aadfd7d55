"""Behaviour snapshot: run a fixed corpus of commands and record what they produce (run by hand).

A refactoring that claims "same behaviour" is checked by taking a snapshot before and after it and comparing:

    python benchmarks/behaviour_snapshot.py --out /tmp/snap-before          # on the old tree (its venv active)
    python benchmarks/behaviour_snapshot.py --out /tmp/snap-after           # on the new tree
    python benchmarks/behaviour_snapshot.py --compare /tmp/snap-before /tmp/snap-after

Each case records the exit code, the stderr lines and the sha256 of every file the command wrote (outputs
go to a fresh folder per case, named by relative paths, so stderr does not depend on where the snapshot
runs).  The corpus: the sample data (``datasets/make_datasets.py``), ``ibvsplan demo``, the README's Quick
start, every planning option on the sample geometry, the real sets of ``../shared/data`` (skipped when
absent) and a set of bad inputs.  ``manifest.json`` holds it all; ``--compare`` prints the cases that differ.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("IBVSPLAN_SHARED_DATA", REPO.parent / "shared" / "data"))


def _cases(shared: Path | None) -> list[tuple[str, list[str]]]:
    """(name, argv after ``ibvsplan``) in the order they run; paths relative to the case's work folder, in which
    ``D`` links to the datasets folder, ``S`` to ../shared/data and ``prev`` to the outputs of earlier cases."""
    pair = ["D/pairs/synth_initial.png", "D/pairs/synth_goal.png"]
    cam = ["--camera", "D/camera_info.yaml"]
    c: list[tuple[str, list[str]]] = [
        ("help", ["--help"]),
        ("info_bags", ["info", "D/bags"]),
        ("info_bags_yaml", ["info", "D/bags", "--format", "yaml"]),
        ("plan_pair", ["plan", *pair, "-o", "pair.csv"]),
        ("plan_pair_cam", ["plan", *pair, *cam, "-o", "pair.yaml"]),
        ("estimate_pair_cam", ["estimate", *pair, *cam, "-o", "geometry.yaml"]),
        ("estimate_bag", ["estimate", "D/bags/synth_ros1.bag", "-o", "geometry.yaml"]),
        ("estimate_mcap", ["estimate", "D/bags/synth_mcap", "-o", "geometry.yaml"]),
        ("estimate_sqlite", ["estimate", "D/bags/synth_sqlite3", "-o", "geometry.yaml"]),
        ("plan_probe", ["plan", "D/pairs/probe_initial.png", "D/pairs/probe_goal.png", "--probe",
                        "D/pairs/probe_probe.png", "-o", "probe.csv"]),
        ("plan_probe_bag", ["plan", "D/bags/synth_probe_ros1.bag", "--probe-index", "1", "-o", "probe.yaml"]),
        ("plan_pair_all_points", ["plan", *pair, *cam, "--points", "all", "-o", "all.yaml"]),
        ("plan_pair_orb", ["plan", *pair, *cam, "--features", "orb", "-o", "orb.yaml"]),
        ("plan_pair_strict", ["plan", *pair, "--strict", "-o", "strict.yaml"]),
        ("batch", ["batch", "D/bags", "--out-dir", "plans", "--jobs", "2", "-q"]),
        ("batch_outputs", ["batch", "D/bags", "--out-dir", "plans", "--normalized", "--camera-path", "--write-bag",
                           "--duration", "5", "-q"]),
        ("simulate", ["simulate", "--out", "sim"]),
        ("demo", ["demo", "--out", "demo"]),
    ]
    geo = "prev/estimate_bag/geometry.yaml"
    for alg in ("a", "b", "c", "cmin"):
        c.append((f"plan_geo_{alg}", ["plan", "--geometry", geo, "--algorithm", alg, "--margin", "15", "-o", "plan.yaml"]))
    c += [
        ("plan_geo_csv", ["plan", "--geometry", geo, "-o", "plan.csv"]),
        ("plan_geo_duration", ["plan", "--geometry", geo, "--duration", "10", "--samples", "51", "-o", "plan.yaml"]),
        ("plan_geo_all_outputs", ["plan", "--geometry", geo, "--duration", "10", "--normalized", "--camera-path",
                                  "cam.tum", "--write-bag", "plan.bag", "-o", "plan.csv"]),
        ("plan_geo_ros2", ["plan", "--geometry", geo, "--duration", "4", "--write-bag", "planbag", "-o", "plan.yaml"]),
        ("plan_geo_b_select", ["plan", "--geometry", geo, "--algorithm", "b", "--select-point", "3", "-o", "plan.yaml"]),
        ("plan_geo_margin4", ["plan", "--geometry", geo, "--margin", "30,20,10,40", "-o", "plan.yaml"]),
        ("render", ["render", "prev/plan_geo_cmin/plan.yaml", "--image", "D/pairs/synth_goal.png", "-o", "plan.png"]),
        ("render_gif", ["render", "prev/plan_geo_cmin/plan.yaml", "--animate", "plan.gif", "--seconds", "1", "--fps", "5"]),
        # bad inputs: one line, the documented code, nothing written
        ("err_missing_geometry", ["plan", "--geometry", "missing.yaml", "-o", "x.csv"]),
        ("err_bad_margin", ["plan", "--geometry", geo, "--margin", "abc", "-o", "x.csv"]),
        ("err_one_image", ["plan", "D/pairs/synth_initial.png", "-o", "x.csv"]),
        ("err_bad_suffix", ["plan", "--geometry", geo, "-o", "x.txt"]),
        ("err_bad_features", ["plan", *pair, "--features", "surf", "-o", "x.csv"]),
        ("err_bad_roi", ["plan", *pair, "--roi", "1,2,3", "-o", "x.csv"]),
        ("err_probe_and_infinity", ["plan", *pair, "--probe", "D/pairs/probe_probe.png", "--infinity-roi", "0,0,10,10",
                                    "-o", "x.csv"]),
        ("err_bag_opts_images", ["plan", *pair, "--topic", "/x", "-o", "x.csv"]),
    ]
    if shared is None:
        return c
    eih = "S/visp_franka_eye_in_hand"
    e22 = "S/visp_eye_in_hand_2022"
    eth = "S/visp_franka_eye_to_hand"
    rbt = "S/visp_rbt_sequence"
    for a, b in ((1, 2), (1, 5), (3, 6), (2, 8)):
        im = [f"{eih}/franka_image-{a}.png", f"{eih}/franka_image-{b}.png"]
        c += [
            (f"franka_{a}{b}_default", ["estimate", *im, "-o", "g.yaml"]),
            (f"franka_{a}{b}_cam", ["estimate", *im, "--camera", f"{eih}/franka_camera.xml", "-o", "g.yaml"]),
            (f"franka_{a}{b}_board", ["estimate", *im, "--camera", f"{eih}/franka_camera.xml", "--features",
                                      "chessboard:9x6", "-o", "g.yaml"]),
            (f"franka_{a}{b}_board_nocam", ["plan", *im, "--features", "chessboard:9x6", "-o", "p.yaml"]),
        ]
    for a, b in ((1, 3), (2, 7)):
        im = [f"{e22}/image-{a}.png", f"{e22}/image-{b}.png"]
        c += [(f"e22_{a}{b}_board", ["plan", *im, "--camera", f"{e22}/camera.xml", "--features", "chessboard:9x6",
                                     "--duration", "5", "-o", "p.yaml"]),
              (f"e22_{a}{b}_default", ["plan", *im, "--camera", f"{e22}/camera.xml", "-o", "p.yaml"])]
    for a, b in ((1, 2), (4, 7)):
        im = [f"{eth}/franka_image-{a}.png", f"{eth}/franka_image-{b}.png"]
        c += [(f"eth_{a}{b}_tag", ["estimate", *im, "--camera", f"{eth}/franka_camera.xml", "--features",
                                   "apriltag:36h11", "-o", "g.yaml"]),
              (f"eth_{a}{b}_default_cam", ["estimate", *im, "--camera", f"{eth}/franka_camera.xml", "-o", "g.yaml"])]
    c += [
        ("rbt_0_40", ["estimate", f"{rbt}/color_image_0000.png", f"{rbt}/color_image_0040.png", "--camera",
                      f"{rbt}/cam.json", "-o", "g.yaml"]),
        ("rbt_0_40_default", ["plan", f"{rbt}/color_image_0000.png", f"{rbt}/color_image_0040.png", "-o", "p.yaml"]),
        ("graf_focal", ["estimate", "S/opencv_graf/graf1.png", "S/opencv_graf/graf3.png", "--focal", "800", "-o",
                        "g.yaml"]),
        ("graf_default", ["estimate", "S/opencv_graf/graf1.png", "S/opencv_graf/graf3.png", "-o", "g.yaml"]),
        ("box", ["estimate", "S/opencv_box/box.png", "S/opencv_box/box_in_scene.png", "-o", "g.yaml"]),
        ("tag_rot", ["estimate", "S/duckietown_apriltag_rotation/test_image_rotation_0.png",
                     "S/duckietown_apriltag_rotation/test_image_rotation_40.png", "-o", "g.yaml"]),
        ("gen_bag", ["estimate", "S/generated_bags/franka_eye_in_hand.bag", "-o", "g.yaml"]),
        ("gen_db3", ["plan", "S/generated_bags/franka_eye_in_hand_db3", "--features", "chessboard:9x6", "-o",
                     "p.yaml"]),
        ("gen_mcap", ["estimate", "S/generated_bags/rbt_sequence_mcap", "-o", "g.yaml"]),
        ("info_shared", ["info", "S/generated_bags", "S/ctu_vras_spot_bags", "--format", "yaml"]),
        ("batch_shared", ["batch", "S/generated_bags", "--out-dir", "plans", "-q"]),
    ]
    return c


def _hash_tree(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root``, but the links D, S, prev (os.walk does not follow links)."""
    out = {}
    for top, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not (Path(top) / d).is_symlink())
        for f in sorted(files):
            p = Path(top) / f
            if not p.is_symlink():
                out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def take(out: Path, exe: str) -> None:
    out = out.resolve()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    data = out / "_datasets"
    shutil.copytree(REPO / "datasets", data, ignore=shutil.ignore_patterns("bags", "pairs", "out", "truth.yaml",
                                                                             "camera_info.yaml"))
    r = subprocess.run([sys.executable, str(data / "make_datasets.py"), "--force"], capture_output=True, text=True,
                       cwd=data)
    manifest: dict[str, dict] = {"datasets": {"rc": r.returncode, "files": _hash_tree(data)}}
    shared = SHARED if SHARED.is_dir() else None
    for name, argv in _cases(shared):
        work = out / name
        work.mkdir()
        (work / "D").symlink_to(data)
        (work / "prev").symlink_to(out)
        if shared is not None:
            (work / "S").symlink_to(shared)
        env = dict(os.environ, IBVSPLAN_DEBUG="", COLUMNS="100")
        r = subprocess.run([exe, *argv], capture_output=True, text=True, cwd=work, env=env, timeout=900)
        manifest[name] = {"argv": argv, "rc": r.returncode, "stderr": r.stderr.splitlines(),
                          "stdout_sha": hashlib.sha256(r.stdout.encode()).hexdigest(), "files": _hash_tree(work)}
        print(f"{name}: exit {r.returncode}, {len(manifest[name]['files'])} file(s)", file=sys.stderr)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True))


def compare(a: Path, b: Path) -> int:
    ma = json.loads((a / "manifest.json").read_text())
    mb = json.loads((b / "manifest.json").read_text())
    bad = 0
    for name in sorted(set(ma) | set(mb)):
        x, y = ma.get(name), mb.get(name)
        if x is None or y is None:
            print(f"{name}: only in {'after' if x is None else 'before'}")
            bad += 1
            continue
        diffs = [k for k in ("rc", "stderr", "stdout_sha", "files") if x.get(k) != y.get(k)]
        if diffs:
            bad += 1
            print(f"{name}: differs in {', '.join(diffs)}")
            if "stderr" in diffs:
                for line in sorted(set(x["stderr"]) ^ set(y["stderr"])):
                    print(f"   {'-' if line in x['stderr'] else '+'} {line}")
            if "files" in diffs:
                for f in sorted(set(x["files"]) | set(y["files"])):
                    if x["files"].get(f) != y["files"].get(f):
                        print(f"   file {f}: {'missing' if f not in x['files'] else 'changed' if f in y['files'] else 'gone'}")
    print(f"{len(set(ma) | set(mb))} cases, {bad} differ")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="folder for the snapshot (replaced)")
    ap.add_argument("--exe", default=shutil.which("ibvsplan") or "ibvsplan", help="the ibvsplan to run")
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    a = ap.parse_args()
    if a.compare:
        return compare(*a.compare)
    if a.out is None:
        ap.error("give --out DIR or --compare BEFORE AFTER")
    take(a.out, a.exe)
    return 0


if __name__ == "__main__":
    sys.exit(main())
