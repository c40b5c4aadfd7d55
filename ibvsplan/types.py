"""Data contracts shared by every stage: field of view, camera, two-view geometry, plan.

Conventions (see the README's conventions table):

* Pixels follow OpenCV: the centre of the top-left pixel is (0, 0), ``u`` grows
  to the right, ``v`` downwards.  ``p_px`` arrays are (m, 2) rows ``[u, v]``.
* Frame 0 is the initial camera, frame 1 the goal camera.  ``G_0_from_1`` and
  ``g_0_from_1`` are the paper's G_{0->1} = K R K^-1 and g_{0->1} = K t of
  eq. (3): ``Z0 p0 = G Z1 p1 + g`` with homogeneous pixels p = [u, v, 1].
* Depths are known up to one unknown positive scale zeta shared by ``Z0_rel``,
  ``Z1_rel`` and ``g_0_from_1`` (the paper's Assumption 1); ``_rel`` marks that.
* tau in [0, 1] is the planning parameter; in a plan it is the leading axis:
  ``p_px`` is (T, m, 2), ``Z_rel`` is (T, m).

All dataclasses are frozen, hold float64 numpy arrays made read-only, and
validate shape and finiteness on construction (raising ``GeometryError``).

Imports: numpy, :mod:`ibvsplan.errors` and two leaf modules of the core that import nothing else of
ibvsplan (:mod:`ibvsplan.core.lens`: the distortion math of :class:`Camera`; :mod:`ibvsplan.core.sampling`:
:meth:`Plan.sample`), so no import runs back up from here.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from dataclasses import InitVar, dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .core.lens import N_COEFFS, distort_px, ideal_rect, normalize_px, on_valid_sheet_px, to_px, undistort_px
from .core.sampling import PlanSample, sample_plan
from .errors import GeometryError

__all__ = ["FOV", "Margins", "Camera", "Geometry", "Plan", "as_array", "PIXELS"]


def as_array(x: Any, shape: tuple[int | None, ...], name: str, *, where: str | None = None,
             check_finite: bool = True) -> np.ndarray:
    """Return ``x`` as a read-only float64 array of ``shape`` (None = any size).

    Raises GeometryError naming ``name`` when the shape is wrong or a value is
    NaN/inf.  A float64 array that is already read-only is kept as it is (no copy).
    """
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and not x.flags.writeable:
        a = x
    else:
        try:
            a = np.array(x, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise GeometryError(f"{name} is not numeric ({exc})", where=where) from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        want = "x".join("m" if s is None else str(s) for s in shape) or "scalar"
        got = "x".join(str(n) for n in a.shape) or "scalar"
        raise GeometryError(f"{name} has shape {got}, expected {want}", where=where)
    # the sum is finite iff every value is (barring overflow, then the exact test decides): one pass, no mask
    if check_finite and not np.isfinite(a.sum()) and not np.all(np.isfinite(a)):
        raise GeometryError(f"{name} contains NaN or inf", where=where, hint="check the estimation or the file")
    if a.flags.writeable:
        a.setflags(write=False)
    return a


@dataclass(frozen=True)
class FOV:
    """Axis-aligned field of view in pixels (paper Def. 3.3): u_min <= u <= u_max, v_min <= v <= v_max."""

    u_min: float
    u_max: float
    v_min: float
    v_max: float

    def __post_init__(self) -> None:
        vals = (self.u_min, self.u_max, self.v_min, self.v_max)
        if not all(np.isfinite(v) for v in vals):
            raise GeometryError("fov bounds must be finite numbers")
        if not (self.u_min < self.u_max and self.v_min < self.v_max):
            raise GeometryError(
                f"fov is empty: u [{self.u_min:g}, {self.u_max:g}], v [{self.v_min:g}, {self.v_max:g}]",
                hint="check fov or reduce --margin",
            )

    @classmethod
    def from_image_size(cls, width: int, height: int) -> "FOV":
        """The full sensor: pixel centres 0 .. width-1 and 0 .. height-1."""
        return cls(0.0, float(width - 1), 0.0, float(height - 1))

    @property
    def width(self) -> float:
        return self.u_max - self.u_min

    @property
    def height(self) -> float:
        return self.v_max - self.v_min

    @property
    def centre(self) -> tuple[float, float]:
        return (0.5 * (self.u_min + self.u_max), 0.5 * (self.v_min + self.v_max))

    def shrink(self, margins: "Margins") -> "FOV":
        """The FOV reduced by ``margins`` on each side (raises GeometryError if empty)."""
        try:
            return FOV(
                self.u_min + margins.left,
                self.u_max - margins.right,
                self.v_min + margins.top,
                self.v_max - margins.bottom,
            )
        except GeometryError:
            raise GeometryError(
                f"margins {margins.as_tuple()} px leave an empty field of view inside {self.as_dict()}",
                hint="use a smaller --margin",
            ) from None

    def clearance(self, p_px: np.ndarray) -> np.ndarray:
        """Signed distance (px) of points ``p_px`` (..., 2) to the nearest FOV border; < 0 outside."""
        p = np.asarray(p_px, dtype=np.float64)
        u, v = p[..., 0], p[..., 1]
        # nested minimum, not minimum.reduce of a list: no stacked (4, ...) temporary (planner hot path)
        return np.minimum(np.minimum(u - self.u_min, self.u_max - u), np.minimum(v - self.v_min, self.v_max - v))

    def contains(self, p_px: np.ndarray, tol: float = 1e-6) -> np.ndarray:
        """Boolean mask (...) of points inside the FOV, with ``tol`` px of slack."""
        return self.clearance(p_px) >= -tol

    def as_dict(self) -> dict[str, float]:
        return {"u_min": float(self.u_min), "u_max": float(self.u_max), "v_min": float(self.v_min), "v_max": float(self.v_max)}

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.u_min, self.u_max, self.v_min, self.v_max)


@dataclass(frozen=True)
class Margins:
    """Safety margins in pixels, one per side: left (u_min), right (u_max), top (v_min), bottom (v_max)."""

    left: float = 0.0
    right: float = 0.0
    top: float = 0.0
    bottom: float = 0.0

    def __post_init__(self) -> None:
        for name in ("left", "right", "top", "bottom"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise GeometryError(f"margin {name} = {v!r} px must be a finite number >= 0")

    @classmethod
    def parse(cls, spec: "str | float | Sequence[float] | Margins") -> "Margins":
        """One value for all sides, or four values ``left,right,top,bottom`` (px).

        >>> Margins.parse("100,100,100,50")
        Margins(left=100.0, right=100.0, top=100.0, bottom=50.0)
        """
        if isinstance(spec, Margins):
            return spec
        if isinstance(spec, str):
            try:
                vals = [float(s) for s in spec.replace(" ", "").split(",") if s != ""]
            except ValueError:
                raise GeometryError(
                    f"margin {spec!r} is not a number", hint="give PX or LEFT,RIGHT,TOP,BOTTOM, e.g. 100,100,100,50"
                ) from None
        elif isinstance(spec, (int, float, np.floating, np.integer)):
            vals = [float(spec)]
        else:
            vals = [float(s) for s in spec]
        if len(vals) == 1:
            vals = vals * 4
        if len(vals) != 4:
            raise GeometryError(
                f"margin needs 1 or 4 values, got {len(vals)}", hint="give PX or LEFT,RIGHT,TOP,BOTTOM"
            )
        return cls(*vals)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.left, self.right, self.top, self.bottom)

    def as_dict(self) -> dict[str, float]:
        return {"left": float(self.left), "right": float(self.right), "top": float(self.top), "bottom": float(self.bottom)}


#: the pixels a geometry is in, and those its plans are written in
PIXELS = ("raw", "undistorted")


@dataclass(frozen=True)
class Camera:
    """The camera: pinhole intrinsics with optional lens distortion (OpenCV's model, in numpy).

    The one camera type of ibvsplan: calibration files, a bag's CameraInfo, ``--focal`` /
    ``--principal-point``, the self-calibration and the coarse guess all give one, and a
    :class:`Geometry` carries one (``Geometry.camera``).  Pixels follow OpenCV (centre of the top-left
    pixel = (0, 0)); *raw* pixels are what the camera measures, *ideal* (undistorted) pixels the pinhole
    pixels with the same K.

    Attributes
    ----------
    K : (3, 3) float64, read-only
        Intrinsics ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` (divided by K[2, 2] on construction), fx, fy > 0.
    dist : (n,) float64 or None
        Distortion coefficients in OpenCV order (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tau_x, tau_y]]]]),
        n in 4, 5, 8, 12, 14; None without distortion (all-zero coefficients become None).
    image_size : (width, height) px or None (unknown)
    source : where it came from: ``"file:PATH"``, ``"bag:TOPIC"``, ``"option:--focal"``,
        ``"self-calibration"``, ``"coarse-guess"`` (a guessed focal: not good enough for normalised
        coordinates or camera poses, :func:`ibvsplan.core.kinematics.known_K`), ``"unknown"`` (a bare K).

    Errors are GeometryError (a camera inside a geometry); the estimation's
    :class:`ibvsplan.estimation.camera.CameraModel` (the same type) raises InputError instead.
    """

    K: np.ndarray
    dist: np.ndarray | None = None
    image_size: tuple[int, int] | None = None
    source: str = "unknown"

    def __post_init__(self) -> None:
        try:
            K = np.array(self.K, dtype=np.float64)
        except (TypeError, ValueError):
            raise GeometryError("camera matrix is not numeric") from None
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise GeometryError(f"camera matrix must be a finite 3x3 matrix, got shape {K.shape}")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise GeometryError(f"camera matrix has non-positive focal length ({K[0, 0]:g}, {K[1, 1]:g})")
        if abs(K[2, 2]) < 1e-12:
            raise GeometryError("camera matrix has K[2,2] = 0")
        K = K / K[2, 2]
        K.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", _distortion(self.dist))
        if self.image_size is not None:
            try:
                w, h = (int(v) for v in self.image_size)
            except (TypeError, ValueError):
                raise GeometryError(f"camera image_size {self.image_size!r} must be two integers [width, height]") from None
            object.__setattr__(self, "image_size", (w, h))
        object.__setattr__(self, "source", str(self.source))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], K: Any = None) -> "Camera":
        """The camera of a mapping ``{K, dist, image_size, source}`` (:meth:`as_dict`; the ``camera`` record of
        a geometry file); ``K`` is used when the mapping has none.  GeometryError when it is malformed."""
        if not isinstance(d, Mapping):
            raise GeometryError("camera must be a mapping with K, dist, image_size",
                                hint="K (3x3), dist (OpenCV order or null), image_size [width, height]")
        K = d.get("K", K)
        if K is None:
            raise GeometryError("camera has no K", hint="K (3x3), dist (OpenCV order or null), image_size [width, height]")
        size = d.get("image_size")
        return cls(K=K, dist=d.get("dist"), image_size=tuple(size) if size else None, source=d.get("source", "unknown"))

    # ------------------------------------------------------------------ properties
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def has_distortion(self) -> bool:
        return self.dist is not None

    @property
    def sensor_fov(self) -> "FOV":
        """The raw sensor: pixel centres 0 .. W-1, 0 .. H-1 (GeometryError without an image size)."""
        if self.image_size is None:
            raise GeometryError("the camera has no image size", hint="give image_size [width, height]")
        return FOV.from_image_size(*self.image_size)

    def with_K(self, K: np.ndarray, source: str | None = None) -> "Camera":
        """The same camera (distortion, image size) with intrinsics ``K`` (and ``source``)."""
        return dataclasses.replace(self, K=K, source=source or self.source)

    def scaled_to(self, image_size: tuple[int, int]) -> "Camera":
        """The same camera for an image resized to ``image_size`` (calibration made at another resolution)."""
        if self.image_size is None or tuple(image_size) == tuple(self.image_size):
            return dataclasses.replace(self, image_size=tuple(image_size))
        sx = image_size[0] / self.image_size[0]
        sy = image_size[1] / self.image_size[1]
        S = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])
        return dataclasses.replace(self, K=S @ self.K, image_size=tuple(image_size),
                                   source=self.source + f" (scaled {sx:.4g}x{sy:.4g})")

    def as_dict(self) -> dict[str, Any]:
        """``{K, source, dist, image_size}`` (lists; image_size only when known): the geometry file's record."""
        d: dict[str, Any] = {"K": self.K.tolist(), "source": self.source}
        d["dist"] = None if self.dist is None else self.dist.tolist()
        if self.image_size is not None:
            d["image_size"] = list(self.image_size)
        return d

    # ------------------------------------------------------------------ points (numpy: core/lens.py)
    def normalize(self, p_px: np.ndarray) -> np.ndarray:
        """Ideal pixels (..., 2) -> normalised image coordinates K^-1 [u, v, 1] (..., 2) (no distortion handling)."""
        return normalize_px(self.K, p_px)

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        """Normalised image coordinates (..., 2) -> ideal pixels (..., 2)."""
        return to_px(self.K, np.asarray(xy, dtype=np.float64))

    def distort_px(self, p_px: np.ndarray) -> np.ndarray:
        """Ideal pinhole pixels (..., 2) -> raw (distorted) pixels (a copy without distortion)."""
        p = np.asarray(p_px, dtype=np.float64)
        if self.dist is None or p.size == 0:
            return p.copy()
        return distort_px(self.K, self.dist, p)

    def undistort_px(self, p_px: np.ndarray) -> np.ndarray:
        """Raw (distorted) pixels (n, 2) -> ideal pinhole pixels (n, 2) (a copy without distortion).

        Rows the lens model cannot invert (beyond a fold of the polynomial: imaged by no ray of the model)
        are NaN; callers drop them (``np.isfinite(p).all(1)``)."""
        p = np.asarray(p_px, dtype=np.float64).reshape(-1, 2)
        if self.dist is None or p.size == 0:
            return p.copy()
        return undistort_px(self.K, self.dist, p)[0]

    def on_valid_sheet(self, p_px: np.ndarray) -> np.ndarray:
        """(n,) True for ideal pixels (n, 2) on the one-to-one part of the lens model (not beyond a fold)."""
        p = np.asarray(p_px, dtype=np.float64).reshape(-1, 2)
        if self.dist is None:
            return np.ones(p.shape[0], bool)
        return on_valid_sheet_px(self.K, self.dist, p)

    def ideal_fov(self, raw: "FOV | None" = None) -> "FOV":
        """Largest axis-aligned ideal rectangle whose re-distortion lies inside the raw rectangle ``raw``
        (default: the sensor), on the valid sheet of the model (:func:`ibvsplan.core.lens.ideal_rect`);
        ``raw`` itself without distortion.  GeometryError if there is none."""
        raw = self.sensor_fov if raw is None else raw
        if self.dist is None:
            return raw
        return FOV(*ideal_rect(self.K, self.dist, raw.as_tuple()))

    def undistorted_fov(self) -> tuple[float, float, float, float] | None:
        """:meth:`ideal_fov` of the sensor as (u_min, u_max, v_min, v_max), or None without distortion or
        image size."""
        if self.dist is None or self.image_size is None:
            return None
        return self.ideal_fov().as_tuple()


def _distortion(dist: Any) -> np.ndarray | None:
    """Distortion coefficients as a read-only (n,) array, n in 4, 5, 8, 12, 14; None for none or all zero."""
    if dist is None:
        return None
    try:
        d = np.array(dist, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise GeometryError("distortion coefficients are not numeric") from None
    if not np.all(np.isfinite(d)):
        raise GeometryError("distortion coefficients contain NaN or inf")
    if d.size not in N_COEFFS and d.size != 0:
        raise GeometryError(f"{d.size} distortion coefficients (OpenCV takes 4, 5, 8, 12 or 14)")
    if d.size == 0 or not np.any(d):
        return None
    d.setflags(write=False)
    return d


@dataclass(frozen=True)
class Geometry:
    """What the planner needs: matched points, depths up to zeta, G and g (paper eq. 3).

    Attributes
    ----------
    p0_px, p1_px : (m, 2) float64
        Point i in the initial (0) and goal (1) image, pixels, OpenCV origin.
    Z0_rel, Z1_rel : (m,) float64, > 0
        Depths of point i in frames 0 and 1, up to the common scale zeta.
    G_0_from_1 : (3, 3) float64
        Collineation K R_{0->1} K^-1, any non-zero scale or sign (normalised by the planner).
    g_0_from_1 : (3,) float64
        K t_{0->1}, same zeta as the depths.
    image_size : (width, height) in pixels.
    fov : optional explicit FOV (px); default is the whole image.
    ids : optional stable point ids (str), one per point, kept in every output.
    camera : optional :class:`Camera` (K, lens distortion, image size, source).  The planner uses it only
        for a geometry in undistorted pixels written in raw pixels (it re-distorts); K gives normalised
        coordinates and camera poses (``--normalized``, ``--camera-path``, demo/simulate/render), unless
        ``camera.source`` is ``"coarse-guess"``.
    pixels : ``"raw"`` | ``"undistorted"``: the pixels p0, p1 and fov are in (undistorted: the matched
        points were undistorted with ``camera``, so that G = K R K^-1 holds), or None (not stated: raw).
    output_pixels : ``"raw"`` | ``"undistorted"``: the pixels plans are written in (default raw: what the
        controller measures; only differs from ``pixels`` for an undistorted geometry), or None (not stated).
    meta : free-form extra keys from the file that no code reads (estimation report, notes, sources, ...).

    ``K`` (read-only property) is ``camera.K`` (or None).  ``Geometry(K=...)`` still works for one release
    (DeprecationWarning): it gives ``camera=Camera(K)`` (``K=None``: no camera; with ``camera`` too: that
    camera with this K), also through ``dataclasses.replace``.
    """

    p0_px: np.ndarray
    p1_px: np.ndarray
    Z0_rel: np.ndarray
    Z1_rel: np.ndarray
    G_0_from_1: np.ndarray
    g_0_from_1: np.ndarray
    image_size: tuple[int, int]
    fov: FOV | None = None
    ids: tuple[str, ...] | None = None
    camera: Camera | None = None
    pixels: str | None = None
    output_pixels: str | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        set_("p0_px", as_array(self.p0_px, (None, 2), "p0"))
        m = self.p0_px.shape[0]
        if m < 1:
            raise GeometryError("geometry has no points", hint="give at least one matched point (3+ recommended)")
        set_("p1_px", as_array(self.p1_px, (m, 2), "p1"))
        set_("Z0_rel", as_array(self.Z0_rel, (m,), "Z0"))
        set_("Z1_rel", as_array(self.Z1_rel, (m,), "Z1"))
        for name, z in (("Z0", self.Z0_rel), ("Z1", self.Z1_rel)):
            bad = np.flatnonzero(z <= 0)
            if bad.size:
                raise GeometryError(
                    f"{name} has {bad.size} depth(s) <= 0 (first at point {bad[0]}: {z[bad[0]]:g})",
                    hint="depths must be positive: the points must lie in front of both cameras",
                )
        set_("G_0_from_1", as_array(self.G_0_from_1, (3, 3), "G"))
        g_max = float(np.abs(self.G_0_from_1).max())
        # scale-free test (any non-zero scale is valid): det of G / max|G|, never det(G) itself, which
        # underflows for G x 1e-6 relative to the old absolute threshold and overflows for G x 1e150
        if g_max == 0.0 or abs(np.linalg.det(self.G_0_from_1 / g_max)) < 1e-12:
            raise GeometryError("G is singular", hint="G must be similar to a rotation (G = K R K^-1)")
        set_("g_0_from_1", as_array(self.g_0_from_1, (3,), "g"))
        try:
            w, h = (int(v) for v in self.image_size)
            if (w, h) != tuple(float(v) for v in self.image_size):
                raise ValueError
        except (TypeError, ValueError):
            raise GeometryError(f"image_size {self.image_size!r} must be two integers [width, height]") from None
        if w <= 1 or h <= 1:
            raise GeometryError(f"image_size {w}x{h} must be positive")
        set_("image_size", (w, h))
        if self.fov is not None and not isinstance(self.fov, FOV):
            set_("fov", FOV(**dict(self.fov)))
        if self.ids is not None:
            ids = tuple(str(i) for i in self.ids)
            if len(ids) != m:
                raise GeometryError(f"ids has {len(ids)} entries, expected {m}")
            if len(set(ids)) != m:
                raise GeometryError("ids must be unique")
            set_("ids", ids)
        set_("meta", dict(self.meta))
        self._lens_fields()

    def _lens_fields(self) -> None:
        """Check ``camera``, ``pixels``, ``output_pixels``; take them from ``meta`` where an older caller put
        them there (DeprecationWarning)."""
        moved = [k for k in ("pixels", "output_pixels", "camera") if k in self.meta]
        if moved:
            warnings.warn(f"Geometry meta key(s) {', '.join(moved)} are typed fields now: give Geometry(pixels=..., "
                          "output_pixels=..., camera=Camera(...))", DeprecationWarning, stacklevel=5)
            meta = dict(self.meta)
            for k in moved:
                v = meta.pop(k)
                if getattr(self, k) is not None:
                    raise GeometryError(f"{k} is given twice (as a field and in meta)")
                object.__setattr__(self, k, Camera.from_dict(v, self.K) if k == "camera" and v is not None else v)
            object.__setattr__(self, "meta", meta)
        if self.camera is not None and not isinstance(self.camera, Camera):
            raise GeometryError(f"camera must be a Camera, got {type(self.camera).__name__}")
        for k in ("pixels", "output_pixels"):
            v = getattr(self, k)
            if v is not None and v not in PIXELS:
                raise GeometryError(f"{k} is {v!r}, expected one of {', '.join(PIXELS)}")

    @property
    def K(self) -> np.ndarray | None:
        """The intrinsics (3, 3) of ``camera`` (K[2, 2] = 1), or None without a camera."""
        return None if self.camera is None else self.camera.K

    @property
    def m(self) -> int:
        """Number of points."""
        return int(self.p0_px.shape[0])

    @property
    def full_fov(self) -> FOV:
        """The explicit ``fov`` if given, else the whole image."""
        return self.fov if self.fov is not None else FOV.from_image_size(*self.image_size)

    @property
    def point_ids(self) -> tuple[str, ...]:
        """Stable ids, defaulting to the input order ``"0" .. "m-1"``."""
        return self.ids if self.ids is not None else tuple(str(i) for i in range(self.m))


_NO_K = object()


def _deprecated_K(init):
    """``Geometry(K=...)``, kept for one release: the camera with that K (see :class:`Geometry`)."""

    @functools.wraps(init)
    def __init__(self, *args: Any, K: Any = _NO_K, **kwargs: Any) -> None:
        if K is not _NO_K:
            warnings.warn("Geometry(K=...) is deprecated: give camera=Camera(K)", DeprecationWarning, stacklevel=2)
            cam = kwargs.get("camera")
            kwargs["camera"] = None if K is None else Camera(K) if cam is None else cam.with_K(K)
        init(self, *args, **kwargs)

    return __init__


Geometry.__init__ = _deprecated_K(Geometry.__init__)  # type: ignore[method-assign]


@dataclass(frozen=True)
class Plan:
    """A planned image-point path (paper sec. III), sampled at T values of tau.

    Attributes
    ----------
    tau : (T,) in [0, 1], increasing, tau[0] = 0, tau[-1] = 1.
    p_px : (T, m, 2) planned pixels [u, v] of each point (OpenCV origin).
    Z_rel : (T, m) planned depths, up to the geometry's zeta.
    G_0_from_tau : (T, 3, 3) interpolated collineation G(tau) (eq. 4).
    g_0_from_tau : (T, 3) planned translation g(tau), same zeta.
    delta_g : (T, 3) visibility correction in frame tau (eq. 7; zero for a, b).
    algorithm : registry name (``a``, ``b``, ``c``, ``cmin``).
    fov : the FOV the plan was constrained to (after margins).
    fov_full : the FOV before margins.
    margins : the margins applied.
    t_s : optional (T,) seconds, when a duration was given.
    p_dot_px, Z_dot_rel : optional (T, m, 2), (T, m) rates of p_px and Z_rel along the plan's *clock*:
        d/dt (px/s, depth units/s) when ``t_s`` is set, d/dtau (px, depth units per unit tau) otherwise
        (see :attr:`clock`).  Exact derivatives of the planned path, not differences of the samples.
    p_ddot_px, Z_ddot_rel : optional second derivatives along the same clock.
    xy_n, xy_dot_n : optional (T, m, 2) normalised image coordinates K^-1 [u, v, 1] of the *undistorted*
        pixels (ViSP's x, y) and their rate along the clock; set by :func:`ibvsplan.core.kinematics.with_normalized`.
    endpoint_residual_px : max over points of |model end point - measured p1| (px), blended out.
    warnings : human-readable warnings collected while planning.
    ids : point ids, one per point.
    info : extra numbers (theta_deg, selected point, ...).
    """

    tau: np.ndarray
    p_px: np.ndarray
    Z_rel: np.ndarray
    G_0_from_tau: np.ndarray
    g_0_from_tau: np.ndarray
    delta_g: np.ndarray
    algorithm: str
    fov: FOV
    fov_full: FOV
    margins: Margins
    ids: tuple[str, ...]
    image_size: tuple[int, int]
    t_s: np.ndarray | None = None
    endpoint_residual_px: float = 0.0
    warnings: tuple[str, ...] = ()
    info: Mapping[str, Any] = field(default_factory=dict)
    p_dot_px: np.ndarray | None = None
    Z_dot_rel: np.ndarray | None = None
    p_ddot_px: np.ndarray | None = None
    Z_ddot_rel: np.ndarray | None = None
    xy_n: np.ndarray | None = None
    xy_dot_n: np.ndarray | None = None
    #: internal: the maker guarantees that the (T, m) arrays are finite (the planner: finite inputs and
    #: depths checked > 0), so their finiteness scan is skipped; shapes are always checked
    finite_by_construction: InitVar[bool] = False

    def __post_init__(self, finite_by_construction: bool = False) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        chk = not finite_by_construction
        set_("tau", as_array(self.tau, (None,), "tau"))
        T = self.tau.shape[0]
        set_("p_px", as_array(self.p_px, (T, None, 2), "p_px", check_finite=chk))
        m = self.p_px.shape[1]
        set_("Z_rel", as_array(self.Z_rel, (T, m), "Z_rel", check_finite=chk))
        set_("G_0_from_tau", as_array(self.G_0_from_tau, (T, 3, 3), "G_0_from_tau"))
        set_("g_0_from_tau", as_array(self.g_0_from_tau, (T, 3), "g_0_from_tau"))
        set_("delta_g", as_array(self.delta_g, (T, 3), "delta_g"))
        if self.t_s is not None:
            set_("t_s", as_array(self.t_s, (T,), "t_s"))
        for name, shape in (("p_dot_px", (T, m, 2)), ("Z_dot_rel", (T, m)), ("p_ddot_px", (T, m, 2)),
                            ("Z_ddot_rel", (T, m)), ("xy_n", (T, m, 2)), ("xy_dot_n", (T, m, 2))):
            if getattr(self, name) is not None:
                set_(name, as_array(getattr(self, name), shape, name, check_finite=chk))
        if len(self.ids) != m:
            raise GeometryError(f"plan has {m} points but {len(self.ids)} ids")
        set_("ids", tuple(self.ids))
        set_("warnings", tuple(self.warnings))
        set_("info", dict(self.info))

    @property
    def T(self) -> int:
        return int(self.tau.shape[0])

    @property
    def m(self) -> int:
        return int(self.p_px.shape[1])

    @property
    def clock(self) -> str:
        """``"t"`` (seconds) when the plan has a duration, else ``"tau"``: the variable of the rates and of :meth:`sample`."""
        return "t" if self.t_s is not None else "tau"

    @property
    def has_rates(self) -> bool:
        """True when the plan carries exact velocities (``p_dot_px``, ``Z_dot_rel``)."""
        return self.p_dot_px is not None and self.Z_dot_rel is not None

    def sample(self, t: Any, *, duration_s: float | None = None) -> PlanSample:
        """s*(t), its rate and Z at any times: a :class:`ibvsplan.core.sampling.PlanSample`.

        ``t`` (scalar or (N,)): seconds when the plan has a duration (``t_s``), else tau in [0, 1]; with
        ``duration_s`` an untimed plan is timed by the quintic law over that many seconds (t in seconds).
        Exact at the plan's own samples (positions and rates); in between, the piecewise cubic Hermite
        interpolant of the positions and exact rates (C^1, error O(h^4)).  Outside the range: the end
        value with zero rate.  Vectorised over t, numpy only (:func:`ibvsplan.core.sampling.sample_plan`).
        """
        return sample_plan(self, t, duration_s=duration_s)

    @property
    def clearance_px(self) -> np.ndarray:
        """(T, m) signed distance to the border of ``fov`` (after margins)."""
        return self.fov.clearance(self.p_px)

    @property
    def min_clearance_px(self) -> float:
        return float(self.clearance_px.min())

    @property
    def visible(self) -> bool:
        """Paper Def. 3.3 against the margin-reduced FOV (1e-6 px slack)."""
        return bool(self.min_clearance_px >= -1e-6)

    @property
    def max_image_step_px(self) -> float:
        """Largest displacement of any point between consecutive samples (px)."""
        if self.T < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.p_px, axis=0), axis=-1).max())
