"""Animations of a plan: the planned image sequence, points moving along their paths, and the camera
frustum moving along its path in the top and side views (``ibvsplan render --animate``).

:func:`animation_frames` draws the frames (BGR uint8, all of one size, even width and height);
:func:`write_animation` writes them as a video (``.mp4``: MPEG-4 part 2, ``.avi``: Motion-JPEG, through
OpenCV's VideoWriter) or as an animated image (``.webp``, ``.png``/``.apng``, ``.gif``: OpenCV's
``imwriteanimation``, OpenCV >= 4.11), atomically.

Timing: a plan timed with ``--duration`` plays in real time by default; an untimed plan plays tau from 0
to 1 in 4 s.  The animation has ``round(seconds * fps) + 1`` moving frames, then the last frame is held
for ``hold_s`` (1 s) so a looping player shows the goal.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Iterator, Sequence

import cv2
import numpy as np

from ..io.images import quiet_stderr  # OpenCV/FFmpeg print to fd 2 directly
from . import figures as fg

__all__ = ["VIDEO_SUFFIXES", "ANIMATED_IMAGE_SUFFIXES", "animation_suffixes", "animation_times",
           "animation_frames", "write_animation", "check_animation_path"]

#: suffix -> fourcc of the VideoWriter
VIDEO_SUFFIXES = {".mp4": "mp4v", ".avi": "MJPG"}
#: suffixes written by cv2.imwriteanimation
ANIMATED_IMAGE_SUFFIXES = (".webp", ".png", ".apng", ".gif")

DEFAULT_SECONDS = 4.0
HOLD_S = 1.0
#: frames of an animated image are all held in memory by the encoder: refuse beyond this (videos stream)
MAX_ANIMATED_IMAGE_BYTES = 1 << 30


def animation_suffixes() -> tuple[str, ...]:
    """The suffixes this OpenCV can write (animated images need cv2.imwriteanimation)."""
    return tuple(VIDEO_SUFFIXES) + (ANIMATED_IMAGE_SUFFIXES if hasattr(cv2, "imwriteanimation") else ())


def check_animation_path(path: str) -> str:
    """The lower-case suffix of ``path``; InputError when it cannot be written (before any work)."""
    from ..errors import InputError

    if str(path) == "-":
        raise InputError("an animation cannot go to stdout", hint="give a file name, e.g. --animate plan.mp4")
    suf = Path(path).suffix.lower()
    ok = animation_suffixes()
    if suf not in ok:
        if suf in ANIMATED_IMAGE_SUFFIXES:
            raise InputError(f"this OpenCV ({cv2.__version__}) cannot write animated {suf} files", where=str(path),
                             hint="use .mp4 or .avi, or OpenCV >= 4.11 for .webp/.png/.gif")
        raise InputError(f"unknown animation format {suf or '(no suffix)'!r}", where=str(path),
                         hint="use one of " + ", ".join(ok))
    parent = Path(path).parent
    if not parent.is_dir():
        raise InputError(f"output directory {str(parent)!r} does not exist", where=str(path), hint="create it first")
    return suf


def animation_times(plan, fps: float, seconds: float | None = None, hold_s: float = HOLD_S) -> np.ndarray:  # noqa: ANN001
    """Fractional sample index into the plan (F,) for every frame: moving frames then the held last frame."""
    timed = plan.t_s is not None and float(plan.t_s[-1]) > 0
    S = float(seconds) if seconds is not None else (float(plan.t_s[-1]) if timed else DEFAULT_SECONDS)
    n = int(round(S * fps)) + 1
    x = np.linspace(0.0, 1.0, n)
    idx = np.arange(plan.T, dtype=float)
    if timed:
        f = np.interp(x * float(plan.t_s[-1]), np.asarray(plan.t_s, float), idx)
    else:
        f = np.interp(x, np.asarray(plan.tau, float), idx)
    return np.concatenate([f, np.full(int(round(hold_s * fps)), f[-1])])


def _at(a: np.ndarray, f: float) -> np.ndarray:
    """Linear interpolation of ``a`` (T, ...) at fractional index ``f``."""
    i0 = int(np.floor(f))
    i1 = min(i0 + 1, a.shape[0] - 1)
    w = f - i0
    return a[i0] * (1 - w) + a[i1] * w


def _even(img: np.ndarray, mult: int = 8) -> np.ndarray:
    """Pad (white) to a multiple of ``mult`` px: video codecs want even sizes, some multiples of 8."""
    H, W = img.shape[:2]
    ph, pw = (-H) % mult, (-W) % mult
    if not (ph or pw):
        return img
    out = np.full((H + ph, W + pw, 3), 255, np.uint8)
    out[:H, :W] = img
    return out


def animation_frames(
    plan,  # noqa: ANN001 - ibvsplan.types.Plan
    *,
    K: np.ndarray | None = None,
    X_obj_0: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    units: str = "zeta",
    fps: float = 25.0,
    seconds: float | None = None,
    hold_s: float = HOLD_S,
) -> Iterator[np.ndarray]:
    """Frames of the plan: left, the image with the planned paths (faint), the part travelled so far and the
    points now (their colour and id, as in the still picture); right (with ``K``), the camera centre path
    in top and side views with the camera frustum now.  Header: tau (and t when timed)."""
    p = np.asarray(plan.p_px, float)
    m = p.shape[1]
    ids = [str(s) for s in getattr(plan, "ids", range(m))]
    name = str(getattr(plan, "algorithm", "plan"))
    panel = fg.ImagePanel(plan.image_size, p_all=p, scale=fg.auto_scale(plan.image_size),
                          title=f"planned image sequence: {name}", subtitle=" ")
    base = panel.canvas()
    panel.draw_frame(base, fov_full=fg._fov_full(plan), fov=plan.fov)
    q = panel.to_canvas(p)
    for i in range(m):  # the whole plan, faint: where each point is going
        fg._polyline(base, q[:, i], fg._lighten(fg.point_colour(i), 0.65), 1)
        fg._cross(base, q[-1, i], fg._lighten(fg.point_colour(i), 0.45), 4.0, 1, halo=False)
    # id label offsets: placed once at the start, then carried along (no flicker)
    probe = base.copy()
    offsets = _label_offsets(panel, probe, q[0], ids)
    cam = None
    if K is not None and getattr(plan, "G_0_from_tau", None) is not None:
        C, R = fg.plan_camera_path(plan, K)
        path = fg.CameraPath(f"camera centre: {name}", C, R, np.asarray(plan.tau),
                             colour=fg.COLOURS.get(name, fg.PATH_BLUE), frame_taus=())
        line = fg.CameraPath("straight line", np.stack([C[0], C[-1]]), colour=fg.COLOURS["a"], dashed=True)
        size = (max(420, int(base.shape[0] * 0.62)), base.shape[0])
        cam = fg.CameraViews([line, path], size=size, X_obj=X_obj_0, K=K, image_size=plan.image_size, units=units,
                             title="camera now", frustum_scale=0.2)
        cbase = np.full((size[1], size[0], 3), 255, np.uint8)
        cam.draw_frame(cbase)
        cam.draw_object(cbase, X_obj_0, edges)
        for k in range(2):
            P = cam.project(k, C)
            fg._polyline(cbase, P, fg._lighten(path.colour, 0.6), 1)
            fg._polyline(cbase, cam.project(k, line.centre), line.colour, 1, dashed=True)
        # one canvas for both panels: each frame is one copy, the camera drawn at its offset
        x_cam = base.shape[1] + 6
        base = fg.hstack_images([base, cbase])
        cam.offset = np.array([float(x_cam), 0.0])
    base = _even(base)
    timed = plan.t_s is not None and float(plan.t_s[-1]) > 0
    for f in animation_times(plan, fps, seconds, hold_s):
        img = base.copy()
        i0 = int(np.floor(f))
        now = _at(q, f)  # (m, 2) canvas px
        for a, b in edges:
            if a < m and b < m:
                fg._polyline(img, now[[a, b]], fg.MID, 1)
        for i in range(m):
            trail = np.vstack([q[:i0 + 1, i], now[i][None]])
            fg._polyline(img, trail, fg.WHITE, 4)
            fg._polyline(img, trail, fg.point_colour(i), 2, dashed=fg.point_dashed(i), dash=9)
        for i in range(m):  # labels under the discs: a label never hides a point
            if offsets[i] is not None:
                org = now[i] + offsets[i]
                fg._text(img, ids[i], (int(round(org[0])), int(round(org[1]))), fg._text_colour(fg.point_colour(i)),
                         panel.fs * 0.95, bg=True)
        for i in range(m):
            fg._disc(img, now[i], fg.point_colour(i), 5.5)
        tau = float(_at(np.asarray(plan.tau, float), f))
        head = f"tau = {tau:.3f}" + (f"   t = {float(_at(np.asarray(plan.t_s, float), f)):.2f} s" if timed else "")
        fg._text(img, head, (8, 8 + fg._text_size("Ag", panel.fs * 1.2)[1] + 4), fg.BLACK, panel.fs)
        if cam is None:
            yield img
            continue
        cimg = img
        c_now = _at(C, f)
        j = int(round(f))
        for k in range(2):
            P = cam.project(k, np.vstack([C[:i0 + 1], c_now[None]]))
            fg._polyline(cimg, P, fg.WHITE, 4)
            fg._polyline(cimg, P, path.colour, 2)
        cam.draw_frustum(cimg, c_now, R[j], path.colour, 2)
        for k in range(2):
            fg._disc(cimg, cam.project(k, c_now), path.colour, 4.0)
        yield img


def _label_offsets(panel, img: np.ndarray, anchors: np.ndarray, ids: Sequence[str]) -> list:  # noqa: ANN001
    fs = panel.fs * 0.95
    taken = [(a[0] - 6, a[1] - 6, a[0] + 6, a[1] + 6) for a in anchors if np.all(np.isfinite(a))]
    out = []
    H, W = img.shape[:2]
    for a, t in zip(anchors, ids):
        if not np.all(np.isfinite(a)):
            out.append(None)
            continue
        tw, th = fg._text_size(t, fs)
        box = fg._place_box(a, tw + 4, th + 2, np.array([1.0, -1.0]), taken, (0, 0, W, H))
        taken.append(box)
        out.append(np.array([box[0] + 2 - a[0], box[1] + 1 - a[1]]))
    return out


def write_animation(path: "str | os.PathLike[str]", frames: "Sequence[np.ndarray] | Iterator[np.ndarray]",
                    fps: float = 25.0, webp_quality: int = 90) -> int:
    """Write ``frames`` (BGR uint8, one size) to ``path`` by its suffix, atomically; returns the frame count.

    Animated images store equal consecutive frames once, with their total duration.

    Raises InputError for an unusable path or format and when OpenCV fails to write it.
    """
    from ..errors import InputError

    suf = check_animation_path(str(path))
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suf, dir=target.parent)
    os.close(fd)
    n = 0
    try:
        if suf in VIDEO_SUFFIXES:
            writer = None
            with quiet_stderr() as log:
                for fr in frames:
                    if writer is None:
                        h, w = fr.shape[:2]
                        writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*VIDEO_SUFFIXES[suf]), float(fps), (w, h))
                        if not writer.isOpened():
                            break
                    writer.write(np.ascontiguousarray(fr))
                    n += 1
                ok = writer is not None and writer.isOpened()
                if writer is not None:
                    writer.release()
            if not ok or n == 0 or os.path.getsize(tmp) == 0:
                detail = " ".join(log.text.split())[:200]
                raise InputError(f"OpenCV could not write a {suf} video" + (f" ({detail})" if detail else ""),
                                 where=str(path), hint="try another format: " + ", ".join(animation_suffixes()))
        else:
            # equal consecutive frames (the hold) become one frame shown longer, as the encoders would do
            fr_list: list[np.ndarray] = []
            durations: list[int] = []
            ms = 1000.0 / fps
            held = 0
            for f in frames:
                n += 1
                if fr_list and np.array_equal(f, fr_list[-1]):
                    durations[-1] += 1
                else:
                    fr_list.append(np.ascontiguousarray(f))
                    durations.append(1)
                    held += f.nbytes
                    if held > MAX_ANIMATED_IMAGE_BYTES:  # the encoder needs every frame in memory at once
                        raise InputError(f"too many frames for an animated {suf} ({n} so far)", where=str(path),
                                         hint="use .mp4 or .avi for long animations, or lower --fps / --seconds")
            anim = cv2.Animation()
            anim.frames = fr_list
            anim.durations = [int(round(k * ms)) for k in durations]
            anim.loop_count = 0
            with quiet_stderr() as log:
                ok = bool(cv2.imwriteanimation(tmp, anim, [cv2.IMWRITE_WEBP_QUALITY, int(webp_quality)] if suf == ".webp" else []))
            if not ok:
                detail = " ".join(log.text.split())[:200]
                raise InputError(f"OpenCV could not write an animated {suf}" + (f" ({detail})" if detail else ""),
                                 where=str(path), hint="try .mp4 or .avi")
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
        tmp = None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return n
