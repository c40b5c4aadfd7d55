"""Seeded textured synthetic image pairs with exact ground truth (ray-cast planes), for tests and demos.

Scenes (object frame: the target faces the cameras along -z, metres):

* ``planar``     one textured 0.44 x 0.33 m plate at z = 0 (a planar target).
* ``aruco``      a 0.3 m board with four ArUco DICT_4X4_50 markers (ids 0-3) before a textured backdrop.
* ``chessboard`` a 10 x 7-square chessboard (9 x 6 inner corners) inside a textured frame.
* ``chessboard_plain`` the same board on a blank white card (nothing around it tells its orientation, as
                 in the ViSP calibration sets); ``chessboard_8x6_plain`` a 9 x 7-square board (8 x 6 inner
                 corners: COLS + ROWS even, truly symmetric under a half turn) on a blank card.
* ``two_plane``  the plate plus a 0.2 x 0.15 m block top 8 cm closer to the camera and a large
                 textured backdrop 0.35 m behind (a non-planar scene, two object planes).

Motions (initial camera 0, goal camera 1, as in ``ibvsplan.synthetic.look_at``):

* ``general``    a few-degree rotation about every axis plus ~20 cm translation.
* ``paper``      paper-like: large roll (~60 deg) and ~25 cm translation.
* ``rotation``   pure rotation (same camera centre, ~8 deg).
* ``roll``       a 140 deg roll about the optical axis (beyond the chessboard symmetry) and ~10 cm.
* ``forward``    pure translation along the optical axis (self-calibration cannot work).

``render_pair(scene, motion, ...)`` returns a :class:`SyntheticPair` with the two uint8 images,
K, the paper's ``R_0_from_1``, ``t_0_from_1`` (x0 = R x1 + t) and z-depth maps.  Pixel
centres are at integer coordinates (OpenCV).  Optional lens distortion (OpenCV model) is applied
exactly by casting the ray of each raw pixel through its undistorted position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .synthetic import TwoPoses, look_at, rotation_from_axis_angle

__all__ = ["SyntheticPair", "render_pair", "render_view", "texture", "SCENES", "MOTIONS"]


def texture(n: int = 512, seed: int = 0) -> np.ndarray:
    """Multi-scale noise plus random blobs (float32 n x n): many distinctive SIFT/ORB features."""
    import cv2

    rng = np.random.default_rng(seed)
    t = np.zeros((n, n), np.float32)
    for s, w in [(4, 0.25), (16, 0.35), (64, 0.4)]:
        small = rng.random((n // s + 2, n // s + 2)).astype(np.float32)
        t += w * cv2.resize(small, (n + 2 * s, n + 2 * s), interpolation=cv2.INTER_CUBIC)[s:s + n, s:s + n]
    img = ((t - t.min()) / (t.max() - t.min()) * 180 + 30).astype(np.uint8)
    for _ in range(n * n // 2600):
        x, y = (int(v) for v in rng.integers(0, n, 2))
        c = int(rng.integers(0, 256))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), int(rng.integers(2, 14)), c, -1, cv2.LINE_AA)
        else:
            cv2.rectangle(img, (x, y), (x + int(rng.integers(3, 22)), y + int(rng.integers(3, 22))), c, -1)
    return cv2.GaussianBlur(img, (0, 0), 0.8).astype(np.float32)


def _plane(o, u, v, su, sv, seed):
    u = np.asarray(u, float)
    v = np.asarray(v, float)
    return (np.asarray(o, float), u / np.linalg.norm(u), v / np.linalg.norm(v), float(su), float(sv), seed)


def _marker_board_texture(n: int) -> np.ndarray:
    """2 x 2 ArUco DICT_4X4_50 markers (ids 0-3) on white, with a textured rim (float32 n x n)."""
    import cv2

    img = np.full((n, n), 235, np.uint8)
    side = int(n * 0.36)
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    for k, (r, c) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        m = cv2.aruco.generateImageMarker(d, k, side)
        y, x = int(n * 0.08) + r * int(n * 0.46), int(n * 0.08) + c * int(n * 0.46)
        img[y:y + side, x:x + side] = m
    return img.astype(np.float32)


def _chessboard_texture(n: int, squares: tuple[int, int] = (10, 7), frame: bool = True) -> np.ndarray:
    """A chessboard of ``squares`` (cols, rows) squares ((cols-1) x (rows-1) inner corners; default 10 x 7 =
    9 x 6) on white, inside a textured frame or (``frame=False``) on a blank white card (float32 n x n)."""
    sc, sr = squares
    tex = texture(n, 7) if frame else np.full((n, n), 235, np.float32)
    sq = n // (sc + 3)
    x0, y0 = (n - sc * sq) // 2, (n - sr * sq) // 2
    tex[y0 - sq // 2:y0 + sr * sq + sq // 2, x0 - sq // 2:x0 + sc * sq + sq // 2] = 235
    for r in range(sr):
        for c in range(sc):
            if (r + c) % 2 == 0:
                tex[y0 + r * sq:y0 + (r + 1) * sq, x0 + c * sq:x0 + (c + 1) * sq] = 25
    return tex


_SPECIAL_TEXTURES = {"aruco": _marker_board_texture, "chessboard": _chessboard_texture,
                     "chessboard_plain": lambda n: _chessboard_texture(n, (10, 7), frame=False),
                     "chessboard_8x6_plain": lambda n: _chessboard_texture(n, (9, 7), frame=False)}

SCENES = {
    "aruco": lambda: [_plane([-0.15, -0.15, 0.0], [1, 0, 0], [0, 1, 0], 0.30, 0.30, "aruco"),
                      _plane([-1.2, -0.9, 0.35], [1, 0, 0], [0, 1, 0], 2.4, 1.8, 3)],
    "chessboard": lambda: [_plane([-0.2, -0.2, 0.0], [1, 0, 0], [0, 1, 0], 0.40, 0.40, "chessboard")],
    "chessboard_plain": lambda: [_plane([-0.2, -0.2, 0.0], [1, 0, 0], [0, 1, 0], 0.40, 0.40, "chessboard_plain")],
    "chessboard_8x6_plain": lambda: [_plane([-0.2, -0.2, 0.0], [1, 0, 0], [0, 1, 0], 0.40, 0.40, "chessboard_8x6_plain")],
    "planar": lambda: [_plane([-0.22, -0.165, 0.0], [1, 0, 0], [0, 1, 0], 0.44, 0.33, 1)],
    "two_plane": lambda: [
        _plane([-0.10, -0.075, -0.08], [1, 0, 0], [0, 1, 0], 0.20, 0.15, 2),
        _plane([-0.22, -0.165, 0.0], [1, 0, 0], [0, 1, 0], 0.44, 0.33, 1),
        _plane([-1.2, -0.9, 0.35], [1, 0, 0], [0, 1, 0], 2.4, 1.8, 3),
    ],
}

# (eye, target, roll_deg) of camera 0 and camera 1, object frame.
MOTIONS = {
    "general": (([-0.08, 0.05, -0.55], [0.0, 0.0, 0.0], -4.0), ([0.12, -0.04, -0.48], [0.02, 0.01, 0.0], 6.0)),
    "paper": (([0.05, -0.04, -0.55], [0.0, 0.0, 0.0], -10.0), ([-0.10, 0.12, -0.45], [0.0, 0.0, 0.0], 50.0)),
    "rotation": (([0.0, 0.0, -0.55], [0.0, 0.0, 0.0], 0.0), ([0.0, 0.0, -0.55], [0.05, -0.04, 0.0], 4.0)),
    "forward": (([0.0, 0.0, -0.60], [0.0, 0.0, 0.0], 0.0), ([0.0, 0.0, -0.45], [0.0, 0.0, 0.15], 0.0)),
    "roll": (([0.03, -0.02, -0.60], [0.0, 0.0, 0.0], -10.0), ([-0.06, 0.05, -0.55], [0.0, 0.0, 0.0], 130.0)),
}


@dataclass
class SyntheticPair(TwoPoses):
    img0: np.ndarray
    img1: np.ndarray
    K: np.ndarray
    dist: np.ndarray | None
    cMo_0: np.ndarray
    cMo_1: np.ndarray
    depth0: np.ndarray
    depth1: np.ndarray
    scene: str
    motion: str

    @property
    def image_size(self) -> tuple[int, int]:
        return (self.img0.shape[1], self.img0.shape[0])

    def true_depth0(self, p0_ideal_px: np.ndarray) -> np.ndarray:
        """Ground-truth depth in camera 0 at ideal pixels: the ray-cast of those pixels."""
        return _cast(self.K, self.cMo_0, np.asarray(p0_ideal_px, float), self._planes)[1]

    def true_depth1(self, p1_ideal_px: np.ndarray) -> np.ndarray:
        return _cast(self.K, self.cMo_1, np.asarray(p1_ideal_px, float), self._planes)[1]

    def true_transfer(self, p0_ideal_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where ideal pixels (n, 2) of view 0 really are in view 1 (ray-cast depth, true pose), and (n,) whether
        view 1 sees them there (in front, not occluded); unseen rows may be NaN."""
        p0 = np.asarray(p0_ideal_px, float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            z0 = self.true_depth0(p0)
            X0 = (np.c_[p0, np.ones(len(p0))] @ np.linalg.inv(self.K).T) * z0[:, None]
            X1 = (X0 - self.t_0_from_1) @ self.R_0_from_1  # x0 = R x1 + t
            q = X1 @ self.K.T
            p1 = q[:, :2] / q[:, 2:3]
            seen = np.isfinite(z0) & (X1[:, 2] > 0) & (np.abs(self.true_depth1(p1) - X1[:, 2]) < 1e-4)
        return p1, seen

    def keypoint_bias(self, p0_px: np.ndarray, p1_px: np.ndarray, max_px: float = 3.0) -> tuple[np.ndarray, np.ndarray, int]:
        """Localisation bias of detected matches (n, 2) + (n, 2) against this pair's truth: (median offset (2,) of
        p1 from the true transfer of p0, common bias b (2,) of both views, matches used).

        With the same bias b in both views the offset is (I - J) b, J the local Jacobian of the transfer (large
        under a roll), so b is solved by least squares over the matches seen in view 1 within ``max_px``."""
        p0, p1 = np.asarray(p0_px, float).reshape(-1, 2), np.asarray(p1_px, float).reshape(-1, 2)
        t, seen = self.true_transfer(p0)
        off = p1 - t
        with np.errstate(invalid="ignore"):
            good = seen & (np.linalg.norm(off, axis=1) < max_px)
        o, q = off[good], p0[good]
        e = 0.5
        J = np.stack([(self.true_transfer(q + [e, 0])[0] - self.true_transfer(q - [e, 0])[0]) / (2 * e),
                      (self.true_transfer(q + [0, e])[0] - self.true_transfer(q - [0, e])[0]) / (2 * e)], axis=-1)
        A = (np.eye(2)[None] - J).reshape(-1, 2)
        fin = np.isfinite(A).all(axis=1) & np.isfinite(o.reshape(-1))
        b = np.linalg.lstsq(A[fin], o.reshape(-1)[fin], rcond=None)[0]
        return np.median(o, axis=0), b, int(good.sum())

    _planes: list = None  # type: ignore[assignment]


_TEX_CACHE: dict = {}


def _tex(seed: int, n: int) -> np.ndarray:
    key = (seed, n)
    if key not in _TEX_CACHE:
        _TEX_CACHE[key] = _SPECIAL_TEXTURES[seed](n) if isinstance(seed, str) else texture(n, seed)
    return _TEX_CACHE[key]


def _cast(K, cMo, pix, planes, tex_n=512, want_image=False):
    """Ray-cast ideal pixels (N, 2): (intensity (N,) or None, depth z (N,), inf = background)."""
    from scipy.ndimage import map_coordinates

    R, t = cMo[:3, :3], cMo[:3, 3]
    d = np.hstack([pix, np.ones((pix.shape[0], 1))]) @ np.linalg.inv(K).T @ R  # world dirs, camera z = 1
    c = -R.T @ t
    z = np.full(pix.shape[0], np.inf)
    img = np.full(pix.shape[0], 90.0, np.float32) if want_image else None
    for o, u, v, su, sv, seed in planes:
        nrm = np.cross(u, v)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = ((o - c) @ nrm) / (d @ nrm)
        X = c + lam[:, None] * d
        a, b = (X - o) @ u, (X - o) @ v
        ok = (lam > 0) & (a >= 0) & (a <= su) & (b >= 0) & (b <= sv) & (lam < z)
        if want_image:
            tex = _tex(seed, tex_n)
            sc = (tex.shape[0] - 1) / max(su, sv)
            img[ok] = map_coordinates(tex, [b[ok] * sc, a[ok] * sc], order=1, mode="reflect")
        z[ok] = lam[ok]
    return img, z


def render_view(K, cMo, size, planes, dist=None, tex_n: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """(uint8 image H x W, z-depth H x W) of one camera; ``dist`` = OpenCV distortion coefficients."""
    W, H = size
    xs, ys = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    pix = np.stack([xs.ravel(), ys.ravel()], axis=1)
    if dist is not None:
        from .estimation.camera import CameraModel

        pix = CameraModel(K, dist, size, "synthetic").undistort_px(pix)
    img, z = _cast(K, cMo, pix, planes, tex_n, want_image=True)
    img[~np.isfinite(pix).all(axis=1)] = 0.0  # beyond the fold of the lens model: no ray reaches these pixels
    return np.clip(img, 0, 255).astype(np.uint8).reshape(H, W), z.reshape(H, W)


def render_pair(scene: str = "two_plane", motion: str = "general", size: tuple[int, int] = (640, 480),
                focal_px: float | None = None, dist=None, tex_n: int = 1024) -> SyntheticPair:
    """Render the initial (0) and goal (1) views of ``scene`` under ``motion`` (deterministic)."""
    W, H = size
    f = 1.1 * max(W, H) if focal_px is None else float(focal_px)
    K = np.array([[f, 0, (W - 1) / 2.0 + 3.0], [0, f, (H - 1) / 2.0 - 2.0], [0, 0, 1.0]])
    planes = SCENES[scene]()
    (e0, t0, r0), (e1, t1, r1) = MOTIONS[motion]
    cMo_0 = look_at(e0, t0, roll_rad=np.radians(r0))
    cMo_1 = look_at(e1, t1, roll_rad=np.radians(r1))
    if motion == "rotation":
        cMo_1[:3, :3] = rotation_from_axis_angle(np.radians([2.0, -6.0, 4.0])) @ cMo_0[:3, :3]
        cMo_1[:3, 3] = -cMo_1[:3, :3] @ (-cMo_0[:3, :3].T @ cMo_0[:3, 3])
    d = None if dist is None else np.asarray(dist, float)
    im0, z0 = render_view(K, cMo_0, size, planes, d, tex_n)
    im1, z1 = render_view(K, cMo_1, size, planes, d, tex_n)
    pair = SyntheticPair(im0, im1, K, d, cMo_0, cMo_1, z0, z1, scene, motion)
    pair._planes = planes
    return pair


# ---------------------------------------------------------------------------------------------
# Calibration-free routes (issue 9): scenes where self-calibration fails, far backgrounds, and
# three-view renders with a translation probe.
#
# * ``poster_box``      a 0.44 x 0.33 m poster with a small 12 x 9 cm box top 5 cm above it: mostly
#                       planar with a little relief (self-calibration fails; the probe still works).
# * ``far_background``  a poster and box over the lower half of the image, and a backdrop 300 m away
#                       over the upper half (points "at infinity" for a ~20 cm motion).
# * ``far_parallax``    the same near object, but the "far" backdrop is two walls 1.5 m and 3 m away:
#                       not far enough (its matches show parallax against one homography).

SCENES["poster_box"] = lambda: [
    _plane([-0.02, -0.03, -0.05], [1, 0, 0], [0, 1, 0], 0.12, 0.09, 2),
    _plane([-0.22, -0.165, 0.0], [1, 0, 0], [0, 1, 0], 0.44, 0.33, 1),
]
_NEAR_LOW = [
    _plane([-0.06, -0.12, -0.05], [1, 0, 0], [0, 1, 0], 0.12, 0.07, 2),
    _plane([-0.30, -0.25, 0.0], [1, 0, 0], [0, 1, 0], 0.60, 0.25, 1),
]
SCENES["far_background"] = lambda: _NEAR_LOW + [_plane([-240.0, -180.0, 300.0], [1, 0, 0], [0, 1, 0], 480.0, 360.0, 5)]
SCENES["far_parallax"] = lambda: _NEAR_LOW + [
    _plane([-1.6, -1.2, 1.5], [1, 0, 0], [0, 1, 0], 1.6, 2.4, 5),
    _plane([0.0, -2.4, 3.0], [1, 0, 0], [0, 1, 0], 3.2, 4.8, 6),
]


@dataclass
class SyntheticTriplet(SyntheticPair):
    """A :class:`SyntheticPair` (initial 0, goal 1) plus the probe view 2: ``img2``, ``cMo_2``, ``depth2``.

    The probe is ``x^0 = R_0_from_2 x^2 + t_0_from_2`` with ``t_0_from_2 = probe_translation`` (metres,
    initial camera frame) and ``R_0_from_2`` a rotation of ``probe_rotation_deg`` about ``probe_axis``
    (identity for a true probe)."""

    img2: np.ndarray = None  # type: ignore[assignment]
    cMo_2: np.ndarray = None  # type: ignore[assignment]
    depth2: np.ndarray = None  # type: ignore[assignment]
    R_0_from_2: np.ndarray = None  # type: ignore[assignment]
    t_0_from_2: np.ndarray = None  # type: ignore[assignment]

    def true_depth2(self, p2_ideal_px: np.ndarray) -> np.ndarray:
        return _cast(self.K, self.cMo_2, np.asarray(p2_ideal_px, float), self._planes)[1]


def probe_pose(cMo_0: np.ndarray, probe_translation, probe_rotation_deg: float = 0.0, probe_axis=(0.0, 1.0, 0.0)) -> np.ndarray:
    """cMo of the probe camera: x^0 = R x^2 + t (R about ``probe_axis`` in frame 0, t in metres, frame 0)."""
    ax = np.asarray(probe_axis, float)
    R = rotation_from_axis_angle(np.radians(float(probe_rotation_deg)) * ax / np.linalg.norm(ax))
    T_0_from_2 = np.eye(4)
    T_0_from_2[:3, :3] = R
    T_0_from_2[:3, 3] = np.asarray(probe_translation, float)
    return np.linalg.inv(T_0_from_2) @ cMo_0


def render_probe_triplet(scene: str = "poster_box", motion: str = "general", probe_translation=(0.04, -0.02, 0.01),
                         probe_rotation_deg: float = 0.0, probe_axis=(0.0, 1.0, 0.0), size: tuple[int, int] = (640, 480),
                         focal_px: float | None = None, dist=None, tex_n: int = 1024, images: bool = True) -> SyntheticTriplet:
    """Render initial, goal (as :func:`render_pair`) and the probe view (the initial camera translated by
    ``probe_translation`` m in its own frame, rotated by ``probe_rotation_deg`` about ``probe_axis``).

    ``images=False`` skips the ray casting (images and depth maps are None): ground truth only, e.g.
    for :func:`sample_tracks`."""
    import dataclasses

    if images:
        p = render_pair(scene, motion, size, focal_px, dist, tex_n)
    else:
        W, H = size
        f = 1.1 * max(W, H) if focal_px is None else float(focal_px)
        K = np.array([[f, 0, (W - 1) / 2.0 + 3.0], [0, f, (H - 1) / 2.0 - 2.0], [0, 0, 1.0]])
        (e0, t0, r0), (e1, t1, r1) = MOTIONS[motion]
        blank = np.zeros((H, W), np.uint8)
        p = SyntheticPair(blank, blank, K, None if dist is None else np.asarray(dist, float), look_at(e0, t0, roll_rad=np.radians(r0)),
                          look_at(e1, t1, roll_rad=np.radians(r1)), None, None, scene, motion)  # type: ignore[arg-type]
        if motion == "rotation":
            p.cMo_1[:3, :3] = rotation_from_axis_angle(np.radians([2.0, -6.0, 4.0])) @ p.cMo_0[:3, :3]
            p.cMo_1[:3, 3] = -p.cMo_1[:3, :3] @ (-p.cMo_0[:3, :3].T @ p.cMo_0[:3, 3])
        p._planes = SCENES[scene]()
    cMo_2 = probe_pose(p.cMo_0, probe_translation, probe_rotation_deg, probe_axis)
    im2, z2 = render_view(p.K, cMo_2, size, p._planes, p.dist, tex_n) if images else (p.img0, None)
    T02 = p.cMo_0 @ np.linalg.inv(cMo_2)
    fields = {f.name: getattr(p, f.name) for f in dataclasses.fields(p) if f.name != "_planes"}
    out = SyntheticTriplet(**fields, img2=im2, cMo_2=cMo_2, depth2=z2, R_0_from_2=T02[:3, :3], t_0_from_2=T02[:3, 3])
    out._planes = p._planes
    return out


def sample_tracks(views, n: int = 200, seed: int = 0, margin_px: float = 10.0) -> tuple[np.ndarray, list[np.ndarray]]:
    """Exact tracks on the rendered scene: (X_obj (k, 3) metres, [p_px (k, 2) in each view]), k <= n.

    ``views``: a :class:`SyntheticPair` (views initial, goal) or :class:`SyntheticTriplet` (initial,
    probe, goal).  Points are ray-cast from seeded random pixels of the initial view, and kept when
    they are seen (not occluded, inside ``margin_px``) in every view; ideal pixels, no noise.
    """
    rng = np.random.default_rng(seed)
    W, H = views.image_size
    cams = [views.cMo_0] + ([views.cMo_2] if getattr(views, "cMo_2", None) is not None else []) + [views.cMo_1]
    pix = np.c_[rng.uniform(margin_px, W - 1 - margin_px, 8 * n), rng.uniform(margin_px, H - 1 - margin_px, 8 * n)]
    _, z = _cast(views.K, views.cMo_0, pix, views._planes)
    ok = np.isfinite(z)
    pix, z = pix[ok], z[ok]
    R0, t0 = views.cMo_0[:3, :3], views.cMo_0[:3, 3]
    Xc = (np.c_[pix, np.ones(len(pix))] @ np.linalg.inv(views.K).T) * z[:, None]
    X = (Xc - t0) @ R0  # object frame
    out, good = [], np.ones(len(X), bool)
    for cMo in cams:
        Xk = X @ cMo[:3, :3].T + cMo[:3, 3]
        q = Xk @ views.K.T
        p = q[:, :2] / q[:, 2:3]
        inside = (Xk[:, 2] > 0) & (p[:, 0] >= margin_px) & (p[:, 0] <= W - 1 - margin_px) & (p[:, 1] >= margin_px) & (p[:, 1] <= H - 1 - margin_px)
        _, zc = _cast(views.K, cMo, np.where(inside[:, None], p, 0.0), views._planes)
        good &= inside & (np.abs(zc - Xk[:, 2]) <= 1e-6 * np.maximum(1.0, Xk[:, 2]))
        out.append(p)
    idx = np.flatnonzero(good)[:n]
    return X[idx], [p[idx] for p in out]


# ---------------------------------------------------------------------- fixed camera, moving objects
@dataclass
class MovingObjectPair:
    """A fixed camera before a static backdrop, with rigid objects that move between the two views.

    ``img0``, ``img1`` uint8; ``K``; per object ``cMo_0[k]``, ``cMo_1[k]`` (object -> camera at the initial
    and goal view); ``R_0_from_1``, ``t_0_from_1`` of object 0 (the motion a planner for that object must
    find: ``T_0_from_1 = cMo_0 inv(cMo_1)``, as for a moving camera); ``regions`` (x, y, w, h) of each
    object in the initial image."""

    img0: np.ndarray
    img1: np.ndarray
    K: np.ndarray
    cMo_0: list
    cMo_1: list
    regions: list

    @property
    def image_size(self) -> tuple[int, int]:
        return (self.img0.shape[1], self.img0.shape[0])

    def motion(self, k: int = 0) -> tuple[np.ndarray, np.ndarray]:
        T = self.cMo_0[k] @ np.linalg.inv(self.cMo_1[k])
        return T[:3, :3], T[:3, 3]

    @property
    def R_0_from_1(self) -> np.ndarray:
        return self.motion(0)[0]

    @property
    def t_0_from_1(self) -> np.ndarray:
        return self.motion(0)[1]


def _object_planes(half: float, seed: int) -> list:
    """A textured plate (2 half x 1.5 half) with a raised block on it (0.4 half closer): a non-planar object."""
    return [_plane([-0.4 * half, -0.3 * half, -0.4 * half], [1, 0, 0], [0, 1, 0], 0.8 * half, 0.6 * half, seed + 1),
            _plane([-half, -0.75 * half, 0.0], [1, 0, 0], [0, 1, 0], 2 * half, 1.5 * half, seed)]


def _composite(K, size, layers, tex_n: int = 1024) -> np.ndarray:
    """Ray-cast several (cMo, planes) layers into one image (nearest surface wins)."""
    W, H = size
    xs, ys = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    pix = np.stack([xs.ravel(), ys.ravel()], axis=1)
    img = np.full(pix.shape[0], 90.0, np.float32)
    z = np.full(pix.shape[0], np.inf)
    for cMo, planes in layers:
        im, zz = _cast(K, cMo, pix, planes, tex_n, want_image=True)
        near = zz < z
        img[near] = im[near]
        z[near] = zz[near]
    return np.clip(img, 0, 255).astype(np.uint8).reshape(H, W)


def _obj_pose(centre, rotvec_deg) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation_from_axis_angle(np.radians(rotvec_deg))
    T[:3, 3] = centre
    return T


def render_moving_object_pair(objects: str = "one", size: tuple[int, int] = (640, 480),
                              focal_px: float | None = None) -> MovingObjectPair:
    """A fixed camera 1.2 m before a textured backdrop; ``objects``: ``one`` (a 0.2 m object that turns
    ~16 deg and shifts ~6 cm, covering ~12 % of the image) or ``two`` (two such objects, left and right,
    moving differently: competing motions).  Deterministic."""
    W, H = size
    f = 1.1 * max(W, H) if focal_px is None else float(focal_px)
    K = np.array([[f, 0, (W - 1) / 2.0 + 3.0], [0, f, (H - 1) / 2.0 - 2.0], [0, 0, 1.0]])
    cMw = np.eye(4)                                             # camera frame = world frame, looking along +z
    backdrop = [_plane([-0.66, -0.5, 1.2], [1, 0, 0], [0, 1, 0], 1.32, 1.0, 3)]   # just fills the view: sharp texture
    if objects == "one":
        specs = [((0.02, 0.0, 0.62), (0, 0, 0), (0.05, -0.02, 0.66), (8.0, -12.0, 6.0), 0.1, 11)]
    elif objects == "two":
        specs = [((-0.14, 0.0, 0.62), (0, 0, 0), (-0.11, 0.02, 0.64), (6.0, 14.0, -10.0), 0.09, 11),
                 ((0.15, 0.01, 0.62), (0, 0, 0), (0.17, -0.03, 0.60), (-10.0, -6.0, 25.0), 0.09, 21)]
    else:
        raise ValueError(f"objects must be 'one' or 'two', got {objects!r}")
    layers0, layers1 = [(cMw, backdrop)], [(cMw, backdrop)]
    c0s, c1s, regions = [], [], []
    for c0, r0, c1, r1, half, seed in specs:
        planes = _object_planes(half, seed)
        T0, T1 = cMw @ _obj_pose(c0, r0), cMw @ _obj_pose(c1, r1)
        layers0.append((T0, planes))
        layers1.append((T1, planes))
        c0s.append(T0)
        c1s.append(T1)
        corners = np.array([[-half, -0.75 * half, 0.0], [half, -0.75 * half, 0.0], [half, 0.75 * half, 0.0], [-half, 0.75 * half, 0.0]])
        X = corners @ T0[:3, :3].T + T0[:3, 3]
        q = X @ K.T
        q = q[:, :2] / q[:, 2:3]
        x0, y0 = np.floor(q.min(0)).astype(int)
        x1, y1 = np.ceil(q.max(0)).astype(int)
        regions.append((int(x0), int(y0), int(x1 - x0), int(y1 - y0)))
    return MovingObjectPair(_composite(K, size, layers0), _composite(K, size, layers1), K, c0s, c1s, regions)


def render_static_camera_pair(translation_m: float = 0.0, noise: float = 2.0, size: tuple[int, int] = (640, 480),
                              seed: int = 1) -> SyntheticPair:
    """Two frames of a (nearly) static camera: the ``two_plane`` scene from the ``general`` initial view, the
    goal camera translated by ``translation_m`` (along x, a little y), each frame with its own Gaussian sensor
    noise (``noise`` grey levels).  Deterministic."""
    W, H = size
    f = 1.1 * max(W, H)
    K = np.array([[f, 0, (W - 1) / 2.0 + 3.0], [0, f, (H - 1) / 2.0 - 2.0], [0, 0, 1.0]])
    planes = SCENES["two_plane"]()
    (e0, t0, r0), _ = MOTIONS["general"]
    cMo_0 = look_at(e0, t0, roll_rad=np.radians(r0))
    cMo_1 = cMo_0.copy()
    cMo_1[:3, 3] += np.array([1.0, 0.3, 0.0]) * translation_m
    im0, z0 = render_view(K, cMo_0, size, planes)
    im1, z1 = render_view(K, cMo_1, size, planes)
    rng = np.random.default_rng(seed)
    n0 = np.clip(im0 + rng.normal(0.0, noise, im0.shape), 0, 255).astype(np.uint8)
    n1 = np.clip(im1 + rng.normal(0.0, noise, im1.shape), 0, 255).astype(np.uint8)
    pair = SyntheticPair(n0, n1, K, None, cMo_0, cMo_1, z0, z1, "two_plane", "static")
    pair._planes = planes
    return pair


# ---------------------------------------------------------------------- targets before a static background (issue 16)
# A fixed camera sees a target (a chessboard, a marker sheet) moved before a cluttered background that does not move.
# The ground truth is the target's motion relative to the camera, T_0_from_1 = cMo_0 inv(cMo_1) (as for a camera
# moving before a fixed target).  Two generators:
#
# * ``paste_board_view``: the board region of a real image (its inner-corner grid known) pasted over a static
#   background image, at the same pixels -- two views of a real calibration set (e.g. ViSP's, with their PnP poses)
#   become a fixed-camera, moving-board pair with that set's ground truth;
# * ``render_target_over_background``: a target rendered (ray-cast) at two known poses over a background image or a
#   rendered textured backdrop.


def _marker_sheet_texture(n: int, dict_name: str = "DICT_APRILTAG_36h11", grid: tuple[int, int] = (3, 2),
                          first_id: int = 3) -> np.ndarray:
    """A white sheet with ``grid`` (cols, rows) markers of ``dict_name`` (ids from ``first_id``), float32 n x n."""
    import cv2

    img = np.full((n, n), 235, np.uint8)
    cols, rows = grid
    pitch = n // (max(cols, rows) + 1)
    side = int(0.72 * pitch)
    x0, y0 = (n - cols * pitch) // 2, (n - rows * pitch) // 2
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dict_name))
    for r in range(rows):
        for c in range(cols):
            m = cv2.aruco.generateImageMarker(d, first_id + r * cols + c, side, borderBits=1)
            y, x = y0 + r * pitch + (pitch - side) // 2, x0 + c * pitch + (pitch - side) // 2
            img[y:y + side, x:x + side] = m
    return img.astype(np.float32)


def _charuco_texture(n: int, squares: tuple[int, int] = (5, 7), dict_name: str = "DICT_4X4_50", ratio: float = 0.75) -> np.ndarray:
    """A ChArUco board of ``squares`` (cols, rows) on a white card (float32 n x n): OpenCV's own drawing."""
    import cv2

    cols, rows = squares
    sq = n // (max(cols, rows) + 2)
    board = cv2.aruco.CharucoBoard((cols, rows), 1.0, ratio, cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dict_name)))
    img = np.full((n, n), 235, np.uint8)
    b = board.generateImage((cols * sq, rows * sq), marginSize=0, borderBits=1)
    y0, x0 = (n - rows * sq) // 2, (n - cols * sq) // 2
    img[y0:y0 + rows * sq, x0:x0 + cols * sq] = np.where(b > 128, 235, 25)
    return img.astype(np.float32)


_SPECIAL_TEXTURES["charuco_5x7"] = lambda n: _charuco_texture(n, (5, 7))
_SPECIAL_TEXTURES["apriltag_sheet"] = lambda n: _marker_sheet_texture(n, "DICT_APRILTAG_36h11", (3, 2))
_SPECIAL_TEXTURES["aruco_sheet"] = lambda n: _marker_sheet_texture(n, "DICT_5X5_100", (3, 3), first_id=10)
_SPECIAL_TEXTURES["chessboard_7x5_plain"] = lambda n: _chessboard_texture(n, (8, 6), frame=False)
_SPECIAL_TEXTURES["chessboard_11x8_plain"] = lambda n: _chessboard_texture(n, (12, 9), frame=False)

#: targets for ``render_target_over_background``: name -> planes in the target frame (z = 0, metres)
TARGETS = {
    "chessboard_9x6": lambda: [_plane([-0.15, -0.15, 0.0], [1, 0, 0], [0, 1, 0], 0.30, 0.30, "chessboard_plain")],
    "chessboard_7x5": lambda: [_plane([-0.15, -0.15, 0.0], [1, 0, 0], [0, 1, 0], 0.30, 0.30, "chessboard_7x5_plain")],
    "chessboard_11x8": lambda: [_plane([-0.15, -0.15, 0.0], [1, 0, 0], [0, 1, 0], 0.30, 0.30, "chessboard_11x8_plain")],
    "apriltag_sheet": lambda: [_plane([-0.15, -0.15, 0.0], [1, 0, 0], [0, 1, 0], 0.30, 0.30, "apriltag_sheet")],
    "aruco_sheet": lambda: [_plane([-0.15, -0.15, 0.0], [1, 0, 0], [0, 1, 0], 0.30, 0.30, "aruco_sheet")],
    "charuco_5x7": lambda: [_plane([-0.15, -0.15, 0.0], [1, 0, 0], [0, 1, 0], 0.30, 0.30, "charuco_5x7")],
}
#: target poses (centre in the camera frame m, rotation vector deg) of the initial and goal views: a sheet turned
#: and shifted before a fixed camera (``turn``: 25 deg; ``roll``: 70 deg about its normal; ``small``: 6 deg)
TARGET_MOTIONS = {
    "turn": (((0.02, 0.01, 0.62), (8.0, -6.0, 3.0)), ((-0.05, 0.03, 0.70), (-14.0, 16.0, 12.0))),
    "roll": (((0.0, 0.0, 0.60), (10.0, 5.0, 0.0)), ((0.03, -0.02, 0.62), (-8.0, 12.0, 70.0))),
    "small": (((0.0, 0.0, 0.60), (12.0, 0.0, 0.0)), ((0.01, 0.0, 0.61), (14.0, 5.0, 2.0))),
}


def _noisy(img: np.ndarray, noise: float, rng) -> np.ndarray:
    return np.clip(img + rng.normal(0.0, noise, img.shape), 0, 255).astype(np.uint8) if noise > 0 else img.copy()


def _target_K(size: tuple[int, int], focal_px: float | None) -> np.ndarray:
    W, H = size
    f = 1.1 * max(W, H) if focal_px is None else float(focal_px)
    return np.array([[f, 0, (W - 1) / 2.0 + 3.0], [0, f, (H - 1) / 2.0 - 2.0], [0, 0, 1.0]])


def render_target_view(target: str, cMo: np.ndarray, background: np.ndarray | None = None,
                       size: tuple[int, int] = (640, 480), focal_px: float | None = None, dist=None) -> tuple[np.ndarray, np.ndarray]:
    """(float32 image (H, W) without noise, K) of one view of ``target`` (:data:`TARGETS`) at pose ``cMo`` (target ->
    camera, metres) over ``background`` (gray uint8, resized to ``size``) or, if None, a textured backdrop 1.2 m
    away.  ``dist``: OpenCV distortion coefficients (each raw pixel's ray through its undistorted position)."""
    import cv2

    W, H = size
    K = _target_K(size, focal_px)
    planes = TARGETS[target]()
    xs, ys = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    pix = np.stack([xs.ravel(), ys.ravel()], axis=1)
    if dist is not None:
        from .estimation.camera import CameraModel

        pix = CameraModel(K, dist, size, "synthetic").undistort_px(pix)
    im, z = _cast(K, cMo, pix, planes, 1024, want_image=True)
    if background is None:
        bg, _ = _cast(K, np.eye(4), pix, [_plane([-0.66, -0.5, 1.2], [1, 0, 0], [0, 1, 0], 1.32, 1.0, 3)], 1024, want_image=True)
    else:
        bg = cv2.resize(np.asarray(background, np.uint8), (W, H), interpolation=cv2.INTER_AREA).astype(np.float32).ravel()
    return np.where(np.isfinite(z), im, bg).reshape(H, W), K


def render_target_over_background(target: str = "apriltag_sheet", motion: str = "turn", background: np.ndarray | None = None,
                                  size: tuple[int, int] = (640, 480), focal_px: float | None = None, noise: float = 1.5,
                                  seed: int = 0) -> MovingObjectPair:
    """A fixed camera, a ``target`` of :data:`TARGETS` at the two poses of :data:`TARGET_MOTIONS` ``motion``, over
    ``background`` (a gray uint8 image, resized to ``size``: the same static pixels in both views) or, if None, a
    textured backdrop 1.2 m away.  Each view gets its own Gaussian sensor noise (``noise`` gray levels).  Returns a
    :class:`MovingObjectPair` (object 0 = the target; ``regions`` its box in the initial image).  Deterministic."""
    (c0, r0), (c1, r1) = TARGET_MOTIONS[motion]
    T0, T1 = _obj_pose(c0, r0), _obj_pose(c1, r1)
    rng = np.random.default_rng(seed)
    (im0, K), (im1, _) = (render_target_view(target, T, background, size, focal_px) for T in (T0, T1))
    corners = np.array([[-0.15, -0.15, 0.0], [0.15, -0.15, 0.0], [0.15, 0.15, 0.0], [-0.15, 0.15, 0.0]])
    q = (corners @ T0[:3, :3].T + T0[:3, 3]) @ K.T
    q = q[:, :2] / q[:, 2:3]
    x0, y0 = np.floor(q.min(0)).astype(int)
    x1, y1 = np.ceil(q.max(0)).astype(int)
    return MovingObjectPair(_noisy(im0, noise, rng), _noisy(im1, noise, rng), K, [T0], [T1],
                            [(int(x0), int(y0), int(x1 - x0), int(y1 - y0))])


def calibration_views(target: str = "chessboard_9x6", n: int = 10, size: tuple[int, int] = (640, 480),
                      focal_px: float | None = None, dist=None, noise: float = 1.5, seed: int = 0):
    """``n`` views of ``target`` tilted 15-40 deg in turn about different axes at 0.5-0.75 m, as a calibration
    session takes them: ([gray uint8 images], K, [cMo]).  Deterministic."""
    rng = np.random.default_rng(seed)
    imgs, poses = [], []
    K = _target_K(size, focal_px)
    for k in range(n):
        ang = 2 * np.pi * k / n
        tilt = 15.0 + 25.0 * ((k * 7) % n) / max(n - 1, 1)
        axis = np.array([np.cos(ang), np.sin(ang), 0.0])
        rot = tilt * axis + np.array([0.0, 0.0, rng.uniform(-20, 20)])
        centre = (rng.uniform(-0.05, 0.05), rng.uniform(-0.04, 0.04), rng.uniform(0.5, 0.75))
        T = _obj_pose(centre, rot)
        im, _ = render_target_view(target, T, None, size, focal_px, dist)
        imgs.append(_noisy(im, noise, rng))
        poses.append(T)
    return imgs, K, poses


def board_outline(grid_px: np.ndarray, pad_squares: float = 1.5) -> np.ndarray:
    """(4, 2) pixels of a chessboard's outline: its inner-corner grid (rows, cols, 2) extended by ``pad_squares``
    squares on every side (1 = the outer squares, more = the margin too), through the grid's homography."""
    import cv2

    rows, cols = grid_px.shape[:2]
    jj, ii = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    H, _ = cv2.findHomography(np.stack([jj, ii], -1).reshape(-1, 2), np.asarray(grid_px, float).reshape(-1, 2), 0)
    p = pad_squares
    box = np.array([[-p, -p], [cols - 1 + p, -p], [cols - 1 + p, rows - 1 + p], [-p, rows - 1 + p]])
    return cv2.perspectiveTransform(box.reshape(-1, 1, 2), H).reshape(4, 2)


def paste_board_view(view: np.ndarray, grid_px: np.ndarray, background: np.ndarray, pad_squares: float = 1.5,
                     noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """The board of the gray ``view`` (inner-corner grid ``grid_px`` (rows, cols, 2) in its pixels) pasted at the same
    pixels over ``background`` (gray uint8, resized to the view's size): the region :func:`board_outline`
    (``pad_squares`` around the inner corners) comes from the view, the rest from the background; optional sensor
    noise on the whole.  Two views of a calibration set pasted over one background make a fixed-camera pair whose
    ground truth is the set's relative pose of the two views."""
    import cv2

    h, w = view.shape[:2]
    bg = cv2.resize(np.asarray(background, np.uint8), (w, h), interpolation=cv2.INTER_AREA)
    mask = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(mask, np.round(board_outline(grid_px, pad_squares)).astype(np.int32), 255, lineType=cv2.LINE_8)
    out = np.where(mask > 0, np.asarray(view, np.uint8), bg).astype(np.float32)
    return _noisy(out, noise, np.random.default_rng(seed))
