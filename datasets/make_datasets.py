#!/usr/bin/env python3
"""Make the project's own small sample bags (and one image pair) from synthetic textured views.

    python datasets/make_datasets.py [--out datasets] [--frames 4] [--size 320x240] [--force]

Deterministic: the same arguments give the same pixels, timestamps and calibration.
The scene is ``ibvsplan.synthetic_images`` "two_plane" (a textured plate, a block
8 cm in front of it, a backdrop) seen along the "general" motion (a few degrees of
rotation about every axis plus ~20 cm of translation), with the camera moving linearly
from the initial to the goal pose over ``--frames`` frames at 10 Hz.

Written (names are what `ibvsplan batch` and datasets/Makefile.example use):

====================================  =========================================================
``bags/synth_ros1.bag``               ROS1: /camera/image_raw (Image mono8),
                                      /camera/image_raw/compressed (PNG), /camera/camera_info
``bags/synth_sqlite3/``               ROS2 sqlite3: /camera/image_raw (Image rgb8, padded rows),
                                      /camera/image_raw/compressed (JPEG, format
                                      "rgb8; jpeg compressed bgr8"), /camera/camera_info
``bags/synth_mcap/``                  ROS2 mcap: /camera/image_raw (Image bayer_rggb8) and an
                                      *uncalibrated* CameraInfo (K = 0): the estimation
                                      self-calibrates
``pairs/synth_initial.png``, ``_goal.png``  the first and last frame as PNG files
``camera_info.yaml``                  the camera's calibration as a ROS camera_info YAML
                                      (for ``--camera``; no distortion)
``pairs/probe_initial.png``,         the translation-probe triplet (issue 9), at twice ``--size``: "poster_box" (a
``_probe.png``, ``_goal.png``        poster with a small box: self-calibration fails), "general" motion,
                                      the probe = the initial camera translated by (4, -2, 1) cm
``bags/synth_probe_ros1.bag``         ROS1: /camera/image_raw (mono8) + /camera/camera_info of the same
                                      scene: frame 0 initial, frame 1 the probe (``--probe-index 1``),
                                      frames 2.. the camera moving to the goal (last frame)
``calib/view_00.png`` .. ``_09.png``  10 views (640x480) of a 9x6 chessboard tilted 15-40 deg, lens with
                                      radial distortion: for ``ibvsplan calibrate datasets/calib``
``pairs/board_initial.png``,          a fixed camera (the same lens) and the chessboard turned 25 deg before
``_goal.png``                         a textured backdrop: ``--features auto`` (the default) finds the board
``truth.yaml``                        K, the image size, the frame poses cMo (object -> camera); under
                                      ``probe:`` the probe set's files, probe index, K and poses; under
                                      ``calib:`` the calibration set's K, distortion and the board pair's poses
====================================  =========================================================

They are generated, not committed (``datasets/.gitignore``): binary bags would grow the
git history at every change of the renderer, and generation takes a few seconds.
Bad bags (truncated, empty, wrong topic types, QOI, one frame) are made by the tests in
their tmp_path, not here.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

T0_NS = 1_700_000_000 * 10**9
DT_NS = 10**8  # 10 Hz


def render_sequence(frames: int, size: tuple[int, int]):
    """(list of gray uint8 frames, K, list of cMo) along the 'general' motion of the 'two_plane' scene."""
    from ibvsplan.synthetic import look_at
    from ibvsplan.synthetic_images import MOTIONS, SCENES, render_view

    W, H = size
    f = 1.1 * max(W, H)
    K = np.array([[f, 0, (W - 1) / 2.0 + 3.0], [0, f, (H - 1) / 2.0 - 2.0], [0, 0, 1.0]])
    planes = SCENES["two_plane"]()
    (e0, t0, r0), (e1, t1, r1) = MOTIONS["general"]
    imgs, poses = [], []
    for s in np.linspace(0.0, 1.0, frames):
        eye = (1 - s) * np.asarray(e0) + s * np.asarray(e1)
        tgt = (1 - s) * np.asarray(t0) + s * np.asarray(t1)
        cMo = look_at(eye, tgt, roll_rad=np.radians((1 - s) * r0 + s * r1))
        img, _z = render_view(K, cMo, size, planes, None, tex_n=1024)
        imgs.append(img)
        poses.append(cMo)
    return imgs, K, poses


def bayer_rggb(gray: np.ndarray) -> np.ndarray:
    """A gray scene seen through an RGGB mosaic (all channels equal): the mosaic is the image itself."""
    return np.ascontiguousarray(gray)


def write_all(out: Path, frames: int, size: tuple[int, int], force: bool) -> list[Path]:
    import cv2

    from ibvsplan.io.atomic import write_bytes_atomic, write_text_atomic
    from ibvsplan.io.bag_writer import BagWriter
    from ibvsplan.io.yamlio import dump_yaml

    imgs, K, poses = render_sequence(frames, size)
    W, H = size
    bags = out / "bags"
    pairs = out / "pairs"
    bags.mkdir(parents=True, exist_ok=True)
    pairs.mkdir(parents=True, exist_ok=True)
    written = []

    def fresh(p: Path) -> Path:
        if p.exists():
            if not force:
                raise SystemExit(f"error: {p} exists (use --force to rewrite it)")
            shutil.rmtree(p) if p.is_dir() else p.unlink()
        written.append(p)
        return p

    with BagWriter(fresh(bags / "synth_ros1.bag"), "ros1") as w:
        for i, g in enumerate(imgs):
            t = T0_NS + i * DT_NS
            w.image("/camera/image_raw", t, g, "mono8")
            w.compressed("/camera/image_raw/compressed", t, cv2.imencode(".png", g)[1], "png")
            w.camera_info("/camera/camera_info", t, K, size)
    with BagWriter(fresh(bags / "synth_sqlite3"), "sqlite3") as w:
        for i, g in enumerate(imgs):
            t = T0_NS + i * DT_NS
            rgb = np.dstack([g, g, g])
            w.image("/camera/image_raw", t, rgb, "rgb8", pad=8)
            ok, jpg = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
            w.compressed("/camera/image_raw/compressed", t, jpg, "rgb8; jpeg compressed bgr8")
            w.camera_info("/camera/camera_info", t, K, size)
    with BagWriter(fresh(bags / "synth_mcap"), "mcap") as w:
        for i, g in enumerate(imgs):
            t = T0_NS + i * DT_NS
            w.image("/camera/image_raw", t, bayer_rggb(g), "bayer_rggb8")
            w.camera_info("/camera/camera_info", t, None, size)  # uncalibrated: K = 0
    for name, g in (("synth_initial.png", imgs[0]), ("synth_goal.png", imgs[-1])):
        p = fresh(pairs / name)
        write_bytes_atomic(p, cv2.imencode(".png", g)[1].tobytes())
    cam = {
        "image_width": W,
        "image_height": H,
        "camera_name": "synth",
        "camera_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in K.ravel()]},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0.0] * 5},
    }
    write_text_atomic(fresh(out / "camera_info.yaml"), dump_yaml(cam))
    truth = {
        "note": "synthetic ground truth of datasets/bags/* (frame i at t = 1700000000 + 0.1 i s)",
        "image_size": [W, H],
        "K": K,
        "cMo": [np.round(c, 12) for c in poses],
    }
    truth["probe"] = write_probe_set(out, frames, size, fresh)
    truth["calib"] = write_calibration_set(out, fresh)
    p = fresh(out / "truth.yaml")
    write_text_atomic(p, dump_yaml(truth))
    return written


PROBE_SCENE, PROBE_MOTION, PROBE_T_M = "poster_box", "general", (0.04, -0.02, 0.01)
PROBE_INDEX = 1


def write_probe_set(out: Path, frames: int, size: tuple[int, int], fresh) -> dict:
    """The translation-probe triplet (PNG) and a ROS1 bag with a probe frame; returns its ground truth."""
    import cv2

    from ibvsplan.io.atomic import write_bytes_atomic
    from ibvsplan.io.bag_writer import BagWriter
    from ibvsplan.synthetic import look_at
    from ibvsplan.synthetic_images import MOTIONS, SCENES, probe_pose, render_view

    # twice the --size: the box's relief must show in enough features to fix G (at 320x240 only ~6 tracks do)
    size = (2 * size[0], 2 * size[1])
    W, H = size
    f = 1.1 * max(W, H)
    K = np.array([[f, 0, (W - 1) / 2.0 + 3.0], [0, f, (H - 1) / 2.0 - 2.0], [0, 0, 1.0]])
    planes = SCENES[PROBE_SCENE]()
    (e0, t0, r0), (e1, t1, r1) = MOTIONS[PROBE_MOTION]
    path = []
    for s in np.linspace(0.0, 1.0, frames):
        path.append(look_at((1 - s) * np.asarray(e0) + s * np.asarray(e1), (1 - s) * np.asarray(t0) + s * np.asarray(t1),
                            roll_rad=np.radians((1 - s) * r0 + s * r1)))
    poses = [path[0], probe_pose(path[0], PROBE_T_M)] + path[1:]  # frame 1 = the probe
    imgs = [render_view(K, c, size, planes, None, tex_n=1024)[0] for c in poses]
    for name, g in (("probe_initial.png", imgs[0]), ("probe_probe.png", imgs[PROBE_INDEX]), ("probe_goal.png", imgs[-1])):
        write_bytes_atomic(fresh(out / "pairs" / name), cv2.imencode(".png", g)[1].tobytes())
    with BagWriter(fresh(out / "bags" / "synth_probe_ros1.bag"), "ros1") as w:
        for i, g in enumerate(imgs):
            t = T0_NS + i * DT_NS
            w.image("/camera/image_raw", t, g, "mono8")
            w.camera_info("/camera/camera_info", t, K, size)
    return {
        "note": "translation probe (issue 9): pairs/probe_{initial,probe,goal}.png = frames 0, 1 and the last frame "
                "of bags/synth_probe_ros1.bag; the probe is the initial camera translated by probe_translation_m "
                "(initial frame), without rotation",
        "scene": PROBE_SCENE,
        "image_size": [W, H],
        "bag": "bags/synth_probe_ros1.bag",
        "probe_index": PROBE_INDEX,
        "goal_index": len(imgs) - 1,
        "probe_translation_m": list(PROBE_T_M),
        "K": K,
        "cMo": [np.round(c, 12) for c in poses],
    }


CALIB_VIEWS, CALIB_DIST = 10, (-0.12, 0.05, 0.0, 0.0, 0.0)


def write_calibration_set(out: Path, fresh) -> dict:
    """Views of a chessboard for ``calibrate`` and a fixed-camera board pair (issue 16); returns their truth."""
    import cv2

    from ibvsplan.io.atomic import write_bytes_atomic
    from ibvsplan.synthetic_images import TARGET_MOTIONS, _noisy, _obj_pose, calibration_views, render_target_view

    imgs, K, poses = calibration_views("chessboard_9x6", CALIB_VIEWS, dist=list(CALIB_DIST))
    fresh(out / "calib").mkdir(parents=True)
    for i, g in enumerate(imgs):
        write_bytes_atomic(out / "calib" / f"view_{i:02d}.png", cv2.imencode(".png", g)[1].tobytes())
    rng = np.random.default_rng(7)
    board = [_obj_pose(c, r) for c, r in TARGET_MOTIONS["turn"]]
    for name, T in zip(("board_initial.png", "board_goal.png"), board):
        g = _noisy(render_target_view("chessboard_9x6", T, None, (640, 480), None, list(CALIB_DIST))[0], 1.5, rng)
        write_bytes_atomic(fresh(out / "pairs" / name), cv2.imencode(".png", g)[1].tobytes())
    return {
        "note": "calib/view_*.png: views of a 9x6 chessboard (calibration_views) through K and dist; pairs/board_*.png: "
                "the same camera fixed, the board moved (board_cMo: initial, goal)",
        "image_size": [640, 480],
        "K": K,
        "dist": list(CALIB_DIST),
        "views_cMo": [np.round(c, 12) for c in poses],
        "board_cMo": [np.round(c, 12) for c in board],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent), help="output folder [datasets/]")
    ap.add_argument("--frames", type=int, default=4, help="frames per bag [4]")
    ap.add_argument("--size", default="320x240", help="WxH [320x240]")
    ap.add_argument("--force", action="store_true", help="rewrite existing outputs")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    if a.frames < 2:
        ap.error("--frames must be >= 2")
    for p in write_all(Path(a.out), a.frames, (w, h), a.force):
        print(p, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
