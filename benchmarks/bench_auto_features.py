"""Cost of ``--features auto`` (issue 16): the target search before SIFT, on 640x480 pairs.

Budget: on a pair WITHOUT a target, auto adds at most 0.15 s to SIFT's correspondence time.  Measured in-process
(stage 1 only: ``estimation.correspondences.find_correspondences``, images in memory), interleaved runs of
``sift`` and ``auto`` on the same pair; the added cost is the difference of the medians (the machine is shared:
medians of ``--repeat`` runs, and the best runs beside them).  The search's own steps are timed apart (one
marker pass, the chessboard square count).  Pairs with a target show what auto costs when it finds one, against
naming the target.

Run:  python benchmarks/bench_auto_features.py [--write docs/benchmarks.md] [--repeat 15]
The "--features auto" section of the markdown file is replaced (other sections are kept).  Pairs without a
target: the rendered two-plane scene (``render_pair``) and, with ``../shared/data``, the graffiti and box scenes
cropped to 640x480; with a target: the ViSP eye-in-hand chessboard and eye-to-hand AprilTag pairs.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import write_section  # noqa: E402

BUDGET_S = 0.15
REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("IBVSPLAN_SHARED_DATA", REPO.parent / "shared" / "data"))


def _crop(img: np.ndarray, w: int = 640, h: int = 480) -> np.ndarray:
    import cv2

    if img.shape[1] < w or img.shape[0] < h:
        s = max(w / img.shape[1], h / img.shape[0])
        img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
    y0, x0 = (img.shape[0] - h) // 2, (img.shape[1] - w) // 2
    return np.ascontiguousarray(img[y0:y0 + h, x0:x0 + w])


def pairs() -> tuple[list, list]:
    """([(name, img0, img1)] without a target, [(name, img0, img1, explicit spelling)] with one)."""
    from ibvsplan.io.images import read_gray
    from ibvsplan.synthetic_images import render_pair

    p = render_pair("two_plane", "general", size=(640, 480))
    none = [("rendered two_plane/general", p.img0, p.img1)]
    with_t = []
    if (DATA / "opencv_graf").is_dir():
        none.append(("opencv_graf graf1/graf3 (cropped)", _crop(read_gray(DATA / "opencv_graf/graf1.png")),
                     _crop(read_gray(DATA / "opencv_graf/graf3.png"))))
    if (DATA / "opencv_box").is_dir():
        box = _crop(read_gray(DATA / "opencv_box/box_in_scene.png"))
        none.append(("opencv_box scene (resized), shifted 7 px", box, np.roll(box, 7, axis=1)))
    d = DATA / "visp_franka_eye_in_hand"
    if d.is_dir():
        with_t.append(("ViSP eye-in-hand 1/5 (chessboard 9x6)", read_gray(d / "franka_image-1.png"),
                       read_gray(d / "franka_image-5.png"), "chessboard:9x6"))
    d = DATA / "visp_franka_eye_to_hand"
    if d.is_dir():
        with_t.append(("ViSP eye-to-hand 3/5 (AprilTag 36h11)", read_gray(d / "franka_image-3.png"),
                       read_gray(d / "franka_image-5.png"), "apriltag:36h11"))
    return none, with_t


def _time(fn, repeat: int) -> list[float]:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return ts


def main() -> None:
    import cv2

    from ibvsplan.estimation.chessboard_size import chessboard_size
    from ibvsplan.estimation.correspondences import find_correspondences
    from ibvsplan.estimation.target_search import detect_all_markers

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", type=Path, default=None, help="update the '--features auto' section of this markdown file")
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    none, with_t = pairs()
    out_lines: list[str] = []
    out = out_lines.append
    out(f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}, "
        f"OpenCV {cv2.__version__}; {time.strftime('%Y-%m-%d')}.  Stage 1 only (correspondences, images in memory), "
        f"{args.repeat} interleaved runs each; seconds.")
    out("")
    out(f"### Pairs without a target (budget: auto adds at most {BUDGET_S:g} s to SIFT)")
    out("")
    out("| pair | sift median | auto median | added (median) | added (best) | marker pass | square count | search (sum) | auto found | within budget |")
    out("|---|---:|---:|---:|---:|---:|---:|---:|---|---|")
    for name, a, b in none:
        find_correspondences(a, b, "auto")  # warm-up: imports, OpenCV's first calls
        ts, ta = [], []
        for _ in range(args.repeat):
            ts += _time(lambda: find_correspondences(a, b, "sift"), 1)
            ta += _time(lambda: find_correspondences(a, b, "auto"), 1)
        tm = _time(lambda: detect_all_markers(a), args.repeat)
        tc = _time(lambda: chessboard_size(a), args.repeat)
        found = find_correspondences(a, b, "auto").stats.get("auto")
        added = statistics.median(ta) - statistics.median(ts)
        search = statistics.median(tm) + statistics.median(tc)
        ok = max(added, search) <= BUDGET_S
        out(f"| {name} | {statistics.median(ts):.3f} | {statistics.median(ta):.3f} | {added:+.3f} | {min(ta) - min(ts):+.3f} | "
            f"{statistics.median(tm):.3f} | {statistics.median(tc):.3f} | {search:.3f} | {found} | {'yes' if ok else 'NO'} |")
    out("")
    out("The goal image is searched only when the initial one shows a marker or a complete chessboard, so a pair "
        "without a target pays one marker pass and one square count on the initial image (\"search\": what auto adds; "
        "the difference of the two medians also carries the shared machine's load, +-0.05 s between runs).  Within "
        "budget: both the search and the median difference at most the budget.")
    if with_t:
        out("")
        out("### Pairs with a target (auto against naming it)")
        out("")
        out("| pair | named target median | auto median | auto found |")
        out("|---|---:|---:|---|")
        for name, a, b, spec in with_t:
            find_correspondences(a, b, "auto")
            tn = _time(lambda: find_correspondences(a, b, spec), max(3, args.repeat // 3))
            ta = _time(lambda: find_correspondences(a, b, "auto"), max(3, args.repeat // 3))
            found = find_correspondences(a, b, "auto").stats.get("auto")
            out(f"| {name} | {statistics.median(tn):.3f} | {statistics.median(ta):.3f} | {found} |")
        out("")
        out("With a chessboard both run the exact-size detector (sector based, with its accuracy upsampling: most of "
            "the time); auto adds the square count and the marker pass on both views.")
    text = "\n".join(out_lines) + "\n"
    print(text)
    if args.write is not None:
        write_section(args.write, "--features auto", "bench_auto_features.py", text)


if __name__ == "__main__":
    main()
