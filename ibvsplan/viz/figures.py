"""Pictures of plans and simulations, drawn with OpenCV (no matplotlib), as BGR arrays or PNG bytes.

* :class:`ImagePanel` / :func:`draw_image_paths` -- the paper's Fig. 6a/7a: every point's image path, one
  colour per point (Paul Tol's colour-blind-safe "muted" cycle), its id at the start, arrows along the
  direction of motion, start discs and goal crosses, the full FOV, the margin band (shaded) and the reduced
  FOV, pixel axes with ticks every 100 px, a legend outside the image (with a 100 px scale bar).  The
  canvas is padded so paths that leave the image stay visible.
* :func:`draw_camera_paths` -- Fig. 6b/7b as two orthographic views with labelled axes in frame 0 (the
  initial camera: x right, y down, z forward): a top view (x, z) and a side view (z, -y), with light
  camera frustums along each path.  Units: cm when the depth scale is known, else units of zeta.
* :func:`plan_figure` (image panel above the two camera views), :func:`comparison_figure` (algorithms in a
  grid, one shared legend), :func:`camera_overlay_figure`, :func:`draw_fig8`, :func:`demo_pictures`.

Everything is deterministic (same input -> same pixels -> same PNG bytes for one OpenCV version).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping, Sequence

import cv2
import numpy as np

from ..core.kinematics import camera_frames

__all__ = [
    "COLOURS",
    "POINT_COLOURS",
    "CameraPath",
    "ImagePanel",
    "CameraViews",
    "point_colour",
    "encode_png",
    "save_png",
    "draw_image_paths",
    "draw_camera_paths",
    "plan_camera_path",
    "plan_figure",
    "comparison_figure",
    "draw_fig8",
    "demo_pictures",
    "camera_overlay_figure",
    "hstack_images",
    "vstack_images",
    "nice_ticks",
]


def _hex(h: str) -> tuple[int, int, int]:
    """'#RRGGBB' -> BGR."""
    return (int(h[5:7], 16), int(h[3:5], 16), int(h[1:3], 16))


# BGR
WHITE = (255, 255, 255)
BLACK = (0, 0, 0)
GREY = (150, 150, 150)
DARK = (60, 60, 60)
MID = (115, 115, 115)
FOV_PINK = (180, 80, 230)
BAND = (200, 170, 245)  # tint of the margin band
SIM_COLOUR = BLACK
START_GREEN = (40, 160, 40)  # kept for callers; markers now take the point's colour
END_RED = (30, 30, 220)
PATH_BLUE = _hex("#0072B2")
SIM_ORANGE = _hex("#E69F00")

#: One colour per point: Paul Tol's "muted" qualitative scheme (colour-blind safe), BGR; cycles beyond 9.
POINT_COLOURS: tuple[tuple[int, int, int], ...] = tuple(
    _hex(h) for h in ("#332288", "#CC6677", "#117733", "#88CCEE", "#882255", "#44AA99", "#999933", "#AA4499", "#DDCC77")
)

#: Camera-path colour per algorithm (Okabe-Ito, BGR); others fall back to DARK.
COLOURS: dict[str, tuple[int, int, int]] = {
    "a": _hex("#8C8C8C"),
    "b": _hex("#CC79A7"),
    "c": _hex("#0072B2"),
    "cmin": _hex("#009E73"),
    "baseline": _hex("#D55E00"),
}

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_FS = 0.5  # base font scale
_SHIFT = 4  # sub-pixel drawing: coordinates in 1/16 px
_S = float(1 << _SHIFT)


def point_colour(i: int) -> tuple[int, int, int]:
    """BGR colour of point ``i`` (the cycle :data:`POINT_COLOURS`)."""
    return POINT_COLOURS[int(i) % len(POINT_COLOURS)]


def point_dashed(i: int) -> bool:
    """Paths of the 2nd, 4th, ... round of the colour cycle are dashed, so a repeated colour still differs."""
    return (int(i) // len(POINT_COLOURS)) % 2 == 1


def _lighten(c, k: float) -> tuple[int, int, int]:
    return tuple(int(round(v + (255 - v) * k)) for v in c)  # type: ignore[return-value]


def _text_colour(c) -> tuple[int, int, int]:
    """A colour readable on white: light colours are darkened."""
    lum = (0.114 * c[0] + 0.587 * c[1] + 0.299 * c[2]) / 255.0
    return tuple(int(v * 0.55) for v in c) if lum > 0.55 else tuple(int(v) for v in c)  # type: ignore[return-value]


def encode_png(img: np.ndarray) -> bytes:
    """PNG bytes of a BGR (or grey) uint8 image."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img), [cv2.IMWRITE_PNG_COMPRESSION, 6])
    if not ok:  # pragma: no cover - cv2 always encodes uint8 images
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def save_png(path: str, img: np.ndarray) -> None:
    """Write ``img`` as PNG atomically (``-`` = stdout)."""
    from ..io.atomic import write_bytes_atomic

    write_bytes_atomic(path, encode_png(img))


# --- drawing primitives ------------------------------------------------------------------------------


def _pt(p: np.ndarray) -> tuple[int, int]:
    return (int(round(float(p[0]) * _S)), int(round(float(p[1]) * _S)))


def _poly_arr(pts: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(pts, float) * _S).astype(np.int32).reshape(-1, 1, 2)


def _finite_runs(pts: np.ndarray) -> list[np.ndarray]:
    ok = np.all(np.isfinite(pts), axis=1)
    if ok.all():
        return [pts] if len(pts) >= 2 else []
    runs, cur = [], []
    for q, k in zip(pts, ok):
        if k:
            cur.append(q)
        elif cur:
            runs.append(np.array(cur))
            cur = []
    if cur:
        runs.append(np.array(cur))
    return [r for r in runs if len(r) >= 2]


def _polyline(img: np.ndarray, pts: np.ndarray, colour, thickness: int = 1, dashed: bool = False,
              dash: float = 6.0) -> None:
    pts = np.asarray(pts, float)
    for run in _finite_runs(pts):
        if not dashed:
            cv2.polylines(img, [_poly_arr(run)], False, colour, thickness, cv2.LINE_AA, _SHIFT)
            continue
        seg = np.linalg.norm(np.diff(run, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        if s[-1] <= 0:
            continue
        n = max(2, int(s[-1] / (dash / 2)) + 1)
        q = np.stack([np.interp(np.linspace(0, s[-1], n), s, run[:, i]) for i in range(2)], axis=1)
        for i in range(0, n - 1, 2):
            cv2.line(img, _pt(q[i]), _pt(q[i + 1]), colour, thickness, cv2.LINE_AA, _SHIFT)


def _cross(img: np.ndarray, p: np.ndarray, colour, r: float = 5.0, thickness: int = 2, halo: bool = True) -> None:
    if not np.all(np.isfinite(p)):
        return
    for d in (np.array([r, r]), np.array([r, -r])):
        if halo:
            cv2.line(img, _pt(p - d), _pt(p + d), WHITE, thickness + 2, cv2.LINE_AA, _SHIFT)
    for d in (np.array([r, r]), np.array([r, -r])):
        cv2.line(img, _pt(p - d), _pt(p + d), colour, thickness, cv2.LINE_AA, _SHIFT)


def _disc(img: np.ndarray, p: np.ndarray, colour, r: float = 5.0, edge=BLACK) -> None:
    if not np.all(np.isfinite(p)):
        return
    cv2.circle(img, _pt(p), int(round(r * _S)), colour, -1, cv2.LINE_AA, _SHIFT)
    if edge is not None:
        cv2.circle(img, _pt(p), int(round(r * _S)), edge, 1, cv2.LINE_AA, _SHIFT)


def _circle(img: np.ndarray, p: np.ndarray, colour, r: float = 5.0, thickness: int = 2) -> None:
    if not np.all(np.isfinite(p)):
        return
    cv2.circle(img, _pt(p), int(round(r * _S)), colour, thickness, cv2.LINE_AA, _SHIFT)


def _arrowhead(img: np.ndarray, tip: np.ndarray, direction: np.ndarray, colour, size: float = 10.0,
               outline=WHITE) -> None:
    d = np.asarray(direction, float)
    n = float(np.hypot(*d))
    if not np.isfinite(n) or n < 1e-9 or not np.all(np.isfinite(tip)):
        return
    d = d / n
    nrm = np.array([-d[1], d[0]])
    tri = np.array([tip, tip - size * d + 0.45 * size * nrm, tip - 0.7 * size * d, tip - size * d - 0.45 * size * nrm])
    if outline is not None:
        cv2.polylines(img, [_poly_arr(tri)], True, outline, 2, cv2.LINE_AA, _SHIFT)
    cv2.fillPoly(img, [_poly_arr(tri)], colour, cv2.LINE_AA, _SHIFT)


def _arrows_along(img: np.ndarray, pts: np.ndarray, colour, every_px: float = 170.0, size: float = 10.0,
                  max_n: int = 4, outline=WHITE) -> None:
    """Arrowheads along a polyline (canvas px), evenly spaced by arc length, pointing along the motion."""
    pts = np.asarray(pts, float)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 2:
        return
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    L = float(s[-1])
    if L < 3 * size:
        return
    n = int(np.clip(round(L / every_px), 1, max_n))
    for k in range(n):
        sk = (k + 0.5) / n * L
        a, b = max(0.0, sk - size), min(L, sk + 2.0)
        pa = np.array([np.interp(a, s, pts[:, 0]), np.interp(a, s, pts[:, 1])])
        pb = np.array([np.interp(b, s, pts[:, 0]), np.interp(b, s, pts[:, 1])])
        tip = np.array([np.interp(min(L, sk + 0.5 * size), s, pts[:, 0]), np.interp(min(L, sk + 0.5 * size), s, pts[:, 1])])
        _arrowhead(img, tip, pb - pa, colour, size, outline)


def _text_size(text: str, fs: float, thickness: int = 1) -> tuple[int, int]:
    (w, h), base = cv2.getTextSize(text, _FONT, fs, thickness)
    return w, h + base


def _text(img: np.ndarray, text: str, org: tuple[int, int], colour=BLACK, fs: float = _FS, thickness: int = 1,
          bg: bool = False, align: str = "left") -> int:
    """One line of text, top-left (or top-centre/right, ``align``) at ``org``; returns the line height."""
    (w, h), base = cv2.getTextSize(text, _FONT, fs, thickness)
    x, y = int(org[0]), int(org[1])
    if align == "center":
        x -= w // 2
    elif align == "right":
        x -= w
    if bg:
        sub = img[max(0, y - 2):max(0, y + h + base + 1), max(0, x - 2):max(0, x + w + 2)]
        sub[...] = (0.2 * sub + 0.8 * 255).astype(np.uint8)
    cv2.putText(img, text, (x, y + h), _FONT, fs, colour, thickness, cv2.LINE_AA)
    return h + base + 4


def _shade_band(img: np.ndarray, outer: tuple[float, float, float, float], inner: tuple[float, float, float, float] | None,
                colour, alpha: float) -> None:
    """Blend ``colour`` into the canvas rectangle ``outer`` (x0, y0, x1, y1) minus ``inner``."""
    H, W = img.shape[:2]
    x0, y0, x1, y1 = (int(round(v)) for v in outer)
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(W, x1 + 1), min(H, y1 + 1)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.ones((y1 - y0, x1 - x0), bool)
    if inner is not None:
        a0, b0, a1, b1 = (int(round(v)) for v in inner)
        mask[max(0, b0 - y0):max(0, b1 - y0 + 1), max(0, a0 - x0):max(0, a1 - x0 + 1)] = False
    sub = img[y0:y1, x0:x1]
    blend = (sub.astype(np.float32) * (1 - alpha) + np.array(colour, np.float32) * alpha).astype(np.uint8)
    sub[mask] = blend[mask]


def _as_bgr(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img


# --- ticks and axes ----------------------------------------------------------------------------------


def _nice_step(span: float, target: int = 5) -> float:
    if not np.isfinite(span) or span <= 0:
        return 1.0
    raw = span / max(1, target)
    e = 10.0 ** np.floor(np.log10(raw))
    for k in (1.0, 2.0, 2.5, 5.0, 10.0):
        if k * e >= raw * (1 - 1e-9):
            return float(k * e)
    return float(10 * e)  # pragma: no cover


def nice_ticks(lo: float, hi: float, target: int = 5, step: float | None = None) -> tuple[np.ndarray, str]:
    """Round tick values (steps 1, 2, 2.5, 5 x 10^k) covering [lo, hi], and a format with just enough decimals."""
    step = _nice_step(hi - lo, target) if step is None else float(step)
    first = np.ceil(lo / step - 1e-9) * step
    n = int(np.floor((hi - first) / step + 1e-9)) + 1
    ticks = first + step * np.arange(max(n, 0))
    ticks = np.where(np.abs(ticks) < step * 1e-9, 0.0, ticks)
    dec = 0
    while dec < 9 and abs(round(step * 10 ** dec) - step * 10 ** dec) > 1e-6 * 10 ** dec:
        dec += 1
    return ticks, "{:." + str(dec) + "f}"


@dataclass(frozen=True)
class _Axes:
    """A plot rectangle on the canvas and the data limits it shows (``y_down``: image convention)."""

    x: float
    y: float
    w: float
    h: float
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    y_down: bool = False

    def px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, float)
        X = self.x + (xy[..., 0] - self.xlim[0]) / (self.xlim[1] - self.xlim[0]) * self.w
        fy = (xy[..., 1] - self.ylim[0]) / (self.ylim[1] - self.ylim[0])
        Y = self.y + (fy if self.y_down else 1 - fy) * self.h
        return np.stack([X, Y], axis=-1)

    def draw(self, img: np.ndarray, xticks, yticks, xfmt: str, yfmt: str, xlabel: str = "", ylabel: str = "",
             fs: float = _FS, grid: bool = False, colour=DARK, tick_scale: float = 1.0) -> None:
        x0, y0, x1, y1 = self.x, self.y, self.x + self.w, self.y + self.h
        if grid:
            for t in xticks:
                q = self.px(np.array([t, self.ylim[0]]))
                cv2.line(img, _pt((q[0], y0)), _pt((q[0], y1)), (232, 232, 232), 1, cv2.LINE_AA, _SHIFT)
            for t in yticks:
                q = self.px(np.array([self.xlim[0], t]))
                cv2.line(img, _pt((x0, q[1])), _pt((x1, q[1])), (232, 232, 232), 1, cv2.LINE_AA, _SHIFT)
        cv2.rectangle(img, _pt((x0, y0)), _pt((x1, y1)), colour, 1, cv2.LINE_AA, _SHIFT)
        tl = 5 * tick_scale
        fst = fs * 0.9
        for t in xticks:
            q = self.px(np.array([t, self.ylim[0]]))
            cv2.line(img, _pt((q[0], y1)), _pt((q[0], y1 + tl)), colour, 1, cv2.LINE_AA, _SHIFT)
            _text(img, xfmt.format(t), (int(round(q[0])), int(round(y1 + tl + 3))), colour, fst, align="center")
        _, th = _text_size("0", fst)
        for t in yticks:
            q = self.px(np.array([self.xlim[0], t]))
            cv2.line(img, _pt((x0 - tl, q[1])), _pt((x0, q[1])), colour, 1, cv2.LINE_AA, _SHIFT)
            _text(img, yfmt.format(t), (int(round(x0 - tl - 4)), int(round(q[1] - th / 2))), colour, fst, align="right")
        if xlabel:
            _text(img, xlabel, (int(round(x1)), int(round(y1 + tl + 6 + th))), colour, fs, align="right")
        if ylabel:
            _text(img, ylabel, (int(round(x0)), int(round(y0 - th - 8))), colour, fs, align="left")


# --- legend --------------------------------------------------------------------------------------------

# legend item: (kind, label, colour); kinds: line, thin, dash, disc, cross, arrow, rect, fovrect, band,
# bar:<px>, text, head, swatch
_LegendItem = tuple


def _legend_size(items: Sequence[_LegendItem], fs: float) -> tuple[int, int]:
    w, h = 0, 0
    cell = _swatch_cell(items, fs)
    for kind, label, _ in items:
        if kind == "swatches":
            w = max(w, cell * len(label))
            h += _text_size("0", fs)[1] + int(7 * fs / _FS)
            continue
        tw, th = _text_size(label, fs * (1.05 if kind == "head" else 1.0))
        sym = 0 if kind in ("text", "head") else (int(kind[4:]) + 8 if kind.startswith("bar:") else int(30 * fs / _FS))
        w = max(w, sym + tw)
        h += th + int(7 * fs / _FS)
    return w + 16, h + 12


def _draw_legend(img: np.ndarray, items: Sequence[_LegendItem], org: tuple[int, int], fs: float = _FS) -> None:
    x, y = int(org[0]), int(org[1])
    k = fs / _FS
    sw = int(30 * k)
    cell = _swatch_cell(items, fs)
    for kind, label, colour in items:
        if kind == "swatches":
            th = _text_size("0", fs)[1]
            for j, (t, c) in enumerate(label):
                _disc(img, np.array([x + j * cell + 6 * k, y + th / 2]), c, 5 * k, edge=None)
                _text(img, t, (int(x + j * cell + 16 * k), y), BLACK, fs)
            y += th + int(7 * k)
            continue
        tw, th = _text_size(label, fs)
        cy = y + th // 2
        c = np.array([x + sw / 2 - 3 * k, cy], float)
        if kind in ("line", "thin", "dash"):
            _polyline(img, np.array([[x, cy], [x + sw - 8 * k, cy]], float), colour,
                      2 if kind == "line" else 1, dashed=(kind == "dash"), dash=6 * k)
        elif kind == "disc":
            _disc(img, c, colour, 5 * k)
        elif kind == "cross":
            _cross(img, c, colour, 4.5 * k, 2)
        elif kind == "arrow":
            _polyline(img, np.array([[x, cy], [x + sw - 8 * k, cy]], float), colour, 2)
            _arrowhead(img, np.array([x + sw - 6 * k, cy]), np.array([1.0, 0.0]), colour, 10 * k)
        elif kind in ("rect", "fovrect"):
            cv2.rectangle(img, _pt((x + 2, cy - 6 * k)), _pt((x + sw - 10 * k, cy + 6 * k)), colour,
                          2 if kind == "fovrect" else 1, cv2.LINE_AA, _SHIFT)
        elif kind == "band":
            _shade_band(img, (x + 2, cy - 6 * k, x + sw - 10 * k, cy + 6 * k), None, colour, 0.55)
        elif kind == "swatch":
            _disc(img, c, colour, 5 * k, edge=None)
        if kind.startswith("bar:"):
            L = int(kind[4:])
            cv2.line(img, (x, cy), (x + L, cy), BLACK, 3)
            cv2.line(img, (x, cy - 4), (x, cy + 4), BLACK, 1)
            cv2.line(img, (x + L, cy - 4), (x + L, cy + 4), BLACK, 1)
            _text(img, label, (x + L + 8, y), BLACK, fs)
        elif kind == "head":
            _text(img, label, (x, y), BLACK, fs * 1.05)
        elif kind == "text":
            _text(img, label, (x, y), DARK if colour is None else colour, fs)
        else:
            _text(img, label, (x + sw, y), BLACK, fs)
        y += th + int(7 * k)


def _legend_panel(items: Sequence[_LegendItem], height: int, fs: float = _FS, min_width: int = 0,
                  top: int = 8) -> np.ndarray:
    w, h = _legend_size(items, fs)
    img = np.full((max(height, h + top), max(w, min_width), 3), 255, np.uint8)
    _draw_legend(img, items, (8, top), fs)
    return img


def _id_swatches(ids: Sequence[str], max_n: int = 24, per_row: int = 4) -> list[_LegendItem]:
    """Compact 'points' key for the legend: rows of up to ``per_row`` ids with their colour."""
    shown = [(str(pid), point_colour(i)) for i, pid in enumerate(list(ids)[:max_n])]
    per_row = per_row if max((len(t) for t, _ in shown), default=0) <= 5 else max(1, per_row // 2)
    items: list[_LegendItem] = [("swatches", shown[k:k + per_row], None) for k in range(0, len(shown), per_row)]
    if len(ids) > max_n:
        items.append(("text", f"... {len(ids) - max_n} more (colours cycle)", None))
    return items


def _swatch_cell(items_all: Sequence[_LegendItem], fs: float) -> int:
    texts = [t for kind, row, _ in items_all if kind == "swatches" for t, _ in row]
    return max([_text_size(t, fs)[0] for t in texts] + [0]) + int(26 * fs / _FS)


# --- image panel ----------------------------------------------------------------------------------------


class ImagePanel:
    """Layout and drawing of the image-path panel (paper Fig. 6a/7a).

    The plot shows image pixels [u, v] (OpenCV origin, v down) at ``scale`` canvas px per image px, with a
    padding around the image for excursions (at most ``max_pad_px``, default a quarter of the larger side),
    ticks every 100 px (every 200 px when the panel is drawn small), a title band above and an optional
    legend column on the right.  :meth:`to_canvas` maps image pixels to canvas pixels.
    """

    def __init__(self, image_size: tuple[int, int], *, p_all: np.ndarray | None = None, scale: float = 1.0,
                 max_pad_px: int | None = None, title: str = "", legend_width: int = 0, text_scale: float = 1.0,
                 subtitle: str = "", pad_px: int | None = None) -> None:
        self.W, self.H = int(image_size[0]), int(image_size[1])
        self.scale = float(scale)
        self.fs = _FS * text_scale
        pad_cap = max(self.W, self.H) // 4 if max_pad_px is None else int(max_pad_px)
        need = 0.0
        if p_all is not None:
            q = np.asarray(p_all, float).reshape(-1, 2)
            q = q[np.all(np.isfinite(q), axis=1)]
            if q.size:
                need = max(0.0, -q[:, 0].min(), -q[:, 1].min(), q[:, 0].max() - (self.W - 1), q[:, 1].max() - (self.H - 1))
        self.pad = int(min(pad_cap, 10 * np.ceil((need + 12) / 10))) if need > 0 else 12
        if pad_px is not None:
            self.pad = int(pad_px)
        _, th = _text_size("0", self.fs)
        self.title, self.subtitle = title, subtitle
        self.left = int(round(_text_size("-100", self.fs * 0.9)[0] + 16))
        head = (_text_size("Ag", self.fs * 1.2)[1] + 4) * bool(title) + (th + 4) * bool(subtitle)
        self.top = int(round(8 + head + th + 16))
        self.bottom = int(round(th * 2 + 20))
        pw = (self.W + 2 * self.pad) * self.scale
        ph = (self.H + 2 * self.pad) * self.scale
        self.plot_w, self.plot_h = pw, ph
        self.legend_x = int(round(self.left + pw + 16))
        self.width = int(round(self.left + pw + 16 + legend_width)) if legend_width else int(round(self.left + pw + 14))
        self.height = int(round(self.top + ph + self.bottom))
        lo = -0.5 - self.pad
        self.axes = _Axes(self.left, self.top, pw, ph, (lo, self.W - 0.5 + self.pad), (lo, self.H - 0.5 + self.pad),
                          y_down=True)

    def to_canvas(self, p_px: np.ndarray) -> np.ndarray:
        """Image pixels (..., 2) -> canvas pixels (..., 2) (float)."""
        return self.axes.px(p_px)

    def canvas(self) -> np.ndarray:
        return np.full((self.height, self.width, 3), 255, np.uint8)

    def draw_frame(self, img: np.ndarray, *, fov_full=None, fov=None, background: np.ndarray | None = None) -> None:  # noqa: ANN001
        """Background (faded goal image or light grey), margin band, FOV rectangles, axes and title."""
        a = self.to_canvas(np.array([-0.5, -0.5]))
        b = self.to_canvas(np.array([self.W - 0.5, self.H - 0.5]))
        x0, y0 = int(round(a[0])), int(round(a[1]))
        x1, y1 = int(round(b[0])), int(round(b[1]))
        if background is not None:
            bg = _as_bgr(background)
            if bg.shape[:2] != (y1 - y0, x1 - x0):
                bg = cv2.resize(bg, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
            img[y0:y1, x0:x1] = (0.4 * bg + 0.6 * 255).astype(np.uint8)
        else:
            img[y0:y1, x0:x1] = 246
        cv2.rectangle(img, (x0 - 1, y0 - 1), (x1, y1), GREY, 1)
        if fov_full is not None and fov is not None:
            o, i = self._fov_rect(fov_full), self._fov_rect(fov)
            _shade_band(img, o, i, BAND, 0.3)
        if fov_full is not None:
            r = self._fov_rect(fov_full)
            cv2.rectangle(img, _pt(r[:2]), _pt(r[2:]), DARK, 1, cv2.LINE_AA, _SHIFT)
        if fov is not None:
            r = self._fov_rect(fov)
            cv2.rectangle(img, _pt(r[:2]), _pt(r[2:]), FOV_PINK, 2, cv2.LINE_AA, _SHIFT)
        step = 100 if self.scale * 100 >= 45 else 200
        ticks = np.arange(0, self.W, step)
        vt = np.arange(0, self.H, step)
        self.axes.draw(img, ticks, vt, "{:.0f}", "{:.0f}", xlabel="u [px]", ylabel="v [px]", fs=self.fs)
        _, th = _text_size("0", self.fs)
        y = 8
        if self.title:
            y += _text(img, self.title, (8, y), BLACK, self.fs * 1.2)
        if self.subtitle:
            _text(img, self.subtitle, (8, y), DARK, self.fs)

    def _fov_rect(self, fov) -> tuple[float, float, float, float]:  # noqa: ANN001
        a = self.to_canvas(np.array([fov.u_min, fov.v_min]))
        b = self.to_canvas(np.array([fov.u_max, fov.v_max]))
        return (float(a[0]), float(a[1]), float(b[0]), float(b[1]))

    def draw_paths(self, img: np.ndarray, p_px: np.ndarray, *, ids: Sequence[str] | None = None,
                   edges: Sequence[tuple[int, int]] = (), sim_p_px: np.ndarray | None = None,
                   arrows: bool = True, markers: bool = True, labels: bool = True) -> None:
        """Every point's path in its colour (white halo), arrows, start discs, goal crosses, id labels."""
        p = np.asarray(p_px, float)
        m = p.shape[1]
        q = self.to_canvas(p)
        for a, b in edges:  # object contour at start (dashed) and goal (thin)
            if a < m and b < m:
                _polyline(img, q[0, [a, b]], MID, 1, dashed=True, dash=5)
                _polyline(img, q[-1, [a, b]], MID, 1)
        lw = 2
        sim = sim_p_px is not None
        for i in range(m):  # with a simulation: the plan dashed, the tracked path solid over it, both in the point's colour
            _polyline(img, q[:, i], WHITE, lw + 2)
            _polyline(img, q[:, i], point_colour(i), lw, dashed=sim or point_dashed(i), dash=12 if sim else 9)
        if sim:
            s = self.to_canvas(np.asarray(sim_p_px, float))
            for i in range(min(m, s.shape[1])):
                _polyline(img, s[:, i], point_colour(i), 1)
        if arrows:
            for i in range(m):
                _arrows_along(img, q[:, i], point_colour(i), every_px=170.0 * max(self.scale, 0.5),
                              size=9.0 + 2.0 * min(self.scale, 1.0))
        if markers:
            for i in range(m):
                _cross(img, q[-1, i], point_colour(i), 5.0, 2)
            for i in range(m):
                _disc(img, q[0, i], point_colour(i), 5.0)
        if labels:
            self.draw_labels(img, q[0], [str(s) for s in (ids if ids is not None else range(m))],
                             _start_directions(q))

    def draw_labels(self, img: np.ndarray, anchors: np.ndarray, texts: Sequence[str],
                    away: np.ndarray | None = None) -> None:
        """Id labels next to ``anchors`` (canvas px), placed to avoid each other and the markers."""
        fs = self.fs * 0.95
        taken = [(a[0] - 6, a[1] - 6, a[0] + 6, a[1] + 6) for a in anchors if np.all(np.isfinite(a))]
        H, W = img.shape[:2]
        for i, (a, t) in enumerate(zip(anchors, texts)):
            if not np.all(np.isfinite(a)):
                continue
            tw, th = _text_size(t, fs)
            pref = -away[i] if away is not None and np.all(np.isfinite(away[i])) else np.array([1.0, -1.0])
            box = _place_box(a, tw + 4, th + 2, pref, taken, (0, 0, W, H))
            taken.append(box)
            _text(img, t, (int(round(box[0] + 2)), int(round(box[1] + 1))), _text_colour(point_colour(i)), fs, bg=True)


def _start_directions(q: np.ndarray) -> np.ndarray:
    """(m, 2) unit direction of each path's first ~15 canvas px (to put the id label behind the start)."""
    d = np.zeros((q.shape[1], 2))
    for i in range(q.shape[1]):
        path = q[:, i]
        path = path[np.all(np.isfinite(path), axis=1)]
        if len(path) < 2:
            continue
        dist = np.linalg.norm(path - path[0], axis=1)
        j = int(np.argmax(dist > 15.0)) if (dist > 15.0).any() else len(path) - 1
        v = path[j] - path[0]
        n = np.hypot(*v)
        d[i] = v / n if n > 1e-9 else 0.0
    return d


def _overlap(a, b) -> float:  # noqa: ANN001
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return max(0.0, w) * max(0.0, h)


def _place_box(anchor: np.ndarray, w: float, h: float, pref: np.ndarray, taken: list, bounds) -> tuple:  # noqa: ANN001
    """A w x h box beside ``anchor``, in the free direction closest to ``pref`` (8 directions, 2 distances)."""
    pn = np.hypot(*pref)
    pref = pref / pn if pn > 1e-9 else np.array([1.0, -1.0]) / np.sqrt(2)
    dirs = [np.array([np.cos(a), np.sin(a)]) for a in np.radians(np.arange(0, 360, 45))]
    dirs.sort(key=lambda d: -float(d @ pref))
    best, best_cost = None, np.inf
    for r in (9.0, 18.0):
        for d in dirs:
            c = anchor + d * (r + 0.5 * (abs(d[0]) * w + abs(d[1]) * h))
            box = (c[0] - w / 2, c[1] - h / 2, c[0] + w / 2, c[1] + h / 2)
            cost = sum(_overlap(box, t) for t in taken)
            out = (max(0, bounds[0] - box[0]) + max(0, box[2] - bounds[2]) + max(0, bounds[1] - box[1])
                   + max(0, box[3] - bounds[3]))
            cost += 1e3 * out + (0.5 if r > 9 else 0.0) + 0.1 * (1 - float(d @ pref))
            if cost < best_cost - 1e-9:
                best, best_cost = box, cost
        if best_cost < 1.0:
            break
    return best


def image_legend_items(*, fov_full: bool, fov: bool, edges: bool, sim: bool, path_label: str = "planned path",
                       ids: Sequence[str] = (), margins=None, scale: float = 1.0) -> list[_LegendItem]:  # noqa: ANN001
    items: list[_LegendItem] = [
        ("head", f"{path_label}s", None),
        ("text", "one colour per point, its id at the start", None),
        *([("text", f"(after {len(POINT_COLOURS)} points: the colours again, dashed)", None)]
          if len(ids) > len(POINT_COLOURS) else []),
        ("arrow", "direction of motion", DARK),
        ("disc", "start (tau = 0)", GREY),
        ("cross", "goal (tau = 1)", DARK),
    ]
    if sim:
        items += [("dash", "planned (dashed)", DARK), ("thin", "simulated IBVS, tracked (solid)", DARK)]
    if edges:
        items += [("dash", "object at the start", MID), ("thin", "object at the goal", MID)]
    if fov_full:
        items.append(("rect", "full FOV (image)", DARK))
    if fov_full and fov:
        m = "" if margins is None else " " + ",".join(f"{v:g}" for v in margins.as_tuple()) + " px"
        items.append(("band", "margin band" + m, BAND))
    if fov:
        items.append(("fovrect", "reduced FOV (planning)", FOV_PINK))
    items.append((f"bar:{max(10, int(round(100 * scale)))}", "100 px", BLACK))
    if ids:
        items.append(("head", "points", None))
        items += _id_swatches(ids)
    return items


def auto_scale(image_size: tuple[int, int]) -> float:
    """Canvas px per image px for an image panel: 640 px wide images at 1:1, smaller ones up to 2x, larger
    ones down to 1/2, so the text stays readable against the image."""
    return float(np.clip(640.0 / max(1, int(image_size[0])), 0.5, 2.0))


def draw_image_paths(
    p_px: np.ndarray,
    image_size: tuple[int, int],
    *,
    fov_full=None,  # noqa: ANN001 - ibvsplan.types.FOV
    fov=None,  # noqa: ANN001
    background: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    title: str = "",
    lines: Sequence[str] = (),
    sim_p_px: np.ndarray | None = None,
    max_pad_px: int | None = None,
    path_label: str = "planned path",
    ids: Sequence[str] | None = None,
    margins=None,  # noqa: ANN001 - ibvsplan.types.Margins, shown in the legend
    legend: bool = True,
    text_scale: float = 1.0,
    pad_px: int | None = None,
    scale: float | None = None,
) -> np.ndarray:
    """Image-space paths (T, m, 2) of every point (paper Fig. 6a/7a) as a BGR image.

    ``fov_full`` is drawn dark grey, the margin band between it and ``fov`` shaded, ``fov`` pink.
    ``sim_p_px`` (N, m, 2): simulated (tracked) paths, solid and thin in each point's colour over the plan,
    which is then drawn dashed.  ``lines``: text lines at
    the end of the legend (or under the title without a legend).  ``scale``: canvas px per image px
    (default :func:`auto_scale`: small images are drawn larger, large ones smaller).
    """
    p = np.asarray(p_px, float)
    scale = auto_scale(image_size) if scale is None else float(scale)
    allp = p if sim_p_px is None else np.concatenate([p.reshape(-1, 2), np.asarray(sim_p_px, float).reshape(-1, 2)])
    id_list = [str(s) for s in (ids if ids is not None else range(p.shape[1]))]
    fs = _FS * text_scale
    items = image_legend_items(fov_full=fov_full is not None, fov=fov is not None, edges=bool(edges),
                               sim=sim_p_px is not None, path_label=path_label, ids=id_list, margins=margins,
                               scale=scale)
    if lines:
        items = items + [("head", "summary", None)] + [("text", ln, None) for ln in lines]
    lw = _legend_size(items, fs)[0] if legend else 0
    panel = ImagePanel(image_size, p_all=allp, scale=scale, max_pad_px=max_pad_px, title=title, legend_width=lw,
                       text_scale=text_scale, subtitle="" if legend else "   ".join(lines), pad_px=pad_px)
    img = panel.canvas()
    if legend and _legend_size(items, fs)[1] + panel.top > img.shape[0]:
        extra = _legend_size(items, fs)[1] + panel.top - img.shape[0]
        img = np.concatenate([img, np.full((extra, img.shape[1], 3), 255, np.uint8)])
    panel.draw_frame(img, fov_full=fov_full, fov=fov, background=background)
    panel.draw_paths(img, p, ids=id_list, edges=edges, sim_p_px=sim_p_px)
    if legend:
        _draw_legend(img, items, (panel.legend_x, panel.top - 4), fs)
    return img


# --- camera views ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraPath:
    """A camera path to draw: centres (T, 3) in frame 0, optional orientations R_0_from_cam (T, 3, 3)."""

    name: str
    centre: np.ndarray
    R: np.ndarray | None = None
    tau: np.ndarray | None = None
    colour: tuple[int, int, int] = DARK
    frame_taus: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    dashed: bool = False
    thickness: int = 0  # line width in px; 0: 2 (solid) or 1 (dashed)


def plan_camera_path(plan, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 - Plan
    """Camera centres C(tau) = K^-1 g(tau) (frame 0, up to zeta) and orientations R(tau) = K^-1 G(tau) K
    (det 1, projected onto SO(3)): :func:`ibvsplan.core.kinematics.camera_frames`, the poses of the TUM
    camera path, so that the picture and the file come from one computation."""
    return camera_frames(plan, K)


def _nice_length(span: float) -> float:
    if not np.isfinite(span) or span <= 0:
        return 1.0
    target = span / 4
    e = 10 ** np.floor(np.log10(target))
    for k in (1, 2, 5, 10):
        if k * e >= target:
            return float(k * e)
    return float(10 * e)


#: the two orthographic views of frame 0 (x right, y down, z forward): (name, horizontal, vertical) as
#: (axis index, sign), i.e. top view = (x, z) seen from above (-y), side view = (z, -y) seen from +x.
_VIEWS = (
    ("top view (from above)", (0, 1.0), (2, 1.0), "x", "z"),
    ("side view (from +x)", (2, 1.0), (1, -1.0), "z", "-y"),
)


class CameraViews:
    """Top and side views of camera paths in frame 0, one scale for both (equal aspect), labelled axes.

    ``units``: "m" (drawn in cm) or anything else (units of zeta, the plan's depth scale).
    """

    def __init__(self, paths: Sequence[CameraPath], *, size: tuple[int, int], X_obj: np.ndarray | None = None,
                 K: np.ndarray | None = None, image_size: tuple[int, int] | None = None, units: str = "m",
                 title: str = "", legend_width: int = 0, text_scale: float = 1.0, frustum_scale: float = 0.12) -> None:
        self.paths = list(paths)
        self.W, self.H = int(size[0]), int(size[1])
        self.fs = _FS * text_scale
        self.title = title
        self.metric = units == "m"
        self.k_unit = 100.0 if self.metric else 1.0  # data -> displayed numbers
        self.unit = "cm" if self.metric else "zeta"
        pts3 = [np.zeros((1, 3))]
        for cp in self.paths:
            c = np.asarray(cp.centre, float)
            pts3.append(c[np.all(np.isfinite(c), axis=1)])
        if X_obj is not None:
            pts3.append(np.asarray(X_obj, float))
        allp = np.concatenate(pts3)
        span = float(np.ptp(allp, axis=0).max()) if len(allp) > 1 else 1.0
        self.span = span if span > 1e-12 else 1.0
        self.fr = frustum_scale * self.span  # frustum depth
        if K is not None and image_size is not None:
            iw, ih = image_size
            corners = np.array([[0, 0, 1], [iw - 1, 0, 1], [iw - 1, ih - 1, 1], [0, ih - 1, 1]], float)
            rays = (np.linalg.inv(np.asarray(K, float)) @ corners.T).T
            self.rays = rays / rays[:, 2:3]
        else:
            self.rays = np.array([[-0.5, -0.4, 1], [0.5, -0.4, 1], [0.5, 0.4, 1], [-0.5, 0.4, 1]], float)
        ext = [allp]
        for cp in self.paths:
            if cp.R is not None:
                c = np.asarray(cp.centre, float)
                for j in self._frame_indices(cp):
                    ext.append(self._frustum(c[j], np.asarray(cp.R[j], float)))
        fit = np.concatenate(ext)
        fit = fit[np.all(np.isfinite(fit), axis=1)]
        _, th = _text_size("0", self.fs)
        self.th = th
        self.top = int(8 + (_text_size("Ag", self.fs * 1.2)[1] + 4) * bool(title) + (th + 4) + 2 * (th + 8) + 6)
        bottom = int(th * 2 + 22)
        left = int(_text_size("-100.0", self.fs * 0.9)[0] + 14)
        gap = 28
        avail_w = self.W - legend_width
        side_by_side = avail_w >= 1.3 * (self.H - self.top - bottom)
        n_col = 2 if side_by_side else 1
        vw = (avail_w - n_col * (left + 12) - (n_col - 1) * gap) / n_col
        vh = ((self.H - self.top - bottom) if side_by_side else (self.H - 2 * (self.top + bottom) + 18) / 2)
        rngs = []
        for _, (hi, hs), (vi, vs), _, _ in _VIEWS:
            u, v = hs * fit[:, hi], vs * fit[:, vi]
            rngs.append((u.min(), u.max(), v.min(), v.max()))
        spans = [(max(r[1] - r[0], 1e-9 * self.span), max(r[3] - r[2], 1e-9 * self.span)) for r in rngs]
        sc = min(min(vw / (1.1 * su), vh / (1.1 * sv)) for su, sv in spans)
        self.axes: list[_Axes] = []
        for k, r in enumerate(rngs):
            cu, cv = 0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3])
            hw, hh = vw / (2 * sc), vh / (2 * sc)
            if side_by_side:
                x, y = left + k * (vw + left + 12 + gap), self.top
            else:
                x, y = left, self.top + k * (vh + bottom + self.top - 18)
            self.axes.append(_Axes(x, y, vw, vh, (cu - hw, cu + hw), (cv - hh, cv + hh), y_down=False))
        self.legend_x = int(avail_w + 4)
        self.offset = np.zeros(2)  # canvas px added by project(), for drawing onto a larger composite
        step = _nice_step(max(2 * hw, 2 * hh) * self.k_unit, 5)
        self.tick_step = step / self.k_unit

    def _frame_indices(self, cp: CameraPath) -> list[int]:
        c = np.asarray(cp.centre, float)
        tau = np.linspace(0, 1, len(c)) if cp.tau is None else np.asarray(cp.tau, float)
        out = []
        for tf in cp.frame_taus:
            j = int(np.argmin(np.abs(tau - tf)))
            if np.all(np.isfinite(c[j])) and j not in out:
                out.append(j)
        return out

    def _frustum(self, c: np.ndarray, R: np.ndarray) -> np.ndarray:
        """(5, 3): apex then the 4 far corners (image top-left, top-right, bottom-right, bottom-left)."""
        ends = c + self.fr * (self.rays @ R.T) / np.linalg.norm(self.rays[0])
        return np.vstack([c, ends])

    def project(self, k: int, X: np.ndarray) -> np.ndarray:
        """Frame-0 points (..., 3) -> canvas px of view ``k`` (0 = top, 1 = side)."""
        _, (hi, hs), (vi, vs), _, _ = _VIEWS[k]
        X = np.asarray(X, float)
        return self.axes[k].px(np.stack([hs * X[..., hi], vs * X[..., vi]], axis=-1)) + self.offset

    def draw_frame(self, img: np.ndarray, lines: Sequence[str] = ()) -> None:
        _, th = _text_size("0", self.fs)
        y = 8
        if self.title:
            y += _text(img, self.title, (8, y), BLACK, self.fs * 1.2)
        note = ("frame 0 = the initial camera (x right, y down, z forward), cm" if self.metric else
                "frame 0 = the initial camera (x right, y down, z forward), units of zeta (the plan's depth scale)")
        if _text_size(note, self.fs * 0.95)[0] > self.W - 16:
            note = "frame 0 = initial camera, " + ("cm" if self.metric else "units of zeta")
        _text(img, note, (8, y), DARK, self.fs * 0.95)
        for k, (name, _, _, hl, vl) in enumerate(_VIEWS):
            ax = self.axes[k]
            xt = nice_ticks(ax.xlim[0] * self.k_unit, ax.xlim[1] * self.k_unit, step=self.tick_step * self.k_unit)
            yt = nice_ticks(ax.ylim[0] * self.k_unit, ax.ylim[1] * self.k_unit, step=self.tick_step * self.k_unit)
            ax_disp = _Axes(ax.x, ax.y, ax.w, ax.h, (ax.xlim[0] * self.k_unit, ax.xlim[1] * self.k_unit),
                            (ax.ylim[0] * self.k_unit, ax.ylim[1] * self.k_unit))
            ax_disp.draw(img, xt[0], yt[0], xt[1], yt[1], xlabel=f"{hl} [{self.unit}]", ylabel=f"{vl} [{self.unit}]",
                         fs=self.fs, grid=True)
            _text(img, name, (int(ax.x + ax.w / 2), int(ax.y - 2 * th - 18)), BLACK, self.fs, align="center")

    def draw_object(self, img: np.ndarray, X_obj: np.ndarray | None, edges: Sequence[tuple[int, int]] = ()) -> None:
        if X_obj is None:
            return
        for k in range(2):
            P = self.project(k, X_obj)
            for a, b in edges:
                if a < len(P) and b < len(P):
                    _polyline(img, P[[a, b]], GREY, 1)
            for q in P:
                _disc(img, q, MID, 2.2, edge=None)

    def draw_frustum(self, img: np.ndarray, c: np.ndarray, R: np.ndarray, colour, thickness: int = 1) -> None:
        F = self._frustum(c, R)
        for k in range(2):
            Q = self.project(k, F)
            for q in Q[1:]:
                cv2.line(img, _pt(Q[0]), _pt(q), colour, thickness, cv2.LINE_AA, _SHIFT)
            cv2.polylines(img, [_poly_arr(Q[1:])], True, colour, thickness, cv2.LINE_AA, _SHIFT)
            cv2.line(img, _pt(Q[1]), _pt(Q[2]), colour, thickness + 1, cv2.LINE_AA, _SHIFT)  # image top edge: roll

    def draw_paths(self, img: np.ndarray, *, frustums: bool = True, markers: bool = True) -> None:
        if frustums:
            for cp in self.paths:
                if cp.R is None:
                    continue
                c = np.asarray(cp.centre, float)
                for j in self._frame_indices(cp):
                    self.draw_frustum(img, c[j], np.asarray(cp.R[j], float), _lighten(cp.colour, 0.55))
        for cp in self.paths:
            c = np.asarray(cp.centre, float)
            for k in range(2):
                P = self.project(k, c)
                if not cp.dashed:
                    _polyline(img, P, WHITE, 4)
                _polyline(img, P, cp.colour, cp.thickness or (1 if cp.dashed else 2), dashed=cp.dashed)
                if not cp.dashed:
                    _arrows_along(img, P, cp.colour, every_px=150.0, size=10.0, max_n=3)
        if markers:
            for cp in self.paths:
                c = np.asarray(cp.centre, float)
                fin = np.all(np.isfinite(c), axis=1)
                if not fin.any():
                    continue
                for k in range(2):
                    P = self.project(k, c[fin])
                    _disc(img, P[0], WHITE, 4.5)
                    _cross(img, P[-1], BLACK, 4.5, 2)

    def legend_items(self, lines: Sequence[str] = (), object_points: bool = False) -> list[_LegendItem]:
        items: list[_LegendItem] = [("head", "camera centre paths", None)]
        for cp in self.paths:
            items.append(("dash" if cp.dashed else "line", cp.name, cp.colour))
        if any(cp.R is not None for cp in self.paths):
            items.append(("thin", "frustums (thick edge: image top)", _lighten(DARK, 0.45)))
        items += [("disc", "initial camera (tau = 0)", WHITE), ("cross", "goal camera (tau = 1)", BLACK)]
        if object_points:
            items.append(("swatch", "object points", MID))
        L = _nice_length(self.span) / 2
        bar = self.axes[0].px(np.array([[0.0, 0.0], [L, 0.0]]))
        items.append((f"bar:{max(4, int(round(bar[1, 0] - bar[0, 0])))}",
                      f"{L * 100:g} cm" if self.metric else f"{L:g} zeta", BLACK))
        if lines:
            items.append(("head", "summary", None))
            items += [("text", ln, None) for ln in lines]
        return items


def draw_camera_paths(
    paths: Sequence[CameraPath],
    *,
    size: tuple[int, int] = (960, 440),
    title: str = "",
    X_obj: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    K: np.ndarray | None = None,
    image_size: tuple[int, int] | None = None,
    units: str = "m",
    view: tuple[float, float] | None = None,  # noqa: ARG001 - kept for callers of the old oblique view
    lines: Sequence[str] = (),
    legend: bool = True,
    text_scale: float = 1.0,
) -> np.ndarray:
    """Camera centre paths in frame 0 (paper Fig. 6b/7b) as a top view and a side view, a BGR image of ``size``
    (it grows if the legend needs more height).

    Frustums at each path's ``frame_taus`` (light) when ``R`` is given; ``X_obj`` (frame 0) draws the object.
    ``units``: "m" -> axes in cm, else units of zeta.  The views sit side by side when the panel is wide,
    stacked otherwise; the legend is a column on the right.
    """
    fs = _FS * text_scale
    probe = CameraViews(paths, size=size, X_obj=X_obj, K=K, image_size=image_size, units=units, title=title,
                        legend_width=0, text_scale=text_scale)
    items = probe.legend_items(lines, X_obj is not None)
    lw = _legend_size(items, fs)[0] + 8 if legend else 0
    cv = CameraViews(paths, size=size, X_obj=X_obj, K=K, image_size=image_size, units=units, title=title,
                     legend_width=lw, text_scale=text_scale)
    items = cv.legend_items(lines, X_obj is not None)
    h = max(int(size[1]), _legend_size(items, fs)[1] + cv.top) if legend else int(size[1])
    img = np.full((h, int(size[0]), 3), 255, np.uint8)
    cv.draw_frame(img)
    cv.draw_object(img, X_obj, edges)
    cv.draw_paths(img)
    if legend:
        _draw_legend(img, items, (cv.legend_x, cv.top - 4), fs)
    return img


# --- composition ----------------------------------------------------------------------------------------


def hstack_images(imgs: Sequence[np.ndarray], gap: int = 6) -> np.ndarray:
    H = max(i.shape[0] for i in imgs)
    cols = []
    for k, i in enumerate(imgs):
        if i.shape[0] < H:
            i = np.concatenate([i, np.full((H - i.shape[0], i.shape[1], 3), 255, np.uint8)])
        cols.append(i)
        if k < len(imgs) - 1:
            cols.append(np.full((H, gap, 3), 220, np.uint8))
    return np.concatenate(cols, axis=1)


def vstack_images(imgs: Sequence[np.ndarray], gap: int = 6) -> np.ndarray:
    Wd = max(i.shape[1] for i in imgs)
    rows = []
    for k, i in enumerate(imgs):
        if i.shape[1] < Wd:
            i = np.concatenate([i, np.full((i.shape[0], Wd - i.shape[1], 3), 255, np.uint8)], axis=1)
        rows.append(i)
        if k < len(imgs) - 1:
            rows.append(np.full((gap, Wd, 3), 220, np.uint8))
    return np.concatenate(rows, axis=0)


def _len_text(x: float, units: str) -> str:
    x = 0.0 if abs(x) < 1e-9 else x
    return f"{x * 100:.1f} cm" if units == "m" else f"{x:.3g} zeta"


def _clear(plan) -> float:  # noqa: ANN001
    c = plan.min_clearance_px
    return 0.0 if abs(c) < 0.05 else c  # no "-0.0" for a path touching the border


def _plan_lines(plan) -> list[str]:  # noqa: ANN001
    return [f"visible: {'yes' if plan.visible else 'NO'}", f"min clearance {_clear(plan):.1f} px",
            f"max image step {plan.max_image_step_px:.1f} px", f"T = {plan.T} samples, m = {plan.m} points"]


def _fov_full(plan):  # noqa: ANN001
    fov_full = getattr(plan, "fov_full", None)
    if fov_full is None:
        from ..types import FOV

        fov_full = FOV.from_image_size(*plan.image_size)
    return fov_full


def _max_dev(C: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    L2 = float(d @ d)
    s = np.clip((C - a) @ d / L2, 0, 1) if L2 > 0 else np.zeros(len(C))
    return float(np.linalg.norm(C - (a + s[:, None] * d), axis=1).max())


def plan_figure(
    plan,  # noqa: ANN001 - ibvsplan.types.Plan
    *,
    K: np.ndarray | None = None,
    background: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    X_obj_0: np.ndarray | None = None,
    sim_p_px: np.ndarray | None = None,
    sim_centre_0: np.ndarray | None = None,
    units: str = "m",
    reference_a: np.ndarray | None = None,
) -> np.ndarray:
    """One plan: image paths (top) and, when ``K`` is known, the camera path in top and side views (below).

    ``reference_a``: centres (T, 3) of algorithm A's straight line, drawn dashed for comparison
    (default: the straight segment from C(0) to C(1)).
    """
    name = str(getattr(plan, "algorithm", "plan"))
    top = draw_image_paths(plan.p_px, plan.image_size, fov_full=_fov_full(plan), fov=plan.fov, background=background,
                           edges=edges, title=f"image paths: {name}", lines=_plan_lines(plan), sim_p_px=sim_p_px,
                           ids=getattr(plan, "ids", None), margins=getattr(plan, "margins", None))
    if K is None:
        return top
    C, R = plan_camera_path(plan, K)
    ref = np.stack([C[0], C[-1]]) if reference_a is None else np.asarray(reference_a, float)
    paths = [CameraPath("straight line (algorithm a)", ref, colour=COLOURS["a"], dashed=True),
             CameraPath(f"camera centre: {name}", C, R, np.asarray(plan.tau), colour=COLOURS.get(name, PATH_BLUE))]
    if sim_centre_0 is not None:  # the plan dashed, drawn over the tracked path (it hid under it)
        tracked = CameraPath("simulated IBVS (tracked)", np.asarray(sim_centre_0, float), colour=SIM_ORANGE)
        paths = [paths[0], tracked, dataclasses.replace(paths[1], name=f"{paths[1].name} (planned)", dashed=True,
                                                                 thickness=2)]
    length = float(np.linalg.norm(np.diff(C, axis=0), axis=1).sum())
    width = max(top.shape[1], 980)
    bottom = draw_camera_paths(paths, size=(width, max(400, width * 9 // 20)),
                               title=f"camera path: {name}", X_obj=X_obj_0, edges=edges, K=K,
                               image_size=plan.image_size, units=units,
                               lines=[f"max deviation from the line {_len_text(_max_dev(C, C[0], C[-1]), units)}",
                                      f"path length {_len_text(length, units)}"])
    return vstack_images([top, bottom])


_ALGO_TITLES = {"a": "straight camera line", "b": "one point on a straight image line",
                "c": "the paper's algorithm C", "cmin": "continuous minimal correction"}


def comparison_figure(
    plans: Mapping[str, object],
    *,
    K: np.ndarray | None = None,  # noqa: ARG001 - camera paths: see camera_overlay_figure
    background: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    X_obj_0: np.ndarray | None = None,  # noqa: ARG001
    units: str = "m",  # noqa: ARG001
    panel_width: int = 480,
    columns: int = 2,
    text_scale: float = 1.3,
) -> np.ndarray:
    """Several plans of the same geometry (e.g. a, b, c, cmin) in a grid of image panels, ``panel_width`` px of
    image per panel, large text, and one shared legend on the right.  (All camera paths in one pair of
    views: :func:`camera_overlay_figure`.)"""
    cells = []
    first = None
    # one padding for every panel (the largest excursion), so the grid's cells line up
    pad = max(ImagePanel(p.image_size, p_all=p.p_px).pad for p in plans.values()) if plans else None
    for name, plan in plans.items():
        first = plan if first is None else first
        sub = (f"visible: {'yes' if plan.visible else 'NO'}, min clearance {_clear(plan):.1f} px, "
               f"max step {plan.max_image_step_px:.1f} px")
        title = f"{name}: {_ALGO_TITLES[str(name)]}" if str(name) in _ALGO_TITLES else str(name)
        cells.append(draw_image_paths(plan.p_px, plan.image_size, fov_full=_fov_full(plan), fov=plan.fov,
                                      background=background, edges=edges, title=title, lines=[sub],
                                      ids=getattr(plan, "ids", None), scale=panel_width / plan.image_size[0],
                                      legend=False, text_scale=text_scale, pad_px=pad))
    rows = [hstack_images(cells[i:i + columns]) for i in range(0, len(cells), columns)]
    grid = vstack_images(rows)
    ids = [str(s) for s in getattr(first, "ids", range(first.m))] if first is not None else []
    items = image_legend_items(fov_full=True, fov=True, edges=bool(edges), sim=False, ids=ids,
                               margins=getattr(first, "margins", None), scale=panel_width / first.image_size[0])
    legend = _legend_panel(items, grid.shape[0], _FS * text_scale, top=16)
    return hstack_images([grid, legend])


def draw_fig8(
    series: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
    *,
    size: tuple[int, int] = (1000, 420),
    title: str = "pixel error after converging to the plan at tau_k = k/25 (paper Fig. 8)",
) -> np.ndarray:
    """The paper's Fig. 8 as a chart: per series (label, tau (K,), mean_px (K,), max_px (K,)): filled markers =
    mean error over the points, hollow = max, one marker shape and colour per series, series offset
    sideways so that equal values do not hide each other; round ticks; legend on the right."""
    W, H = int(size[0]), int(size[1])
    img = np.full((H, W, 3), 255, np.uint8)
    fs = _FS * 0.95
    shapes = ("circle", "square", "diamond", "triangle", "circle")
    items: list[_LegendItem] = []
    labels = []
    for n, (label, tau, mean, mx) in enumerate(series):
        fin = np.isfinite(np.asarray(mx, float))
        worst = float(np.nanmax(np.asarray(mx, float))) if fin.any() else float("nan")
        labels.append(f"{label}: worst {worst:.3g} px")
    lw = max([_text_size(s, fs)[0] for s in labels + ["filled = mean, hollow = max"]] + [0]) + 50
    _, th = _text_size("0", fs)
    left, right, top, bottom = int(_text_size("0.0000", fs * 0.9)[0] + 18), lw + 16, int(2 * th + 26), int(2 * th + 26)
    vals = [np.asarray(s[3], float) for s in series] + [np.asarray(s[2], float) for s in series]
    vmax = max([float(np.nanmax(v)) for v in vals if np.isfinite(v).any()] + [0.0])
    yt, yfmt = nice_ticks(0.0, vmax if vmax > 0 else 1.0, 5)
    while yt[-1] < 1.06 * vmax:  # head room: the largest markers are not cut by the frame
        yt = np.append(yt, yt[-1] + (yt[1] - yt[0]))
    ymax = float(yt[-1])
    ax = _Axes(left, top, W - left - right, H - top - bottom, (-0.03, 1.03), (0.0, ymax))
    xt, xfmt = nice_ticks(0.0, 1.0, 5)
    ax.draw(img, xt, yt, xfmt, yfmt, xlabel="tau", ylabel="error [px]", fs=fs, grid=True)
    _text(img, title, (8, 6), BLACK, fs * 1.1)
    palette = [COLOURS.get("c"), COLOURS.get("cmin"), COLOURS.get("b"), COLOURS.get("baseline"), COLOURS.get("a")]
    n_s = max(1, len(series))
    taus = [np.diff(np.asarray(s[1], float)) for s in series if len(s[1]) > 1]
    spacing = ax.w / 1.06 * float(np.median(np.concatenate(taus))) if taus else 20.0
    step = min(8.0, 0.9 * spacing / n_s)
    r_mk = float(np.clip(0.45 * step, 2.5, 4.0))
    for n, (label, tau, mean, mx) in enumerate(series):
        col = COLOURS.get(label, palette[n % len(palette)])
        dx = (n - (n_s - 1) / 2) * step  # canvas px: equal values side by side, not on top of each other
        tau = np.asarray(tau, float)
        for vals_, filled in ((np.asarray(mx, float), False), (np.asarray(mean, float), True)):
            P = ax.px(np.stack([tau, np.minimum(vals_, ymax)], axis=1)) + np.array([dx, 0.0])
            _polyline(img, P, _lighten(col, 0.5), 1, dashed=not filled, dash=5)
            for q, v in zip(P, vals_):
                if np.isfinite(v):
                    _marker(img, q, shapes[n % len(shapes)], col, filled, r_mk)
        items.append((f"mk:{shapes[n % len(shapes)]}", labels[n], col))
    items.append(("text", "filled = mean, hollow = max", None))
    items.append(("text", "over the points", None))
    x, y = W - right + 12, top
    for kind, label, col in items:
        if kind.startswith("mk:"):
            _marker(img, np.array([x + 7.0, y + th / 2]), kind[3:], col, True)
            _marker(img, np.array([x + 22.0, y + th / 2]), kind[3:], col, False)
            _text(img, label, (x + 34, y), BLACK, fs)
        else:
            _text(img, label, (x, y), DARK, fs)
        y += th + 8
    return img


def _marker(img: np.ndarray, c: np.ndarray, shape: str, colour, filled: bool, r: float = 4.0) -> None:
    if not np.all(np.isfinite(c)):
        return
    if shape == "circle":
        pts = None
    elif shape == "square":
        pts = c + r * 0.9 * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    elif shape == "diamond":
        pts = c + r * 1.25 * np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], float)
    else:  # triangle
        pts = c + r * 1.2 * np.array([[0, -1.1], [1, 0.7], [-1, 0.7]], float)
    if pts is None:
        if filled:
            cv2.circle(img, _pt(c), int(round(r * _S)), colour, -1, cv2.LINE_AA, _SHIFT)
        else:
            cv2.circle(img, _pt(c), int(round(r * _S)), WHITE, -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(img, _pt(c), int(round(r * _S)), colour, 1, cv2.LINE_AA, _SHIFT)
        return
    if filled:
        cv2.fillPoly(img, [_poly_arr(pts)], colour, cv2.LINE_AA, _SHIFT)
    else:
        cv2.fillPoly(img, [_poly_arr(pts)], WHITE, cv2.LINE_AA, _SHIFT)
        cv2.polylines(img, [_poly_arr(pts)], True, colour, 1, cv2.LINE_AA, _SHIFT)


def camera_overlay_figure(
    plans: Mapping[str, object],
    K: np.ndarray,
    *,
    X_obj_0: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    units: str = "m",
    size: tuple[int, int] = (1180, 480),
    extra: Sequence[CameraPath] = (),
) -> np.ndarray:
    """All plans' camera-centre paths in one top view and one side view (like the paper's Fig. 6b, A's line
    against C's path), frustums at tau = 0, 0.5, 1, and each path's deviation and length in the legend.
    ``extra``: more paths to draw (e.g. a simulated plain-IBVS run)."""
    paths = []
    lines = []
    for name, plan in plans.items():
        C, R = plan_camera_path(plan, K)
        paths.append(CameraPath(str(name), C, R, np.asarray(plan.tau), colour=COLOURS.get(str(name), DARK),
                                frame_taus=(0.5,)))
        lines.append(f"{name}: deviation {_len_text(_max_dev(C, C[0], C[-1]), units)}, "
                     f"length {_len_text(float(np.linalg.norm(np.diff(C, axis=0), axis=1).sum()), units)}")
    return draw_camera_paths(paths + list(extra), size=size, title="camera centre paths of every algorithm",
                             X_obj=X_obj_0, edges=edges, K=K, image_size=next(iter(plans.values())).image_size,
                             units=units, lines=lines)


def demo_pictures(result: Mapping[str, object], out_dir) -> list:  # noqa: ANN001
    """Pictures for ``ibvsplan demo``: DIR/plan_<alg>.png (image paths + camera views), DIR/comparison.png (the
    algorithms' image paths side by side) and DIR/camera_paths.png (all camera paths in one pair of views).

    ``result`` is :func:`ibvsplan.demo.run_demo`'s dict (uses "scene" and "plans"); returns the paths written.
    """
    from pathlib import Path

    out = Path(out_dir)
    scene = result["scene"]
    plans = result["plans"]
    K = np.asarray(scene.K, float)
    X = np.asarray(scene.X_obj, float)
    X0 = (np.asarray(scene.cMo_0)[:3, :3] @ X.T).T + np.asarray(scene.cMo_0)[:3, 3]
    edges = tuple(getattr(scene, "edges", ()))
    files = []
    for name, plan in plans.items():
        f = out / f"plan_{name}.png"
        save_png(str(f), plan_figure(plan, K=K, edges=edges, X_obj_0=X0, units="m"))
        files.append(f)
    f = out / "comparison.png"
    save_png(str(f), comparison_figure(plans, K=K, edges=edges, X_obj_0=X0, units="m"))
    files.append(f)
    f = out / "camera_paths.png"
    save_png(str(f), camera_overlay_figure(plans, K, X_obj_0=X0, edges=edges, units="m"))
    files.append(f)
    return files
