"""Leaf helpers of the estimation stages: small projective-geometry functions on pixel arrays.

Every route and stage may import this module; it imports no other module of ``ibvsplan`` (numpy only at
module level; :func:`spread_fraction` imports cv2 when called), so it closes no import circle.  Points are
(n, 2) rows of pixels (OpenCV convention), homogeneous points (n, 3).
"""

from __future__ import annotations

import numpy as np

__all__ = ["rotation_angle_deg", "homog", "skew", "sampson_px", "transfer", "translation_effect_px",
           "spread_fraction"]


def rotation_angle_deg(R: np.ndarray) -> float:
    """Rotation angle (deg) of a rotation R (3, 3), or of G = K R K^-1 (similar to R: same trace)."""
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def homog(p: np.ndarray) -> np.ndarray:
    """(n, 2) pixels -> (n, 3) homogeneous [u, v, 1]."""
    p = np.asarray(p, np.float64).reshape(-1, 2)
    return np.hstack([p, np.ones((p.shape[0], 1))])


def skew(v: np.ndarray) -> np.ndarray:
    """[v]_x (3, 3): ``skew(a) @ b == cross(a, b)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def sampson_px(F: np.ndarray, p0_px: np.ndarray, p1_px: np.ndarray) -> np.ndarray:
    """Signed Sampson distance (px, first-order geometric error, H&Z eq. 11.9) of ``p0^T F p1 = 0``; (n,)."""
    x0, x1 = homog(p0_px), homog(p1_px)
    Fx1 = x1 @ F.T          # lines in image 0
    Ftx0 = x0 @ F           # lines in image 1
    r = np.einsum("ij,ij->i", x0, Fx1)
    den = Fx1[:, 0] ** 2 + Fx1[:, 1] ** 2 + Ftx0[:, 0] ** 2 + Ftx0[:, 1] ** 2
    return r / np.sqrt(np.maximum(den, 1e-300))


def transfer(H: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The pixels ``p`` (n, 2) mapped by the homography ``H`` (3, 3): pi(H [u, v, 1]), (n, 2)."""
    q = homog(p) @ H.T
    return q[:, :2] / q[:, 2:3]


def translation_effect_px(G: np.ndarray, g: np.ndarray, p1: np.ndarray, Z1: np.ndarray) -> np.ndarray:
    """How far (px) the translation moves each point beyond the rotation: |pi(G Z1 p1 + g) - pi(G p1)| (n,)
    (eq. 3 with and without g; inf where a point goes to infinity)."""
    w_rot = homog(p1) @ G.T
    w = w_rot * Z1[:, None] + g
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.linalg.norm(w[:, :2] / w[:, 2:3] - w_rot[:, :2] / w_rot[:, 2:3], axis=1)
    return np.nan_to_num(d, nan=np.inf)


def spread_fraction(p_px: np.ndarray, image_size: tuple[int, int]) -> float:
    """Area of the convex hull of the points ``p_px`` (n, 2) as a fraction of the image area (w, h)."""
    import cv2

    if p_px.shape[0] < 3:
        return 0.0
    hull = cv2.convexHull(p_px.astype(np.float32))
    return float(cv2.contourArea(hull)) / float(image_size[0] * image_size[1])
