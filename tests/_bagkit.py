"""Helpers for the bag tests: tiny deterministic images and bags (good and bad) in tmp dirs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ibvsplan.io.bag_writer import BagWriter

T0 = 1_700_000_000 * 10**9  # bag time of the first frame (ns)
DT = 10**8  # 10 Hz
K = np.array([[300.0, 0.0, 159.5], [0.0, 300.0, 119.5], [0.0, 0.0, 1.0]])
KINDS = ("ros1", "sqlite3", "mcap")


def bag_path(tmp: Path, name: str, kind: str) -> Path:
    return tmp / (f"{name}.bag" if kind == "ros1" else f"{name}_{kind}")


def color_frames(n: int = 3, size=(64, 48), seed: int = 0) -> list[np.ndarray]:
    """BGR uint8 frames: smooth colour texture (R and B differ a lot, so a channel swap shows), shifted per frame."""
    import cv2

    rng = np.random.default_rng(seed)
    w, h = size
    base = cv2.resize(rng.integers(0, 256, (h // 4 + 2, w // 4 + 2, 3), dtype=np.uint8), (w + 8 * n, h), interpolation=cv2.INTER_LINEAR)
    base[:, :, 0] = base[:, :, 0] // 4  # little blue
    base[:, :, 2] = 128 + base[:, :, 2] // 2  # much red
    return [np.ascontiguousarray(base[:, 3 * i : 3 * i + w]) for i in range(n)]


def gray_frames(n: int = 3, size=(64, 48), seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    w, h = size
    return [rng.integers(0, 256, (h, w), dtype=np.uint8) for _ in range(n)]


def bayer_mosaic(bgr: np.ndarray, pattern: str) -> np.ndarray:
    """Sample a BGR image into a Bayer mosaic with ``pattern`` (e.g. 'rggb' = R at (0,0))."""
    ch = {"r": 2, "g": 1, "b": 0}
    out = np.zeros(bgr.shape[:2], bgr.dtype)
    for k, (dy, dx) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        out[dy::2, dx::2] = bgr[dy::2, dx::2, ch[pattern[k]]]
    return out


def write_image_bag(path: Path, frames, encoding="mono8", *, topic="/cam/image_raw", camera_info=True, kind=None,
                    K_=None, D=None, pad=0, bigendian=False, dt=DT) -> Path:
    """A bag with ``frames`` (already in ``encoding``'s layout) on ``topic`` plus an optional CameraInfo."""
    with BagWriter(path, kind) as w:
        for i, f in enumerate(frames):
            t = T0 + i * dt
            w.image(topic, t, f, encoding, pad=pad, bigendian=bigendian)
            if camera_info:
                h, wd = f.shape[:2]
                ns = topic.rsplit("/", 1)[0]
                w.camera_info(f"{ns}/camera_info", t, K if K_ is None else K_, (wd, h), D)
    return path


def truncate_copy(src: Path, dst: Path, frac: float) -> Path:
    if src.is_dir():
        files = sorted(f for f in src.iterdir() if f.suffix in (".db3", ".mcap"))
        src = files[0]
        dst = dst.with_suffix(src.suffix)
    else:
        dst = dst.with_suffix(src.suffix)
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * frac)])
    return dst


def touch_older(path: Path, seconds: float = 10.0) -> None:
    """Make ``path`` (file or folder contents) look ``seconds`` older."""
    paths = [path] + (list(path.iterdir()) if path.is_dir() else [])
    for p in paths:
        st = p.stat()
        os.utime(p, (st.st_atime - seconds, st.st_mtime - seconds))
