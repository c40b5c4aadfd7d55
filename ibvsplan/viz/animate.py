"""Animations of a plan: the planned image sequence, points moving along their paths, and the camera
frustum moving along its path in the top and side views (``ibvsplan render --animate``).

:func:`prepare_animation` lays the animation out (frame size, frame times) and draws its frames (BGR
uint8, all of one size, a multiple of 8 px wide and high) with a legend, the 100 px and camera scale bars
and, when given, the goal image faded under the paths, as the still picture has them;
:func:`write_animation_file` writes them by suffix, atomically and checked (a full disk or ``ulimit -f``
is an InputError, never a cut-short file):

* ``.mp4``: H.264 through PyAV (the optional extra ``video``: ``pip install 'ibvsplan[video]'``) when its
  FFmpeg has libx264, else MPEG-4 part 2 through OpenCV's VideoWriter (which browsers do not play);
* ``.avi``: Motion-JPEG through OpenCV's VideoWriter;
* ``.webp``, ``.png``/``.apng``, ``.gif``: animated images encoded by OpenCV (>= 4.11) in memory, then
  written with checked writes.

A written video is decoded again before it replaces its target: every frame must read back.

Timing: a plan timed with ``--duration`` plays in real time by default; an untimed plan plays tau from 0
to 1 in 4 s.  The animation has ``round(seconds * fps) + 1`` moving frames, then the last frame is held
for ``hold_s`` (1 s) so a looping player shows the goal.  :func:`check_frame_budget` bounds the frame
count before any frame is drawn (:data:`MAX_FRAMES`; animated images: :data:`MAX_ANIMATED_IMAGE_BYTES`).
"""

from __future__ import annotations

import functools
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import cv2
import numpy as np

from ..io.images import quiet_stderr  # OpenCV/FFmpeg print to fd 2 directly
from . import figures as fg

__all__ = ["VIDEO_SUFFIXES", "ANIMATED_IMAGE_SUFFIXES", "MAX_FRAMES", "MAX_ANIMATED_IMAGE_BYTES", "Animation",
           "WrittenAnimation", "animation_suffixes", "animation_times", "prepare_animation", "animation_frames",
           "check_frame_budget", "write_animation", "write_animation_file", "check_animation_path", "h264_available",
           "video_codec"]

#: suffix -> fourcc of OpenCV's VideoWriter (.mp4: only without PyAV's H.264)
VIDEO_SUFFIXES = {".mp4": "mp4v", ".avi": "MJPG"}
#: suffixes written by OpenCV's animation encoders
ANIMATED_IMAGE_SUFFIXES = (".webp", ".png", ".apng", ".gif")

DEFAULT_SECONDS = 4.0
HOLD_S = 1.0
#: frames of one animation (moving + held): 20 min at 25 fps, 4 min at 120 fps; drawing runs at ~100 frames/s
MAX_FRAMES = 30_000
#: frames of an animated image are all held in memory by the encoder: refuse beyond this (videos stream)
MAX_ANIMATED_IMAGE_BYTES = 1 << 30
#: H.264 settings: x264's fast preset tuned for flat graphics; a fixed thread count keeps the bytes the same
#: on every machine (x264 is deterministic for a given thread count)
H264_OPTIONS = {"crf": "20", "preset": "veryfast", "tune": "animation"}
H264_THREADS = 2


def animation_suffixes() -> tuple[str, ...]:
    """The suffixes this OpenCV can write (animated images need cv2.imwriteanimation)."""
    return tuple(VIDEO_SUFFIXES) + (ANIMATED_IMAGE_SUFFIXES if hasattr(cv2, "imwriteanimation") else ())


@functools.lru_cache(maxsize=1)
def h264_available() -> bool:
    """True when PyAV is installed and its FFmpeg has the libx264 encoder (the wheels on PyPI ship it)."""
    try:
        import av

        av.codec.Codec("libx264", "w")
    except Exception:  # noqa: BLE001 - not installed, or an FFmpeg built without libx264
        return False
    return True


def video_codec(suffix: str) -> str:
    """The codec :func:`write_animation_file` uses for ``suffix`` on this installation."""
    suffix = suffix.lower()
    if suffix == ".mp4":
        return "H.264" if h264_available() else "MPEG-4 part 2"
    return {".avi": "Motion-JPEG", ".gif": "GIF", ".webp": "WebP"}.get(suffix, "APNG")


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
    if Path(path).is_dir():
        raise InputError("output path is a directory", where=str(path), hint="give a file name")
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


def frame_count(plan, fps: float, seconds: float | None = None, hold_s: float = HOLD_S) -> int:  # noqa: ANN001
    """len(animation_times(...)) without building the array (a bound is checked before the work)."""
    timed = plan.t_s is not None and float(plan.t_s[-1]) > 0
    S = float(seconds) if seconds is not None else (float(plan.t_s[-1]) if timed else DEFAULT_SECONDS)
    return int(round(S * fps)) + 1 + int(round(hold_s * fps))


def check_frame_budget(n_frames: int, frame_shape: "tuple[int, ...] | None", suffix: str, fps: float,
                       where: str = "") -> None:
    """UsageError (exit 2) when an animation of ``n_frames`` is too long to draw (:data:`MAX_FRAMES`) or, for
    an animated image, its frames of ``frame_shape`` (H, W, 3) would not fit the encoder's memory."""
    from ..errors import UsageError

    minutes = n_frames / fps / 60.0
    if n_frames > MAX_FRAMES:
        raise UsageError(f"the animation would have {n_frames:,} frames ({minutes:,.1f} min at {fps:g} fps); "
                         f"the limit is {MAX_FRAMES:,} frames", where=where, hint="lower --seconds or --fps")
    if suffix in ANIMATED_IMAGE_SUFFIXES and frame_shape is not None:
        need = n_frames * int(np.prod(frame_shape[:3]))
        if need > MAX_ANIMATED_IMAGE_BYTES:
            h, w = frame_shape[:2]
            raise UsageError(f"an animated {suffix} of {n_frames:,} frames of {w}x{h} needs {need / 2**30:.1f} GiB of "
                             f"memory (its encoder holds every frame; the limit is {MAX_ANIMATED_IMAGE_BYTES / 2**30:g} GiB)",
                             where=where, hint="use .mp4 or .avi for long animations, or lower --fps / --seconds")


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


class Animation:
    """A laid-out animation of a plan: its frame times (:attr:`times`) and frame size (:attr:`shape`) are known
    before any frame is drawn; :meth:`frames` draws them.

    Left, the image with the planned paths (faint), the part travelled so far and the points now (their
    colour and id, as in the still picture), the goal crosses on top; the goal image faded underneath when
    ``background`` is given.  Middle (with ``K`` and a plan with G(tau)), the camera centre path in top and
    side views with the camera frustum now.  Right, the legend: what each mark means, the FOV rectangles,
    the 100 px scale bar, the points' colours and the camera views' scale bar.  Header: tau (and t when timed).
    """

    def __init__(self, plan, *, K: np.ndarray | None = None, X_obj_0: np.ndarray | None = None,  # noqa: ANN001
                 edges: Sequence[tuple[int, int]] = (), units: str = "zeta", background: np.ndarray | None = None,
                 fps: float = 25.0, seconds: float | None = None, hold_s: float = HOLD_S) -> None:
        self.plan = plan
        self.times = animation_times(plan, fps, seconds, hold_s)
        p = np.asarray(plan.p_px, float)
        self.m = p.shape[1]
        self.ids = [str(s) for s in getattr(plan, "ids", range(self.m))]
        self.name = str(getattr(plan, "algorithm", "plan"))
        self.edges = tuple(edges)
        self.panel = fg.ImagePanel(plan.image_size, p_all=p, scale=fg.auto_scale(plan.image_size),
                                   title=f"planned image sequence: {self.name}", subtitle=" ")
        image = self.panel.canvas()
        self.panel.draw_frame(image, fov_full=fg._fov_full(plan), fov=plan.fov, background=background)
        self.q = self.panel.to_canvas(p)
        for i in range(self.m):  # the whole plan, faint: where each point is going
            fg._polyline(image, self.q[:, i], fg._lighten(fg.point_colour(i), 0.65), 1)
        # id label offsets: placed once at the start, then carried along (no flicker)
        self.offsets = _label_offsets(self.panel, image, self.q[0], self.ids)
        self.cam = None
        panels = [image]
        if K is not None and getattr(plan, "G_0_from_tau", None) is not None:
            panels.append(self._camera_panel(K, X_obj_0, units, image.shape[0]))
            self.cam.offset = np.array([float(image.shape[1] + 6), 0.0])  # hstack_images' gap
        legend = fg._legend_panel(self._legend_items(), max(im.shape[0] for im in panels), self.panel.fs, top=12)
        self.base = _even(fg.hstack_images(panels + [legend]))
        self.timed = plan.t_s is not None and float(plan.t_s[-1]) > 0

    @property
    def shape(self) -> tuple[int, int, int]:
        """(H, W, 3) of every frame."""
        return tuple(self.base.shape)  # type: ignore[return-value]

    def __len__(self) -> int:
        return len(self.times)

    def _camera_panel(self, K: np.ndarray, X_obj_0: np.ndarray | None, units: str, height: int) -> np.ndarray:
        plan = self.plan
        self.C, self.R = fg.plan_camera_path(plan, K)
        self.path = fg.CameraPath(f"camera centre: {self.name}", self.C, self.R, np.asarray(plan.tau),
                                  colour=fg.COLOURS.get(self.name, fg.PATH_BLUE), frame_taus=())
        line = fg.CameraPath("straight line", np.stack([self.C[0], self.C[-1]]), colour=fg.COLOURS["a"], dashed=True)
        size = (max(420, int(height * 0.62)), height)
        self.cam = fg.CameraViews([line, self.path], size=size, X_obj=X_obj_0, K=K, image_size=plan.image_size,
                                  units=units, title="camera now", frustum_scale=0.2)
        cimg = np.full((size[1], size[0], 3), 255, np.uint8)
        self.cam.draw_frame(cimg)
        self.cam.draw_object(cimg, X_obj_0, self.edges)
        for k in range(2):
            fg._polyline(cimg, self.cam.project(k, self.C), fg._lighten(self.path.colour, 0.6), 1)
            fg._polyline(cimg, self.cam.project(k, line.centre), line.colour, 1, dashed=True)
        return cimg

    def _legend_items(self) -> list:
        """What the frames show (the still picture's legend, for the marks the animation draws)."""
        items = [("head", "image points", None), ("text", "one colour per point, its id beside it", None),
                 ("line", "travelled so far", fg.DARK), ("thin", "the rest of the plan", fg._lighten(fg.DARK, 0.65)),
                 ("disc", "the point now", fg.GREY), ("cross", "goal (tau = 1)", fg.DARK)]
        if self.edges:
            items.append(("thin", "object outline now", fg.MID))
        # the FOV rectangles, the margin band, the 100 px scale bar and the points' colours, as in the still
        still = fg.image_legend_items(fov_full=True, fov=True, edges=False, sim=False, ids=self.ids,
                                      margins=getattr(self.plan, "margins", None), scale=self.panel.scale)
        k = next(j for j, it in enumerate(still) if it[0] == "rect")
        items += still[k:]
        if self.cam is not None:
            bar = [it for it in self.cam.legend_items() if it[0].startswith("bar:")]
            items += [("head", "camera (frame 0 = initial camera)", None), ("line", self.path.name, self.path.colour),
                      ("dash", "straight line", fg.COLOURS["a"]), ("thin", "frustum now (thick edge: image top)",
                                                                    self.path.colour), *bar]
        return items

    def frames(self) -> Iterator[np.ndarray]:
        """Every frame (BGR uint8, :attr:`shape`), in order."""
        for f in self.times:
            yield self.frame(float(f))

    def frame(self, f: float) -> np.ndarray:
        """The frame at fractional sample index ``f`` of the plan."""
        img = self.base.copy()
        q, m = self.q, self.m
        i0 = int(np.floor(f))
        now = _at(q, f)  # (m, 2) canvas px
        for a, b in self.edges:
            if a < m and b < m:
                fg._polyline(img, now[[a, b]], fg.MID, 1)
        for i in range(m):
            trail = np.vstack([q[:i0 + 1, i], now[i][None]])
            fg._polyline(img, trail, fg.WHITE, 4)
            fg._polyline(img, trail, fg.point_colour(i), 2, dashed=fg.point_dashed(i), dash=9)
        for i in range(m):  # labels under the discs: a label never hides a point
            if self.offsets[i] is not None:
                org = now[i] + self.offsets[i]
                fg._text(img, self.ids[i], (int(round(org[0])), int(round(org[1]))),
                         fg._text_colour(fg.point_colour(i)), self.panel.fs * 0.95, bg=True)
        for i in range(m):
            fg._disc(img, now[i], fg.point_colour(i), 5.5)
        for i in range(m):  # goal crosses above the discs: still visible when the points arrive
            fg._cross(img, q[-1, i], fg.point_colour(i), 4.5, 2)
        plan = self.plan
        tau = float(_at(np.asarray(plan.tau, float), f))
        head = f"tau = {tau:.3f}" + (f"   t = {float(_at(np.asarray(plan.t_s, float), f)):.2f} s" if self.timed else "")
        fs = self.panel.fs
        fg._text(img, head, (8, 8 + fg._text_size("Ag", fs * 1.2)[1] + 4), fg.BLACK, fs)
        if self.cam is not None:
            self._draw_camera(img, f, i0)
        return img

    def _draw_camera(self, img: np.ndarray, f: float, i0: int) -> None:
        cam, C = self.cam, self.C
        c_now = _at(C, f)
        for k in range(2):
            P = cam.project(k, np.vstack([C[:i0 + 1], c_now[None]]))
            fg._polyline(img, P, fg.WHITE, 4)
            fg._polyline(img, P, self.path.colour, 2)
        cam.draw_frustum(img, c_now, self.R[int(round(f))], self.path.colour, 2)
        for k in range(2):
            fg._disc(img, cam.project(k, c_now), self.path.colour, 4.0)


def prepare_animation(plan, **kw) -> Animation:  # noqa: ANN001, ANN003 - see Animation
    """:class:`Animation` of ``plan`` (keywords: K, X_obj_0, edges, units, background, fps, seconds, hold_s)."""
    return Animation(plan, **kw)


def animation_frames(plan, **kw) -> Iterator[np.ndarray]:  # noqa: ANN001, ANN003 - see Animation
    """The frames of :class:`Animation` ``(plan, **kw)``, drawn one by one."""
    return Animation(plan, **kw).frames()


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


# --- writing ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WrittenAnimation:
    """What :func:`write_animation_file` wrote: the frame count and the codec (``H.264``, ``MPEG-4 part 2``,
    ``Motion-JPEG``, ``WebP``, ``APNG``, ``GIF``)."""

    frames: int
    codec: str


def write_animation(path: "str | os.PathLike[str]", frames: "Sequence[np.ndarray] | Iterator[np.ndarray]",
                    fps: float = 25.0, webp_quality: int = 90) -> int:
    """:func:`write_animation_file`, returning the frame count only."""
    return write_animation_file(path, frames, fps, webp_quality).frames


def write_animation_file(path: "str | os.PathLike[str]", frames: "Sequence[np.ndarray] | Iterator[np.ndarray]",
                         fps: float = 25.0, webp_quality: int = 90) -> WrittenAnimation:
    """Write ``frames`` (BGR uint8, one size) to ``path`` by its suffix, atomically (module doc).

    Animated images store equal consecutive frames once, with their total duration.  Raises InputError
    (exit 3) for an unusable path or format, when the encoder fails, and when the disk or the file size
    limit cuts the file short (the target is then left as it was).
    """
    suf = check_animation_path(str(path))
    if suf not in VIDEO_SUFFIXES:
        return _write_animated_image(Path(path), suf, frames, fps, webp_quality)
    from ..errors import InputError
    from ..io.atomic import remove_stale_temps, temp_prefix

    target = Path(path)
    remove_stale_temps(target)
    try:  # the container is chosen by the suffix: the temporary keeps it (.NAME.PID.XXXXXXXX.tmp.mp4)
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(target), suffix=".tmp" + suf, dir=target.parent)
    except OSError as exc:
        raise InputError(f"cannot write output ({exc.strerror or exc})", where=str(path),
                         hint="check the directory exists and is writable") from None
    os.close(fd)
    try:
        if suf == ".mp4" and h264_available():
            n, codec = _write_h264(tmp, frames, fps, str(path)), "H.264"
        else:
            n, codec = _write_cv_video(tmp, suf, frames, fps, str(path)), {".mp4": "MPEG-4 part 2"}.get(suf, "Motion-JPEG")
        _check_video(tmp, n, suf, str(path))
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
        tmp = None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return WrittenAnimation(n, codec)


def _write_error(exc: OSError, suf: str, where: str):  # noqa: ANN202
    from ..errors import InputError

    return InputError(f"cannot write the {suf} video ({exc.strerror or exc})", where=where,
                      hint="check free space and the file size limit (ulimit -f)")


def _write_h264(tmp: str, frames, fps: float, where: str) -> int:  # noqa: ANN001
    """H.264 (yuv420p) in MP4 through PyAV; its errors (ENOSPC, EFBIG) raise at the write that failed."""
    from fractions import Fraction

    import av

    from ..errors import InputError

    n = 0
    try:
        with quiet_stderr(), av.open(tmp, "w", format="mp4", options={"movflags": "+faststart"}) as box:
            stream = None
            for fr in frames:
                if stream is None:
                    stream = box.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
                    stream.width, stream.height = int(fr.shape[1]), int(fr.shape[0])
                    stream.pix_fmt = "yuv420p"
                    stream.codec_context.options = dict(H264_OPTIONS)
                    stream.codec_context.thread_count = H264_THREADS
                box.mux(stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(fr), format="bgr24")))
                n += 1
            if stream is not None:
                box.mux(stream.encode())  # flush the encoder's delayed frames
    except OSError as exc:  # av.error.OSError (disk full, file too large) is an OSError
        raise _write_error(exc, ".mp4", where) from None
    except av.error.FFmpegError as exc:
        raise InputError(f"FFmpeg could not write the H.264 video ({exc})", where=where,
                         hint="try another format: " + ", ".join(animation_suffixes())) from None
    return n


def _write_cv_video(tmp: str, suf: str, frames, fps: float, where: str) -> int:  # noqa: ANN001
    """OpenCV's VideoWriter (no error reporting of its own: :func:`_check_video` reads the file back)."""
    from ..errors import InputError

    writer = None
    n = 0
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
                         where=where, hint="try another format: " + ", ".join(animation_suffixes()))
    return n


def _check_video(tmp: str, n: int, suf: str, where: str) -> None:
    """Every one of the ``n`` frames must decode from the written file: a full disk or ``ulimit -f`` cuts a
    video short without an error from OpenCV's writer (and FFmpeg only warns)."""
    from ..errors import InputError

    got = 0
    with quiet_stderr():
        cap = cv2.VideoCapture(tmp)
        try:
            while got <= n and cap.isOpened() and cap.grab():
                got += 1
        finally:
            cap.release()
    if got != n:
        raise InputError(f"the {suf} video was cut short ({got} of {n} frames decode)", where=where,
                         hint="check free space and the file size limit (ulimit -f)")


def _collect(frames, suf: str, fps: float, where: str) -> tuple[list[np.ndarray], list[int], int]:  # noqa: ANN001
    """Distinct consecutive frames and their durations (ms); equal consecutive frames (the hold) become one
    frame shown longer, as the encoders would do."""
    from ..errors import InputError

    fr_list: list[np.ndarray] = []
    counts: list[int] = []
    held = n = 0
    for f in frames:
        n += 1
        if fr_list and np.array_equal(f, fr_list[-1]):
            counts[-1] += 1
            continue
        fr_list.append(np.ascontiguousarray(f))
        counts.append(1)
        held += f.nbytes
        if held > MAX_ANIMATED_IMAGE_BYTES:  # the encoder needs every frame in memory at once
            raise InputError(f"too many frames for an animated {suf} ({n} so far)", where=where,
                             hint="use .mp4 or .avi for long animations, or lower --fps / --seconds")
    ms = 1000.0 / fps
    return fr_list, [int(round(k * ms)) for k in counts], n


def _write_animated_image(target: Path, suf: str, frames, fps: float, webp_quality: int) -> WrittenAnimation:  # noqa: ANN001
    """Encode in memory (cv2.imencodeanimation) and write with checked writes (io.atomic); with an OpenCV
    that only writes files (4.11), write a temporary and read its frame count back."""
    from ..errors import InputError
    from ..io.atomic import write_bytes_atomic

    fr_list, durations, n = _collect(frames, suf, fps, str(target))
    anim = cv2.Animation()
    anim.frames = fr_list
    anim.durations = durations
    anim.loop_count = 0
    params = [cv2.IMWRITE_WEBP_QUALITY, int(webp_quality)] if suf == ".webp" else []
    with quiet_stderr() as log:
        if hasattr(cv2, "imencodeanimation"):
            ok, buf = cv2.imencodeanimation(suf, anim, params)
            data = bytes(buf) if ok else None
        else:  # pragma: no cover - OpenCV 4.11
            data = _encode_through_a_file(target, suf, anim, params)
    if not data:
        detail = " ".join(log.text.split())[:200]
        raise InputError(f"OpenCV could not write an animated {suf}" + (f" ({detail})" if detail else ""),
                         where=str(target), hint="try .mp4 or .avi")
    write_bytes_atomic(target, data)
    return WrittenAnimation(n, video_codec(suf))


def _encode_through_a_file(target: Path, suf: str, anim, params: list) -> "bytes | None":  # noqa: ANN001 # pragma: no cover
    """OpenCV 4.11 has cv2.imwriteanimation only: encode into a temporary file beside the target and read it
    (None unless every frame reads back: the GIF encoder reports no failed write)."""
    from ..io.atomic import temp_prefix

    fd, tmp = tempfile.mkstemp(prefix=temp_prefix(target), suffix=".tmp" + suf, dir=target.parent)
    os.close(fd)
    try:
        if not cv2.imwriteanimation(tmp, anim, params):
            return None
        ok, back = cv2.imreadanimation(tmp)
        return Path(tmp).read_bytes() if ok and len(back.frames) == len(anim.frames) else None
    finally:
        os.unlink(tmp)
