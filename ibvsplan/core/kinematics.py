"""What a controller consumes from a plan: sampling at any time, normalised coordinates, other pixels, poses.

Pure numpy (no I/O).  Conventions as in :mod:`ibvsplan.types`; "clock" = the variable of a plan's rates:
t (seconds) when the plan has a duration, tau otherwise (:attr:`ibvsplan.types.Plan.clock`).

* :func:`sample_plan` (``Plan.sample``; lives in :mod:`.sampling`, re-exported here): s*(t), ds*/dt and Z
  at any times, exact at the plan's samples, cubic Hermite in between (the rates are exact derivatives, so
  the interpolant is C^1 and its error is O(h^4), ~1e-7 px at 101 samples on the paper replica).
* :func:`with_normalized`: ViSP's normalised coordinates ``[x, y, 1] = K^-1 [u, v, 1]`` of the undistorted
  (pinhole) pixels, and their rates ``K^-1 [u', v', 0]``.
* :func:`remap_pixels`: the plan in other pixels ``q = f(p)`` (e.g. re-distorted raw pixels), rates by the
  chain rule ``q' = J_f p'``, ``q'' = J_f p'' + H_f[p', p']`` with directional central differences of f.
* :func:`camera_frames` / :func:`camera_poses`: the planned camera pose of every sample in frame 0
  (translation up to zeta), from eq. (3): ``C(tau) = K^-1 g(tau)``, ``R(tau) = K^-1 G(tau) K``; the one
  source of the TUM camera path and of the camera-path pictures (:mod:`ibvsplan.viz.figures`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from ..errors import GeometryError, InputError
from ..types import Camera, Geometry, Plan
from .sampling import PlanSample, hermite, sample_plan  # re-exported: Plan.sample's home is core/sampling.py

__all__ = ["PlanSample", "sample_plan", "hermite", "with_normalized", "remap_pixels", "camera_frames",
           "camera_poses", "quaternions_from_rotations", "nearest_rotations", "known_K"]


def with_normalized(plan: Plan, K: np.ndarray) -> Plan:
    """The plan with ``xy_n = K^-1 [u, v, 1]`` (and ``xy_dot_n``) of its pixels, which must be the undistorted
    (pinhole) pixels the plan was made in; K (3, 3), skew allowed."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or abs(np.linalg.det(K)) < 1e-12:
        raise GeometryError("K must be a finite, regular 3x3 matrix")
    Ki = np.linalg.inv(K)
    A = Ki[:2, :2] / Ki[2, 2]
    c = Ki[:2, 2] / Ki[2, 2]
    xy = plan.p_px @ A.T + c
    xy_dot = plan.p_dot_px @ A.T if plan.p_dot_px is not None else None
    return dataclasses.replace(plan, xy_n=xy, xy_dot_n=xy_dot, info={**plan.info, "normalized_K": K})


#: step (px) of the directional central differences in :func:`remap_pixels`
REMAP_STEP_PX = 1e-2


def remap_pixels(plan: Plan, f: Callable[[np.ndarray], np.ndarray], **changes: Any) -> Plan:
    """The plan with pixels ``q = f(p)`` (f maps (..., 2) px to (..., 2) px, smooth) and rates of q.

    ``q' = J_f p'`` and ``q'' = J_f p'' + H_f[p', p']``, with central differences of f along p' and p''
    (step ``REMAP_STEP_PX``: error ~1e-8 relative, far below the pixel rounding of the files).  Depth,
    normalised coordinates, G, g and the FOV are unchanged.  ``changes`` are passed to ``dataclasses.replace``.
    """
    p = plan.p_px
    q = np.asarray(f(p), dtype=np.float64)
    new: dict[str, Any] = {"p_px": q}
    h = REMAP_STEP_PX

    def along(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        e = np.divide(d, n, out=np.zeros_like(d), where=n > 0)
        return np.asarray(f(p + h * e), np.float64), np.asarray(f(p - h * e), np.float64), n

    if plan.p_dot_px is not None:
        fp, fm, n = along(plan.p_dot_px)
        new["p_dot_px"] = (fp - fm) * (n / (2.0 * h))
        if plan.p_ddot_px is not None:
            curv = (fp - 2.0 * q + fm) * (n * n / (h * h))
            gp, gm, n2 = along(plan.p_ddot_px)
            new["p_ddot_px"] = (gp - gm) * (n2 / (2.0 * h)) + curv
    new.update(changes)
    return dataclasses.replace(plan, **new)


def nearest_rotations(M: np.ndarray) -> np.ndarray:
    """The rotation nearest to each (..., 3, 3) matrix (SVD, det +1)."""
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def quaternions_from_rotations(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[qx, qy, qz, qw]`` (T, 4) of rotations R (T, 3, 3), continuous in sign along T,
    the first with qw >= 0 (Shepperd's method: the largest of the four squared components is pivot)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R, axis1=-2, axis2=-1)
    d = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2], tr], axis=1)
    k = np.argmax(d, axis=1)
    q = np.empty((R.shape[0], 4))
    for piv in range(4):
        sel = k == piv
        if not sel.any():
            continue
        r = R[sel]
        if piv == 3:
            w = 0.5 * np.sqrt(1.0 + tr[sel])
            q[sel] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / (4 * w), (r[:, 0, 2] - r[:, 2, 0]) / (4 * w),
                               (r[:, 1, 0] - r[:, 0, 1]) / (4 * w), w], axis=1)
        else:
            i, j, l = piv, (piv + 1) % 3, (piv + 2) % 3
            a = 0.5 * np.sqrt(1.0 + r[:, i, i] - r[:, j, j] - r[:, l, l])
            v = np.empty((r.shape[0], 4))
            v[:, i] = a
            v[:, j] = (r[:, j, i] + r[:, i, j]) / (4 * a)
            v[:, l] = (r[:, l, i] + r[:, i, l]) / (4 * a)
            v[:, 3] = (r[:, l, j] - r[:, j, l]) / (4 * a)
            q[sel] = v
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    if q.shape[0]:
        if q[0, 3] < 0:
            q[0] = -q[0]
        flips = np.cumsum(np.r_[False, (q[1:] * q[:-1]).sum(axis=1) < 0]) % 2 == 1
        q[flips] = -q[flips]
    return q


def camera_frames(plan: Plan, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(C (T, 3), R (T, 3, 3)): the planned camera of every sample in frame 0 (the initial camera): its centre
    ``C = K^-1 g(tau)`` (up to the geometry's zeta) and orientation ``R_0_from_tau = K^-1 G(tau) K`` (eq. 3).

    G(tau) has any non-zero scale and sign: ``K^-1 G K`` is divided by the real cube root of its determinant
    (det 1) and projected onto SO(3) (the nearest rotation: estimated G is only similar to a rotation)."""
    K = np.asarray(K, dtype=np.float64)
    Ki = np.linalg.inv(K)
    C = plan.g_0_from_tau @ Ki.T
    M = Ki @ plan.G_0_from_tau @ K
    M = M / np.cbrt(np.linalg.det(M))[:, None, None]
    return C, nearest_rotations(M)


def camera_poses(plan: Plan, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(C (T, 3), q (T, 4)): :func:`camera_frames` with the orientation as a unit quaternion
    ``[qx, qy, qz, qw]`` (sign-continuous, :func:`quaternions_from_rotations`)."""
    C, R = camera_frames(plan, K)
    return C, quaternions_from_rotations(R)


def known_K(source: Geometry | Camera | None, need: str) -> np.ndarray:
    """The intrinsics K (3, 3) of a geometry's camera (or of a camera; None: no camera) for an output that
    needs them (``need``: e.g. ``"--normalized"``).

    Raises InputError when there is no camera, or when its K is only the coarse guess the estimation falls
    back to (``camera.source == "coarse-guess"``: focal self-calibration failed): normalised coordinates or
    camera poses from a guessed focal length would look exact and be wrong.
    """
    camera = source.camera if isinstance(source, Geometry) else source
    if camera is None:
        raise InputError(f"{need} needs the camera intrinsics K, and the geometry has none",
                         hint="add K: [[fx, s, cx], [0, fy, cy], [0, 0, 1]] to the geometry file, or plan from "
                              "images/a bag with --camera FILE, --focal PX or a bag's CameraInfo")
    if camera.source == "coarse-guess":
        raise InputError(f"{need} needs the camera intrinsics K, but this K is only a coarse guess "
                         "(focal self-calibration failed)", hint="give --camera FILE or --focal PX")
    return np.asarray(camera.K, dtype=np.float64)
