"""Bag reading and batch throughput: bags/s and images decoded/s against a plain rosbags read loop,
and the `--jobs 2` speed-up of `ibvsplan batch` (estimate + plan + write per bag).

Run:  python benchmarks/bench_batch.py [--bags 8] [--write docs/benchmarks.md]

* read: `ibvsplan.io.bags.read_image_pair` (first and last frame, gray uint8, CameraInfo) on the
  same bags as a plain loop (AnyReader, iterate the image topic, deserialize every message,
  keep the first and the last, convert those two to gray).  Both decode 2 images per bag.
* long bag: the same on one 100-frame 640x480 mono8 bag (the last frame forces a pass over it).
* batch: `ibvsplan.batch.run_batch` over N small 320x240 bags (4 frames, ROS1/sqlite3/mcap in turn)
  with --jobs 1 and --jobs 2; `--force` so nothing is skipped.  Wall time, process start-up included.

The machine is shared (2 cores, other jobs running): the best of a few repetitions is reported.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

T0 = 1_700_000_000 * 10**9
DT = 10**8


def _best(fn, reps: int) -> tuple[float, float]:
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts), statistics.median(ts)


def make_bags(tmp: Path, n: int) -> list[Path]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "datasets"))
    from make_datasets import render_sequence

    from ibvsplan.io.bag_writer import BagWriter

    imgs, K, _ = render_sequence(4, (320, 240))
    out = []
    for i in range(n):
        kind = ("ros1", "sqlite3", "mcap")[i % 3]
        p = tmp / (f"b{i:02d}.bag" if kind == "ros1" else f"b{i:02d}_{kind}")
        with BagWriter(p, kind) as w:
            for j, g in enumerate(imgs):
                w.image("/camera/image_raw", T0 + j * DT, g, "mono8")
                w.camera_info("/camera/camera_info", T0 + j * DT, K, (320, 240))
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


def run_batch_once(paths, out: Path, jobs: int) -> None:
    from ibvsplan.batch import run_batch

    res = run_batch([str(p) for p in paths], out, jobs=jobs, force=True)
    bad = [r for r in res.rows if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"batch failed: {bad[:2]}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bags", type=int, default=8, help="number of small bags for the batch runs [8]")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--write", type=Path, default=None, help="update the 'Bags and batch' section of this markdown file")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_batch_"))
    try:
        bags = make_bags(tmp, a.bags)
        long_bag = make_long_bag(tmp)
        ours(bags[:1]), plain_loop(bags[:1])  # warm-up (imports, type compilation)
        rows = []
        for label, paths in ((f"{a.bags} small bags (4 frames 320x240)", bags), ("1 long bag (100 frames 640x480)", [long_bag] * 3)):
            tp, _ = _best(lambda: plain_loop(paths), a.reps)
            to, _ = _best(lambda: ours(paths), a.reps)
            n = len(paths)
            rows.append((label, n / tp, 2 * n / tp, n / to, 2 * n / to, tp / to))
        t1, _ = _best(lambda: run_batch_once(bags, tmp / "out1", 1), max(1, a.reps - 1))
        t2, _ = _best(lambda: run_batch_once(bags, tmp / "out2", 2), max(1, a.reps - 1))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    lines = [
        f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}; best of {a.reps}.",
        "",
        "| reading (first + last frame per bag) | plain rosbags loop bags/s | images/s | read_image_pair bags/s | images/s | ratio ours/plain |",
        "|---|---|---|---|---|---|",
    ]
    for label, pb, pi, ob, oi, ratio in rows:
        lines.append(f"| {label} | {pb:.1f} | {pi:.1f} | {ob:.1f} | {oi:.1f} | {ratio:.2f} |")
    lines += [
        "",
        "| batch (estimate + plan + write, per bag) | wall s | bags/s | speed-up |",
        "|---|---|---|---|",
        f"| {a.bags} bags, --jobs 1 | {t1:.2f} | {a.bags / t1:.2f} | 1.00 |",
        f"| {a.bags} bags, --jobs 2 | {t2:.2f} | {a.bags / t2:.2f} | {t1 / t2:.2f} |",
        "",
        "read_image_pair does more than the plain loop (topic detection, CameraInfo -> CameraModel,",
        "any encoding -> gray) yet keeps only the selected messages' bytes; the per-bag cost in a batch is",
        "dominated by feature extraction and estimation, not by reading.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.write is not None:
        section = "## Bags and batch\n\n`python benchmarks/bench_batch.py --write docs/benchmarks.md`\n\n" + text
        old = a.write.read_text() if a.write.exists() else "# Benchmarks\n"
        pat = re.compile(r"^## Bags and batch\n.*?(?=^## |\Z)", re.S | re.M)
        new = pat.sub(lambda _m: section + "\n", old) if pat.search(old) else old.rstrip("\n") + "\n\n" + section
        a.write.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
