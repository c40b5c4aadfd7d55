"""OpenCV's lens distortion model in numpy: distort, undistort, and the valid undistorted field of view.

The planner works in *ideal* (undistorted, pinhole) pixels, where the paper's G = K R K^-1 holds; a robot's
controller measures *raw* pixels.  This module maps between the two without cv2 (``plan --geometry`` must not
import it), with the model of ``cv::projectPoints`` (coefficients in OpenCV order, 4, 5, 8, 12 or 14 of them)::

    r2 = x^2 + y^2
    x' = x (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3) + 2 p1 x y + p2 (r2 + 2 x^2) + s1 r2 + s2 r2^2
    y' = y (...)                          / (...)                          + p1 (r2 + 2 y^2) + 2 p2 x y + s3 r2 + s4 r2^2
    [x'', y''] = tilt(tau_x, tau_y) applied to [x', y', 1]   (Scheimpflug sensor)
    u = K [x'', y'', 1]

with (x, y) = K^-1 [u_ideal, v_ideal, 1].  A calibrated polynomial is only a valid lens model where it is
one-to-one: strong barrel coefficients fold over (the distorted radius r' (r) reaches a maximum and
decreases), and raw pixels beyond the fold are the image of no ray of the model.  :func:`undistort_px`
therefore reports, per point, whether its inversion converged *on the valid sheet* (Jacobian determinant
> 0 on the way from the centre); callers drop the others instead of receiving NaN or a wrong point.

:func:`ideal_rect` gives the largest axis-aligned ideal rectangle whose re-distortion stays inside a raw
rectangle (the sensor, or the sensor shrunk by the safety margins): a plan kept inside it in ideal pixels
keeps the margins in the raw pixels that are written.

The camera itself is :class:`ibvsplan.types.Camera` (K, dist, image_size, source); its lens methods
(``distort_px``, ``undistort_px``, ``on_valid_sheet``, ``ideal_fov``) call the functions here, on its K and
dist arrays.  This module is a leaf (numpy and :mod:`ibvsplan.errors` only) so that ``types.py`` may import
it; rectangles are ``(u_min, u_max, v_min, v_max)`` tuples here (``FOV`` lives in ``types.py``).
:func:`raw_output_camera` reads a geometry's typed ``pixels`` / ``output_pixels`` / ``camera``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..errors import GeometryError

__all__ = ["distort_normalized", "undistort_normalized", "jacobian_det", "normalize_px", "to_px", "distort_px",
           "undistort_px", "on_valid_sheet_px", "ideal_rect", "raw_output_camera", "N_COEFFS"]

Rect = tuple[float, float, float, float]  # (u_min, u_max, v_min, v_max) px

#: distortion vector lengths OpenCV accepts (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tau_x tau_y]]]]).
N_COEFFS = (4, 5, 8, 12, 14)
#: an undistorted point is accepted when it re-distorts within this many pixels of the raw point.
UNDISTORT_TOL_PX = 1e-9
#: the ideal FOV keeps its re-distorted border this far inside the raw rectangle (covers sampling).
FOV_SAFETY_PX = 1e-3
_BORDER_SAMPLES = 256  # per side
_BISECTIONS = 30


def _coeffs(dist) -> np.ndarray:
    d = np.asarray(dist, dtype=np.float64).ravel()
    if d.size not in N_COEFFS:
        raise GeometryError(f"{d.size} distortion coefficients (OpenCV takes 4, 5, 8, 12 or 14)")
    return np.concatenate([d, np.zeros(14 - d.size)])


def _tilt(tau_x: float, tau_y: float) -> np.ndarray:
    """cv::detail::computeTiltProjectionMatrix (3, 3)."""
    cx, sx, cy, sy = np.cos(tau_x), np.sin(tau_x), np.cos(tau_y), np.sin(tau_y)
    rot_x = np.array([[1, 0, 0], [0, cx, sx], [0, -sx, cx]])
    rot_y = np.array([[cy, 0, -sy], [0, 1, 0], [sy, 0, cy]])
    rxy = rot_y @ rot_x
    proj_z = np.array([[rxy[2, 2], 0, -rxy[0, 2]], [0, rxy[2, 2], -rxy[1, 2]], [0, 0, 1]])
    return proj_z @ rxy


def distort_normalized(xy: np.ndarray, dist) -> np.ndarray:
    """Ideal normalised coordinates (..., 2) -> distorted normalised coordinates (..., 2) (model above).

    Plain arithmetic only, so it also runs on complex arrays (the complex-step Jacobian below)."""
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tx, ty = _coeffs(dist)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    r4 = r2 * r2
    radial = 1 + k1 * r2 + k2 * r4 + k3 * r4 * r2
    if k4 or k5 or k6:  # (terms with zero coefficients are skipped: this runs on every pixel of a render)
        radial = radial / (1 + k4 * r2 + k5 * r4 + k6 * r4 * r2)
    xd, yd = x * radial, y * radial
    if p1 or p2:
        xy2 = 2 * x * y
        xd = xd + p1 * xy2 + p2 * (r2 + 2 * x * x)
        yd = yd + p1 * (r2 + 2 * y * y) + p2 * xy2
    if s1 or s2 or s3 or s4:
        xd = xd + s1 * r2 + s2 * r4
        yd = yd + s3 * r2 + s4 * r4
    if tx or ty:
        T = _tilt(tx, ty)
        w = T[2, 0] * xd + T[2, 1] * yd + T[2, 2]
        xd, yd = (T[0, 0] * xd + T[0, 1] * yd + T[0, 2]) / w, (T[1, 0] * xd + T[1, 1] * yd + T[1, 2]) / w
    return np.stack([xd, yd], axis=-1)


def _jacobian(xy: np.ndarray, dist) -> tuple[np.ndarray, np.ndarray]:
    """(distorted (n, 2), Jacobian d distorted / d ideal (n, 2, 2)) by the complex step (exact to rounding)."""
    h = 1e-30
    jx = distort_normalized(xy + np.array([1j * h, 0]), dist)
    jy = distort_normalized(xy + np.array([0, 1j * h]), dist)
    J = np.stack([jx.imag / h, jy.imag / h], axis=-1)
    return jx.real, J


def jacobian_det(xy: np.ndarray, dist) -> np.ndarray:
    """det(d distorted / d ideal) at ideal normalised points (n, 2); <= 0 where the model folds over."""
    with np.errstate(all="ignore"):
        _, J = _jacobian(np.asarray(xy, np.float64).reshape(-1, 2), dist)
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    return np.where(np.isfinite(det), det, -1.0)


def _on_valid_sheet(xy: np.ndarray, dist) -> np.ndarray:
    """(n,) True where the Jacobian determinant is > 0 at ``xy`` and on the segment from the centre to it
    (the model is one-to-one there: not beyond a fold, not past a pole of the rational model).

    Points inside the disc where a polar grid shows det > 0 pass at once; the others are checked on their
    own segment (a render undistorts every pixel: this keeps it fast)."""
    n = xy.shape[0]
    out = np.zeros(n, bool)
    if n == 0:
        return out
    rad = np.linalg.norm(xy, axis=1)
    r_top = float(rad.max())
    radii = np.linspace(0.0, r_top, 200)[1:]
    ang = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    grid = (radii[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)[None]).reshape(-1, 2)
    bad = ~(jacobian_det(grid, dist).reshape(radii.size, ang.size) > 0).all(axis=1)
    r_safe = float(radii[np.argmax(bad)] - radii[0]) if bad.any() else r_top
    out[rad <= r_safe] = True
    rest = np.flatnonzero(rad > r_safe)
    if rest.size:
        ts = np.array([0.25, 0.5, 0.75, 0.9, 0.97, 1.0])
        pts = (ts[:, None, None] * xy[rest][None, :, :]).reshape(-1, 2)
        out[rest] = (jacobian_det(pts, dist).reshape(ts.size, rest.size) > 0).all(axis=0)
    return out


def undistort_normalized(xy_d: np.ndarray, dist, tol: float = 1e-12, max_iter: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Distorted normalised coordinates (n, 2) -> (ideal (n, 2), ok (n,) bool).

    Damped Newton from x = x_d (the radial map is monotone on the valid sheet, so this start converges
    for barrel and pincushion alike).  ``ok`` = converged to |distort(x) - x_d| <= ``tol`` on the valid
    sheet; the other rows hold NaN."""
    xd = np.asarray(xy_d, dtype=np.float64).reshape(-1, 2)
    x = xd.copy()
    done = np.zeros(xd.shape[0], bool)
    with np.errstate(all="ignore"):
        f = distort_normalized(x, dist)
        res = np.linalg.norm(f - xd, axis=1)
        for _ in range(max_iter):
            done |= res <= tol
            act = np.flatnonzero(~done & np.isfinite(res))
            if act.size == 0:
                break
            fa, J = _jacobian(x[act], dist)
            det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
            r = fa - xd[act]
            # 2x2 solve by the adjugate (vectorised); a singular J makes the step non-finite -> not ok
            step = np.stack([J[:, 1, 1] * r[:, 0] - J[:, 0, 1] * r[:, 1], -J[:, 1, 0] * r[:, 0] + J[:, 0, 0] * r[:, 1]], 1) / det[:, None]
            accepted = np.zeros(act.size, bool)
            new_x, best = x[act].copy(), res[act].copy()
            lam = 1.0
            for _ in range(8):  # backtracking: take the first step length that lowers the residual
                todo = np.flatnonzero(~accepted)
                if todo.size == 0:
                    break
                cand = x[act[todo]] - lam * step[todo]
                rc = np.linalg.norm(distort_normalized(cand, dist) - xd[act[todo]], axis=1)
                take = np.isfinite(rc) & (rc < best[todo])
                new_x[todo[take]], best[todo[take]] = cand[take], rc[take]
                accepted[todo[take]] = True
                lam *= 0.5
            x[act] = new_x
            res[act] = np.where(accepted, best, np.inf)  # no descent: give up on this point
        done |= res <= tol
    ok = done & np.isfinite(x).all(axis=1)
    ok[ok] = _on_valid_sheet(x[ok], dist)
    x[~ok] = np.nan
    return x, ok


# ---------------------------------------------------------------------------------------------- pixels
def normalize_px(K: np.ndarray, p_px: np.ndarray) -> np.ndarray:
    """Pixels (..., 2) -> normalised image coordinates K^-1 [u, v, 1] (..., 2) (no distortion handling)."""
    p = np.asarray(p_px, dtype=np.float64)
    Ki = np.linalg.inv(K)
    return p @ Ki[:2, :2].T + Ki[:2, 2]


def to_px(K: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Normalised image coordinates (..., 2) -> pixels K [x, y, 1] (..., 2)."""
    return xy @ K[:2, :2].T + K[:2, 2]


def distort_px(K: np.ndarray, dist: np.ndarray, p_px: np.ndarray) -> np.ndarray:
    """Ideal pixels (..., 2) -> raw pixels (..., 2) (K (3, 3) with K[2, 2] = 1; dist in OpenCV order)."""
    p = np.asarray(p_px, dtype=np.float64)
    with np.errstate(all="ignore"):
        return to_px(K, distort_normalized(normalize_px(K, p), dist))


def on_valid_sheet_px(K: np.ndarray, dist: np.ndarray, p_px: np.ndarray) -> np.ndarray:
    """(n,) True for ideal pixels (n, 2) on the one-to-one part of the model (not beyond a fold)."""
    return _on_valid_sheet(normalize_px(K, np.asarray(p_px, dtype=np.float64).reshape(-1, 2)), dist)


def undistort_px(K: np.ndarray, dist: np.ndarray, p_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raw pixels (n, 2) -> (ideal pixels (n, 2), ok (n,)); rows not ok (no valid inverse) are NaN."""
    p = np.asarray(p_px, dtype=np.float64).reshape(-1, 2)
    tol = UNDISTORT_TOL_PX / max(K[0, 0], K[1, 1])
    xy, ok = undistort_normalized(normalize_px(K, p), dist, tol=tol)
    return to_px(K, xy), ok


# ---------------------------------------------------------------------------------------------- rectangles
def _clearance(r: Rect, q: np.ndarray) -> np.ndarray:
    """Signed distance (px) of points q (n, 2) to the border of the rectangle r (as ``FOV.clearance``)."""
    u, v = q[..., 0], q[..., 1]
    return np.minimum(np.minimum(u - r[0], r[1] - u), np.minimum(v - r[2], r[3] - v))


def _feasible(K: np.ndarray, dist: np.ndarray, r: Rect, raw: Rect) -> bool:
    """Does the ideal rectangle ``r`` lie on the valid sheet and re-distort inside ``raw`` (minus safety)?"""
    u0, u1, v0, v1 = r
    if not (u0 < u1 and v0 < v1):
        return False
    n = _BORDER_SAMPLES
    su, sv = np.linspace(u0, u1, n), np.linspace(v0, v1, n)
    gu, gv = np.meshgrid(np.linspace(u0, u1, 9), np.linspace(v0, v1, 9))
    pts = np.concatenate([np.c_[su, np.full(n, v0)], np.c_[su, np.full(n, v1)], np.c_[np.full(n, u0), sv],
                          np.c_[np.full(n, u1), sv], np.c_[gu.ravel(), gv.ravel()]])
    xy = normalize_px(K, pts)
    if not (jacobian_det(xy, dist) > 0).all():
        return False
    q = distort_px(K, dist, pts)
    return bool(np.all(np.isfinite(q)) and _clearance(raw, q).min() >= FOV_SAFETY_PX)


def _inner_extents(K: np.ndarray, dist: np.ndarray, raw: Rect) -> Rect:
    """The innermost undistorted extent of each side of ``raw`` (samples beyond a fold dropped)."""
    n, e = _BORDER_SAMPLES, 2 * FOV_SAFETY_PX
    u0, u1, v0, v1 = raw[0] + e, raw[1] - e, raw[2] + e, raw[3] - e
    su, sv = np.linspace(u0, u1, n), np.linspace(v0, v1, n)
    sides = [np.c_[np.full(n, u0), sv], np.c_[np.full(n, u1), sv], np.c_[su, np.full(n, v0)], np.c_[su, np.full(n, v1)]]
    ext = []
    for k, s in enumerate(sides):
        q, ok = undistort_px(K, dist, s)
        if not ok.any():
            raise GeometryError(f"no point of the {('left', 'right', 'top', 'bottom')[k]} border of the raw field of view "
                                f"u [{raw[0]:g}, {raw[1]:g}], v [{raw[2]:g}, {raw[3]:g}] undistorts: the "
                                "distortion coefficients fold over inside it", hint="check the distortion coefficients")
        c = q[ok, 0] if k < 2 else q[ok, 1]
        ext.append(float(c.max()) if k in (0, 2) else float(c.min()))
    return (ext[0], ext[1], ext[2], ext[3])


def ideal_rect(K: np.ndarray, dist: np.ndarray, raw: Rect) -> Rect:
    """Largest axis-aligned ideal rectangle whose re-distortion lies inside the raw rectangle ``raw``, on the
    valid sheet of the model (``Camera.ideal_fov``).  GeometryError if there is none.

    Start from the innermost undistorted extent of each side of ``raw`` (border samples that do not
    undistort are dropped: beyond a fold); if that rectangle does not fit (its corners pass a fold), shrink
    it uniformly about its centre to the largest fit (bisection), then push each side back out as far as
    it fits.  Nested rectangles fit whenever a larger one does, so each bisection is exact to 1e-9 of
    the rectangle; the result is deterministic."""
    r0 = _inner_extents(K, dist, raw)
    if _feasible(K, dist, r0, raw):
        return r0
    cu, cv = 0.5 * (r0[0] + r0[1]), 0.5 * (r0[2] + r0[3])

    def scaled(s):
        return (cu + s * (r0[0] - cu), cu + s * (r0[1] - cu), cv + s * (r0[2] - cv), cv + s * (r0[3] - cv))

    lo, hi = 0.0, 1.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _feasible(K, dist, scaled(mid), raw) else (lo, mid)
    if lo <= 0.0:
        raise GeometryError(f"no part of the raw field of view u [{raw[0]:g}, {raw[1]:g}], v [{raw[2]:g}, {raw[3]:g}] "
                            "is imaged by the lens model", hint="check the distortion coefficients, or use a smaller --margin")
    r = list(scaled(lo))
    for _ in range(2):  # push each side back out towards its start extent
        for k in range(4):
            a, b = r[k], r0[k]
            for _ in range(_BISECTIONS):
                mid = 0.5 * (a + b)
                trial = list(r)
                trial[k] = mid
                if _feasible(K, dist, (trial[0], trial[1], trial[2], trial[3]), raw):
                    a = mid
                else:
                    b = mid
            r[k] = a
    return (r[0], r[1], r[2], r[3])


# ---------------------------------------------------------------------------------------------- geometry
def raw_output_camera(geometry: Any) -> Any:
    """The camera (a :class:`ibvsplan.types.Camera` with distortion and an image size) of a geometry planned
    in undistorted pixels whose plans are written in raw pixels (``geometry.pixels == "undistorted"``,
    ``geometry.output_pixels`` ``"raw"`` or unstated), else None (raw geometry, undistorted output asked
    for, or a camera without distortion).  GeometryError when such a geometry has no camera.

    The camera's image size defaults to the geometry's (the sensor the raw pixels live on)."""
    if geometry.pixels != "undistorted" or (geometry.output_pixels or "raw") != "raw":
        return None
    cam = geometry.camera
    if cam is None:
        raise GeometryError("the camera (K, dist, image_size) is missing from a geometry in undistorted pixels",
                            hint="re-run ibvsplan estimate, or set pixels: raw")
    if not cam.has_distortion:
        return None
    return cam if cam.image_size is not None else dataclasses.replace(cam, image_size=geometry.image_size)
