"""Bag reading and batch throughput: bags/s and images decoded/s against a plain rosbags read loop,
and the `--jobs 2` speed-up of `ibvsplan batch` (estimate + plan + write per bag).

Run:  python benchmarks/bench_batch.py [--bags 8] [--write docs/benchmarks.md]

* read: `ibvsplan.io.bags.read_image_pair` (first and last frame, gray uint8, CameraInfo) on the
  same bags as a plain loop (AnyReader, iterate the image topic, deserialize every message,
  keep the first and the last, convert those two to gray).  Both decode 2 images per bag.
* long bag: the same on one 100-frame 640x480 mono8 bag (the last frame forces a pass over it).
* batch: `ibvsplan.batch.run_batch` over N 640x480 bags (4 frames, ROS1/sqlite3/mcap in turn; SIFT,
  calibration from CameraInfo) with --jobs 1 and --jobs 2 (= one spawned worker + the calling process);
  `force=True` so nothing is skipped.  Wall time, worker start-up (imports) included.

The machine is shared (2 cores, other jobs running): the best of a few repetitions is reported.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import write_section  # noqa: E402

T0 = 1_700_000_000 * 10**9
DT = 10**8


def _best(fn, reps: int) -> tuple[float, float]:
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts), statistics.median(ts)


def make_bags(tmp: Path, n: int, size=(640, 480)) -> list[Path]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "datasets"))
    from make_datasets import render_sequence

    from ibvsplan.io.bag_writer import BagWriter

    imgs, K, _ = render_sequence(4, size)
    out = []
    for i in range(n):
        kind = ("ros1", "sqlite3", "mcap")[i % 3]
        p = tmp / (f"b{i:02d}.bag" if kind == "ros1" else f"b{i:02d}_{kind}")
        with BagWriter(p, kind) as w:
            for j, g in enumerate(imgs):
                w.image("/camera/image_raw", T0 + j * DT, g, "mono8")
                w.camera_info("/camera/camera_info", T0 + j * DT, K, size)
        out.append(p)
    return out


def make_long_bag(tmp: Path, frames: int = 100) -> Path:
    from ibvsplan.io.bag_writer import BagWriter

    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    p = tmp / "long.bag"
    with BagWriter(p) as w:
        for j in range(frames):
            w.image("/camera/image_raw", T0 + j * DT, np.roll(base, j, axis=1), "mono8")
    return p


def plain_loop(paths) -> int:
    """What a user would write with rosbags alone (mono8 only)."""
    import cv2
    from rosbags.highlevel import AnyReader

    n = 0
    for p in paths:
        with AnyReader([Path(p)]) as r:
            conns = [c for c in r.connections if c.topic == "/camera/image_raw"]
            first = last = None
            for c, _t, raw in r.messages(connections=conns):
                m = r.deserialize(raw, c.msgtype)
                if first is None:
                    first = m
                last = m
            for m in (first, last):
                img = np.frombuffer(m.data, np.uint8).reshape(m.height, m.step)[:, : m.width]
                cv2.GaussianBlur(img, (1, 1), 0)  # touch the pixels, like a conversion would
                n += 1
    return n


def ours(paths) -> int:
    from ibvsplan.io.bags import read_image_pair

    for p in paths:
        read_image_pair(p)
    return 2 * len(paths)


CPU_USED: dict[int, float] = {}


def _cpu_s() -> float:
    import resource

    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def run_batch_once(paths, out: Path, jobs: int) -> None:
    from ibvsplan.batch import run_batch

    c0, t0 = _cpu_s(), time.perf_counter()
    res = run_batch([str(p) for p in paths], out, jobs=jobs, force=True)
    CPU_USED[jobs] = (_cpu_s() - c0) / (time.perf_counter() - t0)  # cores busy on average (last run)
    bad = [r for r in res.rows if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"batch failed: {bad[:2]}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bags", type=int, default=8, help="number of small bags for the batch runs [8]")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--write", type=Path, default=None, help="update the 'Bags and batch' section of this markdown file")
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="bench_batch_"))
    try:
        bags = make_bags(tmp, a.bags)
        long_bag = make_long_bag(tmp)
        ours(bags[:1]), plain_loop(bags[:1])  # warm-up (imports, type compilation)
        rows = []
        for label, paths in ((f"{a.bags} bags (4 frames 640x480)", bags), ("1 long bag (100 frames 640x480)", [long_bag] * 3)):
            tp, _ = _best(lambda: plain_loop(paths), a.reps)
            to, _ = _best(lambda: ours(paths), a.reps)
            n = len(paths)
            rows.append((label, n / tp, 2 * n / tp, n / to, 2 * n / to, tp / to))
        t1, _ = _best(lambda: run_batch_once(bags, tmp / "out1", 1), max(1, a.reps - 1))
        t2, _ = _best(lambda: run_batch_once(bags, tmp / "out2", 2), max(1, a.reps - 1))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    load1 = os.getloadavg()[0]
    lines = [
        f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}; best of {a.reps}; "
        f"1-min load average {load0:.1f} before, {load1:.1f} after (other jobs on the machine).",
        "",
        "| reading (first + last frame per bag) | plain rosbags loop bags/s | images/s | read_image_pair bags/s | images/s | ratio ours/plain |",
        "|---|---|---|---|---|---|",
    ]
    for label, pb, pi, ob, oi, ratio in rows:
        lines.append(f"| {label} | {pb:.1f} | {pi:.1f} | {ob:.1f} | {oi:.1f} | {ratio:.2f} |")
    lines += [
        "",
        "| batch (estimate + plan + write, per bag) | wall s | bags/s | speed-up | cores busy (cpu s / wall s) |",
        "|---|---|---|---|---|",
        f"| {a.bags} bags 640x480, --jobs 1 | {t1:.2f} | {a.bags / t1:.2f} | 1.00 | {CPU_USED.get(1, float('nan')):.2f} |",
        f"| {a.bags} bags 640x480, --jobs 2 | {t2:.2f} | {a.bags / t2:.2f} | {t1 / t2:.2f} | {CPU_USED.get(2, float('nan')):.2f} |",
        "",
        "read_image_pair does more than the plain loop: it detects the topic, turns CameraInfo into a CameraModel",
        "and converts any encoding to gray. On ROS1 it reads only the two selected messages, seeking by the",
        "index times, while the plain loop deserializes every message. Reading costs 15-30 ms per bag (mostly",
        "rosbags opening the bag); the per-bag cost in a batch (~0.5 s) is feature extraction and estimation.",
        "",
        "--jobs 2 is one spawned worker plus the calling process. The worker pays its imports (~1.4 s for cv2,",
        "pycolmap and scipy) before its first bag. --jobs 1 already keeps ~1.4 cores busy (OpenCV and pycolmap",
        "threads); the workers of --jobs 2 run single-threaded. The speed-up is bounded by the cores the other",
        "jobs on the machine leave free: 2x needs both cores idle and many bags.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.write is not None:
        write_section(a.write, 'Bags and batch', 'bench_batch.py', text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
