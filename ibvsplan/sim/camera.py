"""Simulated eye-in-hand pinhole camera and rigid-motion helpers (numpy only, no I/O).

Conventions
-----------
* A pose is ``cMo`` (4, 4): object (world) coordinates -> camera coordinates,
  ``x^c = R x^o + t``.  The camera frame is OpenCV's: x right, y down, z along the
  optical axis.
* A camera twist ``xi = [v, omega]`` (6,) is expressed in the *current* camera
  frame (m/s, rad/s), as in Chaumette & Hutchinson's interaction matrix.  Over a
  step ``dt`` the camera frame moves by ``exp(xi dt)``, so
  ``cMo <- exp(-xi dt) @ cMo`` (:func:`integrate_twist`).
* Frame 0 is the initial camera.  :meth:`SimWorld.centre_0` gives camera centres
  in frame 0 coordinates, the frame the paper draws camera paths in (Fig. 6b).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import GeometryError
from ..types import FOV, Camera, Geometry, Margins

__all__ = [
    "skew",
    "se3_exp",
    "integrate_twist",
    "invert_pose",
    "pose",
    "SimWorld",
    "world_from_scene",
    "world_from_geometry",
    "perturb_depths",
]


def skew(w: np.ndarray) -> np.ndarray:
    """[w]x (3, 3) with [w]x a = w x a."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """Exponential map of a twist ``xi = [v, omega]`` (6,) -> homogeneous transform (4, 4)."""
    xi = np.asarray(xi, dtype=np.float64)
    v, w = xi[:3], xi[3:]
    th = float(np.linalg.norm(w))
    W = skew(w)
    W2 = W @ W
    if th < 1e-8:
        # Taylor expansion: R = I + W + W^2/2, V = I + W/2 + W^2/6
        R = np.eye(3) + W + 0.5 * W2
        V = np.eye(3) + 0.5 * W + W2 / 6.0
    else:
        a = np.sin(th) / th
        b = (1.0 - np.cos(th)) / th**2
        c = (th - np.sin(th)) / th**3
        R = np.eye(3) + a * W + b * W2
        V = np.eye(3) + b * W + c * W2
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = V @ v
    return T


def integrate_twist(cMo: np.ndarray, xi: np.ndarray, dt: float) -> np.ndarray:
    """New pose after the camera moved with twist ``xi`` (camera frame) for ``dt`` seconds."""
    return se3_exp(-np.asarray(xi, dtype=np.float64) * dt) @ cMo


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (..., 4, 4)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


@dataclass(frozen=True)
class SimWorld:
    """A rigid object seen by a pinhole camera: everything the simulator needs.

    Attributes
    ----------
    K : (3, 3) intrinsics (pixels, OpenCV origin).
    X_obj : (m, 3) object points (world units: metres for synthetic scenes, the
        geometry's zeta-scaled units for a geometry file).
    cMo_0, cMo_1 : (4, 4) initial and goal camera poses.
    image_size : (width, height).
    fov_full : the sensor (or the geometry's explicit FOV).
    margins : the safety margins of the plan/scene (for the reduced FOV).
    edges : point index pairs (drawing only).
    units : "m" or "zeta" (the length unit of X_obj and of camera paths).
    """

    K: np.ndarray
    X_obj: np.ndarray
    cMo_0: np.ndarray
    cMo_1: np.ndarray
    image_size: tuple[int, int]
    fov_full: FOV
    margins: Margins = field(default_factory=Margins)
    edges: tuple[tuple[int, int], ...] = ()
    units: str = "m"
    name: str = "world"

    @property
    def m(self) -> int:
        return int(self.X_obj.shape[0])

    @property
    def fov(self) -> FOV:
        """The margin-reduced FOV."""
        return self.fov_full.shrink(self.margins)

    @property
    def K_inv(self) -> np.ndarray:
        return np.linalg.inv(self.K)

    def project(self, cMo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p_px (..., m, 2), Z (..., m)) of the object seen from ``cMo`` (..., 4, 4)."""
        cMo = np.asarray(cMo, dtype=np.float64)
        Xc = np.einsum("...ij,mj->...mi", cMo[..., :3, :3], self.X_obj) + cMo[..., None, :3, 3]
        Z = Xc[..., 2]
        w = np.einsum("ij,...mj->...mi", self.K, Xc)
        with np.errstate(divide="ignore", invalid="ignore"):
            p = w[..., :2] / w[..., 2:3]
        return p, Z

    def centre_0(self, cMo: np.ndarray) -> np.ndarray:
        """Camera centre(s) (..., 3) in frame-0 coordinates for pose(s) ``cMo``."""
        T = np.einsum("ij,...jk->...ik", self.cMo_0, invert_pose(cMo))
        return T[..., :3, 3]

    def R_0_from(self, cMo: np.ndarray) -> np.ndarray:
        """Camera orientation(s) (..., 3, 3) in frame 0 (columns: camera axes in frame 0)."""
        T = np.einsum("ij,...jk->...ik", self.cMo_0, invert_pose(cMo))
        return T[..., :3, :3]

    @property
    def goal_centre_0(self) -> np.ndarray:
        return self.centre_0(self.cMo_1)

    def geometry(self, depth_noise: float = 0.0, seed: int = 0) -> Geometry:
        """The exact geometry (eq. 3) of this world, depths in world units (zeta = 1).

        ``depth_noise`` > 0 multiplies each depth Z0_i, Z1_i by an independent factor
        ``1 + depth_noise * n`` (n ~ N(0, 1), seeded, clipped to +-3): a per-point depth
        reconstruction error.  Unlike a common scale error (which every plan is invariant to, and
        which even a depth-vs-translation scale mismatch only turns into another feasible camera
        translation), per-point errors make the planned intermediate configurations infeasible.
        """
        p0, Z0 = self.project(self.cMo_0)
        p1, Z1 = self.project(self.cMo_1)
        T01 = self.cMo_0 @ invert_pose(self.cMo_1)
        G = self.K @ T01[:3, :3] @ self.K_inv
        g = self.K @ T01[:3, 3]
        Z0, Z1 = perturb_depths(Z0, Z1, depth_noise, seed)
        return Geometry(
            p0_px=p0, p1_px=p1, Z0_rel=Z0, Z1_rel=Z1, G_0_from_1=G, g_0_from_1=g,
            image_size=self.image_size, fov=self.fov_full, camera=Camera(self.K),
            meta={"source": f"sim:{self.name}", "depth_noise": float(depth_noise)},
        )


def perturb_depths(Z0: np.ndarray, Z1: np.ndarray, depth_noise: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(Z0, Z1) times independent seeded factors 1 + depth_noise * clip(N(0, 1), -3, 3) (kept > 0.05)."""
    if not depth_noise:
        return np.asarray(Z0, float), np.asarray(Z1, float)
    rng = np.random.default_rng([int(seed), 8])
    n = np.clip(rng.normal(size=(2, len(Z0))), -3, 3)
    f = np.maximum(1.0 + float(depth_noise) * n, 0.05)
    return np.asarray(Z0, float) * f[0], np.asarray(Z1, float) * f[1]


def world_from_scene(scene) -> SimWorld:  # noqa: ANN001 - ibvsplan.synthetic.Scene
    """A SimWorld from a synthetic :class:`ibvsplan.synthetic.Scene` (metres)."""
    fov = scene.fov if scene.fov is not None else FOV.from_image_size(*scene.image_size)
    return SimWorld(
        K=np.asarray(scene.K, float), X_obj=np.asarray(scene.X_obj, float), cMo_0=np.asarray(scene.cMo_0, float),
        cMo_1=np.asarray(scene.cMo_1, float), image_size=tuple(scene.image_size), fov_full=fov,
        margins=scene.margins, edges=tuple(scene.edges), units="m", name=scene.name,
    )


def _nearest_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return R


def world_from_geometry(geom: Geometry, K: np.ndarray | None = None, margins: Margins | None = None) -> SimWorld:
    """Reconstruct a world from a geometry file with known K (frame 0 = world).

    Object points ``X_i = Z0_i K^-1 p0_i`` (up to zeta, so world units are the
    geometry's zeta-scaled units); goal pose ``R = K^-1 G K`` (scale and sign
    normalised, projected onto SO(3)), ``t = K^-1 g``.  With an estimated
    geometry the goal image of this world differs slightly from the measured
    ``p1``: the simulator then shows what that inconsistency costs.
    """
    K = geom.K if K is None else np.asarray(K, float)
    if K is None:
        raise GeometryError(
            "the geometry has no K: the simulator needs the intrinsics",
            hint="add K to the geometry file (estimate writes it) or pass --geometry with K",
        )
    K = np.asarray(K, float)
    Kinv = np.linalg.inv(K)
    ph = np.column_stack([geom.p0_px, np.ones(geom.m)])
    X = (Kinv @ ph.T).T * geom.Z0_rel[:, None]
    G = np.asarray(geom.G_0_from_1, float)
    M = Kinv @ G @ K
    d = np.linalg.det(M)
    M = M / np.cbrt(d)  # det 1 (also fixes the sign)
    R01 = _nearest_rotation(M)
    t01 = Kinv @ geom.g_0_from_1
    cMo_1 = invert_pose(pose(R01, t01))  # frame 1 from frame 0
    return SimWorld(
        K=K, X_obj=X, cMo_0=np.eye(4), cMo_1=cMo_1, image_size=geom.image_size, fov_full=geom.full_fov,
        margins=margins if margins is not None else Margins(), units="zeta", name=str(geom.meta.get("source", "geometry")),
    )
