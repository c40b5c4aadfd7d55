"""Seeded synthetic scenes with ground truth (K, poses, 3D points), incl. the paper replica.

Pure numpy.  Frames and conventions:

* ``X_obj`` (m, 3): object points in the object frame, metres.
* ``cMo_0``, ``cMo_1`` (4, 4): object -> camera transforms of the initial (0)
  and goal (1) camera: ``x_c = cMo @ [X_obj, 1]``.
* The paper's relative motion (eq. 2) ``x^0 = R_{0->1} x^1 + t_{0->1}`` is
  ``T_0_from_1 = cMo_0 @ inv(cMo_1)``; then ``G = K R K^-1`` and ``g = K t`` (eq. 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .types import FOV, Camera, Geometry, Margins

__all__ = [
    "Scene",
    "TwoPoses",
    "project",
    "look_at",
    "rotation_from_axis_angle",
    "axis_angle_from_rotation",
    "paper_replica",
    "random_scene",
    "PAPER_MARGINS",
]

#: The paper's reduced field of view (sec. IV): 100 px left, right, top; 50 px at the bottom.
PAPER_MARGINS = Margins(left=100.0, right=100.0, top=100.0, bottom=50.0)


def rotation_from_axis_angle(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vector (3,) [rad] -> rotation matrix (3, 3)."""
    r = np.asarray(rotvec, dtype=np.float64)
    th = float(np.linalg.norm(r))
    if th < 1e-15:
        return np.eye(3)
    k = r / th
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx


def axis_angle_from_rotation(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_from_axis_angle` (angle in [0, pi]); (3, 3) -> (3,)."""
    R = np.asarray(R, dtype=np.float64)
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    th = float(np.arccos(c))
    if th < 1e-12:
        return np.zeros(3)
    if np.pi - th < 1e-6:
        # Near pi the skew part vanishes: take the axis from R + I.
        M = (R + np.eye(3)) / 2
        k = M[:, int(np.argmax(np.diag(M)))]
        return th * k / np.linalg.norm(k)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * np.sin(th))
    return th * w


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, -1.0, 0.0), roll_rad: float = 0.0) -> np.ndarray:
    """cMo (4, 4) of a camera at ``eye`` (object frame, m) whose optical axis (+z) points at ``target``.

    Camera x to the right, y down (image v), as in OpenCV.  ``roll_rad`` then
    rotates the camera about its optical axis.
    """
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float) * -1.0)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R_c_from_o = np.stack([x, y, z])  # rows: camera axes in object coordinates
    R_c_from_o = rotation_from_axis_angle([0.0, 0.0, roll_rad]) @ R_c_from_o
    T = np.eye(4)
    T[:3, :3] = R_c_from_o
    T[:3, 3] = -R_c_from_o @ eye
    return T


def project(K: np.ndarray, cMo: np.ndarray, X_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection (eq. 1) of object points.

    K (3, 3); cMo (..., 4, 4); X_obj (m, 3) -> (p_px (..., m, 2), Z (..., m)) with Z the camera-frame depth.
    """
    cMo = np.asarray(cMo, float)
    Xc = np.einsum("...ij,mj->...mi", cMo[..., :3, :3], X_obj) + cMo[..., None, :3, 3]
    w = np.einsum("ij,...mj->...mi", K, Xc)
    Z = Xc[..., 2]
    return w[..., :2] / w[..., 2:3], Z


class TwoPoses:
    """Mixin for anything with ``cMo_0`` and ``cMo_1`` (4, 4): the paper's relative motion (eq. 2)."""

    cMo_0: np.ndarray
    cMo_1: np.ndarray

    @property
    def T_0_from_1(self) -> np.ndarray:
        """(4, 4): x^0 = R x^1 + t (paper eq. 2)."""
        return self.cMo_0 @ np.linalg.inv(self.cMo_1)

    @property
    def R_0_from_1(self) -> np.ndarray:
        return self.T_0_from_1[:3, :3]

    @property
    def t_0_from_1(self) -> np.ndarray:
        """Goal camera centre in frame 0 (metres)."""
        return self.T_0_from_1[:3, 3]


@dataclass(frozen=True)
class Scene(TwoPoses):
    """A two-view scene with full ground truth.

    Attributes: K (3, 3), image_size (w, h), X_obj (m, 3) metres, cMo_0 / cMo_1 (4, 4),
    margins (the scene's recommended safety margins), fov (explicit FOV or None = image),
    edges (pairs of point indices to draw the object), name, info.
    """

    K: np.ndarray
    image_size: tuple[int, int]
    X_obj: np.ndarray
    cMo_0: np.ndarray
    cMo_1: np.ndarray
    margins: Margins = field(default_factory=Margins)
    fov: FOV | None = None
    edges: tuple[tuple[int, int], ...] = ()
    name: str = "scene"
    info: Mapping[str, Any] = field(default_factory=dict)

    @property
    def rotation_deg(self) -> float:
        return float(np.degrees(np.linalg.norm(axis_angle_from_rotation(self.R_0_from_1))))

    @property
    def distance_m(self) -> float:
        return float(np.linalg.norm(self.t_0_from_1))

    def views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p0_px, Z0, p1_px, Z1) in metres of depth."""
        p0, Z0 = project(self.K, self.cMo_0, self.X_obj)
        p1, Z1 = project(self.K, self.cMo_1, self.X_obj)
        return p0, Z0, p1, Z1

    def geometry(self, zeta: float = 1.0, G_scale: float = 1.0) -> Geometry:
        """Exact geometry (eq. 3) with depths and g multiplied by ``zeta`` and G by ``G_scale``."""
        p0, Z0, p1, Z1 = self.views()
        G = self.K @ self.R_0_from_1 @ np.linalg.inv(self.K)
        g = self.K @ self.t_0_from_1
        return Geometry(
            p0_px=p0,
            p1_px=p1,
            Z0_rel=zeta * Z0,
            Z1_rel=zeta * Z1,
            G_0_from_1=G_scale * G,
            g_0_from_1=zeta * g,
            image_size=self.image_size,
            fov=self.fov,
            camera=Camera(self.K),  # a bare K (the file keeps only K)
            meta={"source": f"synthetic:{self.name}", "zeta": float(zeta)},
        )


def _paper_object() -> tuple[np.ndarray, tuple[tuple[int, int], ...]]:
    # A machined piece: a 16 x 10 cm plate with a 8 x 5 cm block raised 5 cm (two planes, 8 corners).
    outer = [(-0.08, -0.05, 0.0), (0.08, -0.05, 0.0), (0.08, 0.05, 0.0), (-0.08, 0.05, 0.0)]
    inner = [(-0.04, -0.025, -0.05), (0.04, -0.025, -0.05), (0.04, 0.025, -0.05), (-0.04, 0.025, -0.05)]
    edges = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4))
    return np.array(outer + inner), edges


def paper_replica() -> Scene:
    """The paper's experiment (sec. IV), reconstructed: 8 corners of two rectangles in two planes,
    camera poses ~26 cm and ~134 deg apart, 640x480 camera, FOV reduced by 50 px at the bottom and
    100 px on the other sides.  Algorithm A leaves the reduced FOV on this scene."""
    X, edges = _paper_object()
    W, H = 640, 480
    K = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
    cMo_0 = look_at([0.05, -0.04, -0.50], [0.0, 0.0, 0.0], roll_rad=np.radians(-10.0))
    cMo_1 = look_at([-0.10, 0.16, -0.40], [0.0, 0.0, 0.0], roll_rad=np.radians(119.0))
    return Scene(K=K, image_size=(W, H), X_obj=X, cMo_0=cMo_0, cMo_1=cMo_1, margins=PAPER_MARGINS,
                 edges=edges, name="paper_replica")


def random_scene(seed: int, m: int = 8, image_size: tuple[int, int] = (640, 480), max_rotation_deg: float = 120.0,
                 margin_px: float = 20.0, planar: bool = False, max_tries: int = 1000) -> Scene:
    """A random seeded scene whose m points are visible (inside ``margin_px``) in both views.

    Points fill a box of about 0.2 m around the object origin (a plane if ``planar``); cameras look at
    it from 0.4 - 0.9 m with a random roll, relative rotation up to ``max_rotation_deg``.
    """
    rng = np.random.default_rng(seed)
    W, H = image_size
    for _ in range(max_tries):
        f = rng.uniform(0.8, 1.5) * W
        K = np.array([[f, 0, W / 2 + rng.uniform(-20, 20)], [0, f * rng.uniform(0.97, 1.03), H / 2 + rng.uniform(-20, 20)], [0, 0, 1.0]])
        X = rng.uniform(-0.1, 0.1, size=(m, 3))
        if planar:
            X[:, 2] = 0.0
        poses = []
        for _k in range(2):
            d = rng.uniform(0.4, 0.9)
            direction = rng.normal(size=3)
            direction[2] = -abs(direction[2]) - 1.0
            eye = d * direction / np.linalg.norm(direction)
            poses.append(look_at(eye, rng.uniform(-0.03, 0.03, 3), roll_rad=rng.uniform(-np.pi, np.pi)))
        sc = Scene(K=K, image_size=(W, H), X_obj=X, cMo_0=poses[0], cMo_1=poses[1],
                   margins=Margins.parse(margin_px), name=f"random_{seed}")
        if sc.rotation_deg > max_rotation_deg:
            continue
        fov = FOV.from_image_size(W, H).shrink(sc.margins)
        p0, Z0, p1, Z1 = sc.views()
        if (Z0 > 0.05).all() and (Z1 > 0.05).all() and fov.contains(p0).all() and fov.contains(p1).all():
            return sc
    raise RuntimeError(f"random_scene(seed={seed}) found no visible configuration")  # pragma: no cover
