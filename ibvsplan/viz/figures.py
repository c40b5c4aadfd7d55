"""Pictures of plans and simulations, drawn with OpenCV (no matplotlib), as BGR arrays or PNG bytes.

* :func:`draw_image_paths` -- the paper's Fig. 6a/7a: every point's image path over the goal image (or a
  white canvas of the image size), the full FOV and the margin-reduced FOV, start (green circles) and end
  (red crosses), object contours at both ends, optional simulated (tracked) paths, a legend.  The canvas is
  padded so paths that leave the image stay visible.
* :func:`draw_camera_paths` -- Fig. 6b/7b: camera centre paths in frame 0 (oblique orthographic view), a few
  camera frusta along them, frame-0 axes and a scale bar.
* :func:`plan_figure`, :func:`comparison_figure` -- one plan (image + camera panels) and several algorithms
  side by side.

Everything is deterministic (same input -> same pixels -> same PNG bytes for one OpenCV version).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import cv2
import numpy as np

__all__ = [
    "COLOURS",
    "CameraPath",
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
]

# BGR
WHITE = (255, 255, 255)
BLACK = (0, 0, 0)
GREY = (150, 150, 150)
DARK = (60, 60, 60)
PATH_BLUE = (200, 90, 20)
START_GREEN = (40, 160, 40)
END_RED = (30, 30, 220)
FOV_PINK = (180, 80, 230)
SIM_ORANGE = (0, 140, 255)

#: Camera-path colour per algorithm (BGR); others fall back to DARK.
COLOURS: dict[str, tuple[int, int, int]] = {
    "a": (140, 140, 140),
    "b": (150, 40, 120),
    "c": (200, 90, 20),
    "cmin": (40, 160, 40),
    "baseline": (30, 30, 220),
}

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SHIFT = 4  # sub-pixel drawing: coordinates in 1/16 px
_S = float(1 << _SHIFT)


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


def _pt(p: np.ndarray) -> tuple[int, int]:
    return (int(round(float(p[0]) * _S)), int(round(float(p[1]) * _S)))


def _polyline(img: np.ndarray, pts: np.ndarray, colour, thickness: int = 1, dashed: bool = False) -> None:
    pts = np.asarray(pts, float)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 2:
        return
    if not dashed:
        arr = np.round(pts * _S).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [arr], False, colour, thickness, cv2.LINE_AA, _SHIFT)
        return
    # dashes of ~6 px along the polyline
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return
    n = max(2, int(s[-1] / 3.0) + 1)
    q = np.stack([np.interp(np.linspace(0, s[-1], n), s, pts[:, i]) for i in range(2)], axis=1)
    for i in range(0, n - 1, 2):
        cv2.line(img, _pt(q[i]), _pt(q[i + 1]), colour, thickness, cv2.LINE_AA, _SHIFT)


def _rect(img: np.ndarray, fov, off: np.ndarray, colour, thickness: int = 1) -> None:
    a = np.array([fov.u_min, fov.v_min]) + off
    b = np.array([fov.u_max, fov.v_max]) + off
    cv2.rectangle(img, _pt(a), _pt(b), colour, thickness, cv2.LINE_AA, _SHIFT)


def _cross(img: np.ndarray, p: np.ndarray, colour, r: float = 5.0, thickness: int = 2) -> None:
    if not np.all(np.isfinite(p)):
        return
    for d in (np.array([r, r]), np.array([r, -r])):
        cv2.line(img, _pt(p - d), _pt(p + d), colour, thickness, cv2.LINE_AA, _SHIFT)


def _circle(img: np.ndarray, p: np.ndarray, colour, r: float = 5.0, thickness: int = 2) -> None:
    if not np.all(np.isfinite(p)):
        return
    cv2.circle(img, _pt(p), int(round(r * _S)), colour, thickness, cv2.LINE_AA, _SHIFT)


def _text(img: np.ndarray, text: str, org: tuple[int, int], colour=BLACK, scale: float = 0.45, thickness: int = 1,
          bg: bool = True) -> int:
    """Draw one line of text (top-left at ``org``); returns the line height."""
    (w, h), base = cv2.getTextSize(text, _FONT, scale, thickness)
    x, y = org
    if bg:
        sub = img[max(0, y - 2):y + h + base + 2, max(0, x - 2):x + w + 2]
        sub[...] = (0.25 * sub + 0.75 * 255).astype(np.uint8)
    cv2.putText(img, text, (x, y + h), _FONT, scale, colour, thickness, cv2.LINE_AA)
    return h + base + 4


def _legend(img: np.ndarray, items: Sequence[tuple[str, tuple[int, int, int], str]], org: tuple[int, int]) -> None:
    """items: (label, colour, marker in {'line', 'dash', 'circle', 'cross', 'rect', 'text'})."""
    x, y = org
    for label, colour, marker in items:
        cy = y + 7
        if marker == "line":
            cv2.line(img, (x, cy), (x + 18, cy), colour, 2, cv2.LINE_AA)
        elif marker == "dash":
            cv2.line(img, (x, cy), (x + 6, cy), colour, 1, cv2.LINE_AA)
            cv2.line(img, (x + 12, cy), (x + 18, cy), colour, 1, cv2.LINE_AA)
        elif marker == "circle":
            cv2.circle(img, (x + 9, cy), 5, colour, 2, cv2.LINE_AA)
        elif marker == "cross":
            cv2.line(img, (x + 4, cy - 5), (x + 14, cy + 5), colour, 2, cv2.LINE_AA)
            cv2.line(img, (x + 4, cy + 5), (x + 14, cy - 5), colour, 2, cv2.LINE_AA)
        elif marker == "rect":
            cv2.rectangle(img, (x + 2, cy - 5), (x + 16, cy + 5), colour, 1, cv2.LINE_AA)
        if marker == "text":
            y += _text(img, label, (x, y), colour)
        else:
            y += _text(img, label, (x + 24, y), BLACK)


def _as_bgr(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img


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
) -> np.ndarray:
    """Image-space paths (T, m, 2) of every point (paper Fig. 6a/7a) as a BGR image.

    The canvas is the image size (the goal image, faded, when ``background`` is given) plus a padding
    that shows excursions outside the image (at most ``max_pad_px``, default 1/4 of the larger side).
    ``fov_full`` is drawn dark grey, the margin-reduced ``fov`` pink.  ``sim_p_px`` (N, m, 2): simulated
    (tracked) paths, drawn orange over the plan.
    """
    p = np.asarray(p_px, float)
    W, H = int(image_size[0]), int(image_size[1])
    pad_cap = max(W, H) // 4 if max_pad_px is None else int(max_pad_px)
    allp = p.reshape(-1, 2)
    if sim_p_px is not None:
        allp = np.concatenate([allp, np.asarray(sim_p_px, float).reshape(-1, 2)])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    need = 0.0
    if allp.size:
        need = max(0.0, -allp[:, 0].min(), -allp[:, 1].min(), allp[:, 0].max() - (W - 1), allp[:, 1].max() - (H - 1))
    pad = int(min(pad_cap, 10 * np.ceil((need + 12) / 10))) if need > 0 else 12
    # room for the legend below the image
    n_items = 3 + (fov_full is not None) + (fov is not None) + (sim_p_px is not None) + len(lines)
    legend_h = 19 * n_items + 16
    img = np.full((H + 2 * pad + legend_h, W + 2 * pad, 3), 255, np.uint8)
    off = np.array([pad, pad], float)
    if background is not None:
        bg = _as_bgr(background)
        if bg.shape[:2] != (H, W):
            bg = cv2.resize(bg, (W, H), interpolation=cv2.INTER_AREA)
        img[pad:pad + H, pad:pad + W] = (0.45 * bg + 0.55 * 255).astype(np.uint8)
    else:
        img[pad:pad + H, pad:pad + W] = 248
    cv2.rectangle(img, (pad - 1, pad - 1), (pad + W, pad + H), GREY, 1)
    if fov_full is not None:
        _rect(img, fov_full, off, DARK, 1)
    if fov is not None:
        _rect(img, fov, off, FOV_PINK, 2)
    T, m = p.shape[0], p.shape[1]
    for a, b in edges:  # object contours at start and end (dotted)
        if a < m and b < m:
            _polyline(img, np.stack([p[0, a], p[0, b]]) + off, START_GREEN, 1, dashed=True)
            _polyline(img, np.stack([p[-1, a], p[-1, b]]) + off, END_RED, 1, dashed=True)
    for i in range(m):
        _polyline(img, p[:, i] + off, PATH_BLUE, 2)
    if sim_p_px is not None:
        s = np.asarray(sim_p_px, float)
        for i in range(min(m, s.shape[1])):
            _polyline(img, s[:, i] + off, SIM_ORANGE, 1)
    for i in range(m):
        _circle(img, p[0, i] + off, START_GREEN, 5, 2)
        _cross(img, p[-1, i] + off, END_RED, 5, 2)
    y = 4
    if title:
        y += _text(img, title, (6, y), BLACK, 0.55, 1)
    items = [(path_label, PATH_BLUE, "line"), ("start p0", START_GREEN, "circle"), ("goal p1", END_RED, "cross")]
    if fov_full is not None:
        items.append(("full FOV", DARK, "rect"))
    if fov is not None:
        items.append(("reduced FOV (margins)", FOV_PINK, "rect"))
    if sim_p_px is not None:
        items.append(("simulated IBVS", SIM_ORANGE, "line"))
    _legend(img, items + [(ln, DARK, "text") for ln in lines], (8, pad + H + 8))
    return img


@dataclass(frozen=True)
class CameraPath:
    """A camera path to draw: centres (T, 3) in frame 0, optional orientations R_0_from_cam (T, 3, 3)."""

    name: str
    centre: np.ndarray
    R: np.ndarray | None = None
    tau: np.ndarray | None = None
    colour: tuple[int, int, int] = DARK
    frame_taus: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
    dashed: bool = False


def plan_camera_path(plan, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 - Plan
    """Camera centres C(tau) = K^-1 g(tau) (frame 0, up to zeta) and orientations R(tau) = K^-1 G(tau) K.

    G(tau) is normalised to det 1 and projected onto SO(3) (noisy G is only similar to a rotation).
    """
    K = np.asarray(K, float)
    Kinv = np.linalg.inv(K)
    C = np.einsum("ij,tj->ti", Kinv, np.asarray(plan.g_0_from_tau, float))
    M = np.einsum("ij,tjk,kl->til", Kinv, np.asarray(plan.G_0_from_tau, float), K)
    M = M / np.cbrt(np.linalg.det(M))[:, None, None]
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    neg = np.linalg.det(R) < 0
    if neg.any():
        U[neg, :, -1] *= -1
        R = U @ Vt
    return C, R


def _view_basis(az_deg: float, el_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Screen right/up vectors in frame-0 coordinates (x right, y down, z forward): up on screen is -y."""
    a, e = np.radians(az_deg), np.radians(el_deg)
    # plot coordinates P = (x, z, -y): horizontal plane (x, z), vertical -y
    r = np.array([np.cos(a), np.sin(a), 0.0])
    u = np.array([-np.sin(e) * np.sin(a), np.sin(e) * np.cos(a), np.cos(e)])
    to_plot = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # P = to_plot @ X
    return r @ to_plot, u @ to_plot


def _nice_length(span: float) -> float:
    if not np.isfinite(span) or span <= 0:
        return 1.0
    target = span / 4
    e = 10 ** np.floor(np.log10(target))
    for k in (1, 2, 5, 10):
        if k * e >= target:
            return float(k * e)
    return float(10 * e)


def draw_camera_paths(
    paths: Sequence[CameraPath],
    *,
    size: tuple[int, int] = (640, 480),
    title: str = "",
    X_obj: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    K: np.ndarray | None = None,
    image_size: tuple[int, int] | None = None,
    units: str = "m",
    view: tuple[float, float] = (-35.0, 25.0),
    lines: Sequence[str] = (),
) -> np.ndarray:
    """Camera centre paths in frame 0 (paper Fig. 6b/7b), oblique orthographic view, as a BGR image.

    A few frusta (``frame_taus``) show the orientation along each path when ``R`` is given; ``X_obj``
    (frame 0) draws the object.  ``units`` labels the scale bar ("m" -> cm, else "zeta units").
    """
    W, H = int(size[0]), int(size[1])
    img = np.full((H, W, 3), 255, np.uint8)
    r, u = _view_basis(*view)
    pts3 = [np.zeros((1, 3))]
    for cp in paths:
        c = np.asarray(cp.centre, float)
        pts3.append(c[np.all(np.isfinite(c), axis=1)])
    if X_obj is not None:
        pts3.append(np.asarray(X_obj, float))
    allp = np.concatenate(pts3)
    span = float(np.ptp(allp, axis=0).max()) if len(allp) > 1 else 1.0
    span = span if span > 1e-12 else 1.0
    fr = 0.12 * span  # frustum depth
    Kinv = np.linalg.inv(np.asarray(K, float)) if K is not None else None
    if Kinv is not None and image_size is not None:
        iw, ih = image_size
        corners = np.array([[0, 0, 1], [iw - 1, 0, 1], [iw - 1, ih - 1, 1], [0, ih - 1, 1]], float)
        rays = (Kinv @ corners.T).T
        rays = rays / rays[:, 2:3]
    else:
        rays = np.array([[-0.5, -0.4, 1], [0.5, -0.4, 1], [0.5, 0.4, 1], [-0.5, 0.4, 1]], float)
    # fit: include frustum extents
    fr_pts = [allp]
    for cp in paths:
        if cp.R is not None:
            fr_pts.append(np.asarray(cp.centre, float)[[0, -1]] + fr * 1.2)
            fr_pts.append(np.asarray(cp.centre, float)[[0, -1]] - fr * 1.2)
    L = _nice_length(span)
    fr_pts.append(0.5 * L * np.eye(3))
    fit = np.concatenate(fr_pts)
    fit = fit[np.all(np.isfinite(fit), axis=1)]
    sx, sy = fit @ r, fit @ u
    top, bottom = 30 + 18 * (1 if title else 0), 30 + 18 * (len(paths) + len(lines) + 1)
    sc = min((W - 60) / max(np.ptp(sx), 1e-12), (H - top - bottom) / max(np.ptp(sy), 1e-12))
    cx, cy = 0.5 * (sx.max() + sx.min()), 0.5 * (sy.max() + sy.min())

    def proj(X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, float))
        return np.stack([W / 2 + sc * (X @ r - cx), top + (H - top - bottom) / 2 - sc * (X @ u - cy)], axis=1)

    # frame-0 axes and scale bar
    o = proj(np.zeros(3))[0]
    for k, (lab, col) in enumerate((("x", (40, 40, 200)), ("y", (40, 160, 40)), ("z", (200, 60, 40)))):
        e = np.zeros(3)
        e[k] = 0.5 * L
        q = proj(e)[0]
        cv2.arrowedLine(img, _pt(o), _pt(q), col, 1, cv2.LINE_AA, _SHIFT, 0.08)
        cv2.putText(img, lab, (int(q[0]) + 3, int(q[1]) + 4), _FONT, 0.4, col, 1, cv2.LINE_AA)
    if X_obj is not None:
        P = proj(X_obj)
        for a, b in edges:
            _polyline(img, P[[a, b]], GREY, 1)
        for q in P:
            cv2.circle(img, _pt(q), int(2 * _S), DARK, -1, cv2.LINE_AA, _SHIFT)
    for cp in paths:
        c = np.asarray(cp.centre, float)
        P = proj(c)
        _polyline(img, P, cp.colour, 1 if cp.dashed else 2, dashed=cp.dashed)
        if cp.R is not None:
            tau = np.linspace(0, 1, len(c)) if cp.tau is None else np.asarray(cp.tau, float)
            for tf in cp.frame_taus:
                j = int(np.argmin(np.abs(tau - tf)))
                if not np.all(np.isfinite(c[j])):
                    continue
                Rj = np.asarray(cp.R[j], float)
                ends = c[j] + fr * (rays @ Rj.T) / np.linalg.norm(rays[0])
                Q = proj(ends)
                apex = proj(c[j])[0]
                for q in Q:
                    cv2.line(img, _pt(apex), _pt(q), cp.colour, 1, cv2.LINE_AA, _SHIFT)
                cv2.polylines(img, [np.round(Q * _S).astype(np.int32).reshape(-1, 1, 2)], True, cp.colour, 1,
                              cv2.LINE_AA, _SHIFT)
                # image "up" edge (top) thicker: shows the roll
                cv2.line(img, _pt(Q[0]), _pt(Q[1]), cp.colour, 2, cv2.LINE_AA, _SHIFT)
        _circle(img, P[0], START_GREEN, 4, 2)
        _cross(img, P[-1], END_RED, 4, 2)
    y = 6
    if title:
        y += _text(img, title, (6, y), BLACK, 0.55)
    # scale bar
    bar = sc * L
    unit = f"{L * 100:g} cm" if units == "m" else f"{L:g} (zeta units)"
    yb = H - bottom + 14
    cv2.line(img, (12, yb), (12 + int(bar), yb), BLACK, 2)
    _text(img, unit, (18 + int(bar), yb - 8), BLACK, 0.4, bg=False)
    items = [(cp.name, cp.colour, "dash" if cp.dashed else "line") for cp in paths]
    _legend(img, items + [(ln, DARK, "text") for ln in lines], (12, yb + 8))
    return img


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
    return f"{x * 100:.1f} cm" if units == "m" else f"{x:.3g} zeta units"


def _plan_lines(plan) -> list[str]:  # noqa: ANN001
    clear = plan.min_clearance_px
    clear = 0.0 if abs(clear) < 0.05 else clear  # no "-0.0" for a path touching the border
    return [f"visible: {'yes' if plan.visible else 'NO'}   min clearance {clear:.1f} px",
            f"max image step {plan.max_image_step_px:.1f} px   T = {plan.T}, m = {plan.m}"]


def _fov_full(plan):  # noqa: ANN001
    fov_full = getattr(plan, "fov_full", None)
    if fov_full is None:
        from ..types import FOV

        fov_full = FOV.from_image_size(*plan.image_size)
    return fov_full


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
    """One plan: image paths (left) and, when ``K`` is known, the camera path with frames (right).

    ``reference_a``: centres (T, 3) of algorithm A's straight line, drawn dashed for comparison
    (default: the straight segment from C(0) to C(1)).
    """
    name = str(getattr(plan, "algorithm", "plan"))
    left = draw_image_paths(plan.p_px, plan.image_size, fov_full=_fov_full(plan), fov=plan.fov,
                            background=background, edges=edges, title=f"image paths: {name}",
                            lines=_plan_lines(plan), sim_p_px=sim_p_px)
    if K is None:
        return left
    C, R = plan_camera_path(plan, K)
    ref = np.stack([C[0], C[-1]]) if reference_a is None else np.asarray(reference_a, float)
    dev = _max_dev(C, C[0], C[-1])
    paths = [CameraPath("straight line (A)", ref, colour=COLOURS["a"], dashed=True),
             CameraPath(f"camera centre: {name}", C, R, np.asarray(plan.tau), colour=COLOURS.get(name, PATH_BLUE))]
    if sim_centre_0 is not None:
        paths.append(CameraPath("simulated IBVS", np.asarray(sim_centre_0, float), colour=SIM_ORANGE))
    right = draw_camera_paths(paths, size=(max(480, left.shape[1] * 3 // 4), left.shape[0]),
                              title=f"camera path (frame 0): {name}", X_obj=X_obj_0, edges=edges, K=K,
                              image_size=plan.image_size, units=units,
                              lines=[f"max deviation from line {_len_text(dev, units)}"])
    return hstack_images([left, right])


def _max_dev(C: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    L2 = float(d @ d)
    s = np.clip((C - a) @ d / L2, 0, 1) if L2 > 0 else np.zeros(len(C))
    return float(np.linalg.norm(C - (a + s[:, None] * d), axis=1).max())


def comparison_figure(
    plans: Mapping[str, object],
    *,
    K: np.ndarray | None = None,
    background: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    X_obj_0: np.ndarray | None = None,
    units: str = "m",
    panel_width: int = 480,
) -> np.ndarray:
    """Side-by-side panel of several plans of the same geometry (e.g. a, b, c, cmin): one column each,
    image paths on top and (with ``K``) the camera path below, at ``panel_width`` px per column."""
    cols = []
    for name, plan in plans.items():
        top = draw_image_paths(plan.p_px, plan.image_size, fov_full=_fov_full(plan), fov=plan.fov,
                               background=background, edges=edges, title=f"{name}", lines=_plan_lines(plan))
        s = panel_width / top.shape[1]
        top = cv2.resize(top, (panel_width, int(round(top.shape[0] * s))), interpolation=cv2.INTER_AREA)
        rows = [top]
        if K is not None:
            C, R = plan_camera_path(plan, K)
            dev = _max_dev(C, C[0], C[-1])
            length = float(np.linalg.norm(np.diff(C, axis=0), axis=1).sum())
            paths = [CameraPath("straight line", np.stack([C[0], C[-1]]), colour=COLOURS["a"], dashed=True),
                     CameraPath(str(name), C, R, np.asarray(plan.tau), colour=COLOURS.get(str(name), PATH_BLUE))]
            rows.append(draw_camera_paths(paths, size=(panel_width, int(panel_width * 0.8)), X_obj=X_obj_0,
                                          edges=edges, K=K, image_size=plan.image_size, units=units,
                                          lines=[f"deviation {_len_text(dev, units)}, length {_len_text(length, units)}"]))
        cols.append(vstack_images(rows))
    return hstack_images(cols)


def draw_fig8(
    series: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
    *,
    size: tuple[int, int] = (640, 360),
    title: str = "pixel error after convergence at tau_k = k/25 (paper Fig. 8)",
) -> np.ndarray:
    """The paper's Fig. 8 as a chart: per series (label, tau (K,), mean_px (K,), max_px (K,)),
    circles = mean error, triangles = max error, linear axes from 0."""
    W, H = int(size[0]), int(size[1])
    img = np.full((H, W, 3), 255, np.uint8)
    left, right, top, bottom = 62, 16, 30, 46 + 18 * len(series)
    vals = [np.asarray(s[3], float) for s in series] + [np.asarray(s[2], float) for s in series]
    vmax = max([float(np.nanmax(v)) for v in vals if np.isfinite(v).any()] + [0.0])
    ymax = _nice_length(vmax * 4) if vmax > 0 else 1.0
    while ymax / 2 > vmax and ymax > 1e-9 and vmax > 0:
        ymax /= 2
    pw, ph = W - left - right, H - top - bottom

    def px(tau: float, e: float) -> np.ndarray:
        return np.array([left + pw * tau, top + ph * (1 - e / ymax)])

    cv2.rectangle(img, (left, top), (left + pw, top + ph), DARK, 1)
    for k in range(5):
        y = ymax * k / 4
        q = px(0, y)
        cv2.line(img, (left - 4, int(q[1])), (left + pw, int(q[1])), (225, 225, 225) if k else DARK, 1)
        cv2.putText(img, f"{y:.3g}", (4, int(q[1]) + 4), _FONT, 0.38, DARK, 1, cv2.LINE_AA)
    for k in range(6):
        q = px(k / 5, 0)
        cv2.line(img, (int(q[0]), top + ph), (int(q[0]), top + ph + 4), DARK, 1)
        cv2.putText(img, f"{k / 5:.1f}", (int(q[0]) - 9, top + ph + 17), _FONT, 0.38, DARK, 1, cv2.LINE_AA)
    cv2.putText(img, "tau", (left + pw // 2 - 8, top + ph + 32), _FONT, 0.42, DARK, 1, cv2.LINE_AA)
    cv2.putText(img, "px", (8, top - 8), _FONT, 0.42, DARK, 1, cv2.LINE_AA)
    _text(img, title, (left, 6), BLACK, 0.45, bg=False)
    palette = [(200, 90, 20), (40, 160, 40), (0, 140, 255), (30, 30, 220), (140, 140, 140)]
    items = []
    for n, (label, tau, mean, mx) in enumerate(series):
        col = COLOURS.get(label, palette[n % len(palette)])
        for t, e1, e2 in zip(np.asarray(tau, float), np.asarray(mean, float), np.asarray(mx, float)):
            if np.isfinite(e1):
                _circle(img, px(t, min(e1, ymax)), col, 3.5, 1)
            if np.isfinite(e2):
                c = px(t, min(e2, ymax))
                tri = np.array([c + [0, -4.5], c + [4, 3], c + [-4, 3]])
                cv2.polylines(img, [np.round(tri * _S).astype(np.int32).reshape(-1, 1, 2)], True, col, 1,
                              cv2.LINE_AA, _SHIFT)
        fin = np.isfinite(np.asarray(mx, float))
        worst = float(np.nanmax(np.asarray(mx, float))) if fin.any() else float("nan")
        items.append((f"{label}: o mean, ^ max (worst {worst:.3g} px)", col, "line"))
    _legend(img, items, (left, top + ph + 38))
    return img


def camera_overlay_figure(
    plans: Mapping[str, object],
    K: np.ndarray,
    *,
    X_obj_0: np.ndarray | None = None,
    edges: Sequence[tuple[int, int]] = (),
    units: str = "m",
    size: tuple[int, int] = (720, 560),
    extra: Sequence[CameraPath] = (),
) -> np.ndarray:
    """All plans' camera-centre paths in one view (like the paper's Fig. 6b, A's line against C's path),
    with frusta at tau = 0, 0.5, 1 and each path's largest deviation from the straight line in the legend.
    ``extra``: more paths to draw (e.g. a simulated plain-IBVS run)."""
    paths = []
    lines = []
    for name, plan in plans.items():
        C, R = plan_camera_path(plan, K)
        paths.append(CameraPath(str(name), C, R, np.asarray(plan.tau), colour=COLOURS.get(str(name), DARK),
                                frame_taus=(0.0, 0.5, 1.0)))
        lines.append(f"{name}: deviation {_len_text(_max_dev(C, C[0], C[-1]), units)}, "
                     f"length {_len_text(float(np.linalg.norm(np.diff(C, axis=0), axis=1).sum()), units)}")
    return draw_camera_paths(paths + list(extra), size=size, title="camera centre paths (frame 0)", X_obj=X_obj_0,
                             edges=edges, K=K, image_size=next(iter(plans.values())).image_size, units=units,
                             lines=lines)


def demo_pictures(result: Mapping[str, object], out_dir) -> list:  # noqa: ANN001
    """Pictures for ``ibvsplan demo``: DIR/plan_<alg>.png (image + camera path), DIR/comparison.png (side by
    side) and DIR/camera_paths.png (all camera paths in one view).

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
