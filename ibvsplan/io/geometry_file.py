"""The geometry file (YAML): what the planner needs, written by ``ibvsplan estimate``.

Keys (a contract, see README "File formats"):

``p0``, ``p1``   m x [u, v] pixels in the initial / goal image
``Z0``, ``Z1``   m depths, up to one scale zeta
``G``            3x3 collineation K R K^-1, any scale
``g``            3-vector K t, same zeta as the depths
``image_size``   [width, height]
``fov``          optional {u_min, u_max, v_min, v_max} pixels
``ids``          optional m point ids (kept in every output)
``K``            optional 3x3 intrinsics (``Geometry.camera.K``: normalised coordinates, camera poses,
                 demo/simulate/render)
``pixels``       optional ``raw`` | ``undistorted``: the pixels of p0, p1, fov (``Geometry.pixels``)
``output_pixels`` optional ``raw`` | ``undistorted``: the pixels plans are written in
``camera``       optional {K, source, dist, image_size} or null: the camera (``Geometry.camera``, with
                 its lens distortion and where it came from; K defaults to the top-level ``K``)

``pixels``, ``output_pixels`` and ``camera`` are written together, after ``K``: when the geometry states its
pixels (``estimate`` always does) or its camera is more than a K; a geometry with only a K (synthetic
scenes) keeps only ``K``, so files keep their bytes.  Any other key is kept in ``Geometry.meta`` and written
back unchanged.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..errors import GeometryError, InputError
from ..types import FOV, Camera, Geometry
from .atomic import write_text_atomic
from .yamlio import dump_yaml, load_yaml_file

__all__ = ["load_geometry", "save_geometry", "geometry_from_dict", "geometry_to_dict", "GEOMETRY_KEYS"]

REQUIRED = ("p0", "p1", "Z0", "Z1", "G", "g", "image_size")
LENS_KEYS = ("pixels", "output_pixels", "camera")
GEOMETRY_KEYS = REQUIRED + ("fov", "ids", "K") + LENS_KEYS


def geometry_from_dict(d: Any, where: str = "<geometry>") -> Geometry:
    """Build a validated Geometry from a parsed YAML mapping (errors name the file and key)."""
    if not isinstance(d, dict):
        raise InputError("geometry file must be a YAML mapping with keys " + ", ".join(REQUIRED), where=where)
    missing = [k for k in REQUIRED if k not in d]
    if missing:
        raise InputError(
            f"geometry file lacks key(s) {', '.join(missing)}",
            where=where,
            hint="required: " + ", ".join(REQUIRED),
        )
    fov = d.get("fov")
    try:
        if fov is not None:
            if not isinstance(fov, dict) or set(fov) != {"u_min", "u_max", "v_min", "v_max"}:
                raise GeometryError("fov must be a mapping with u_min, u_max, v_min, v_max", where=f"{where}:fov")
            fov = FOV(**{k: float(v) for k, v in fov.items()})
        meta = {k: v for k, v in d.items() if k not in GEOMETRY_KEYS}
        return Geometry(
            p0_px=d["p0"],
            p1_px=d["p1"],
            Z0_rel=d["Z0"],
            Z1_rel=d["Z1"],
            G_0_from_1=d["G"],
            g_0_from_1=d["g"],
            image_size=tuple(d["image_size"]) if isinstance(d["image_size"], (list, tuple)) else d["image_size"],
            fov=fov,
            ids=d.get("ids"),
            camera=_camera_from_dict(d, where),
            pixels=d.get("pixels"),
            output_pixels=d.get("output_pixels"),
            meta=meta,
        )
    except GeometryError as exc:
        if exc.where is None:
            exc = GeometryError(exc.what, where=where, hint=exc.hint)
        raise exc from None
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"malformed geometry value ({exc})", where=where) from None


def _camera_from_dict(d: dict, where: str) -> Camera | None:
    """The camera of a geometry file: its ``camera`` record (K defaulting to the top-level ``K``), else a bare
    camera of ``K``, else None.  GeometryError when the record is malformed or its K is not the file's ``K``."""
    K, rec = d.get("K"), d.get("camera")
    if rec is None and d.get("pixels") == "undistorted" and d.get("output_pixels", "raw") == "raw":
        # a bare K says nothing of the lens: the raw pixels to write cannot be computed
        raise GeometryError("the camera (K, dist, image_size) is missing from a geometry in undistorted pixels",
                            where=where, hint="re-run ibvsplan estimate, or set pixels: raw")
    if rec is None:
        return None if K is None else _checked(lambda: Camera(K), f"{where}:K")
    cam = _checked(lambda: Camera.from_dict(rec, K), f"{where}:camera")
    if K is not None:
        top = _checked(lambda: Camera(K), f"{where}:K").K
        if not np.allclose(top, cam.K, rtol=1e-9, atol=1e-9):
            raise GeometryError("K and camera.K differ", where=where, hint="give the camera's K in both (or drop K)")
    return cam


def _checked(make, where: str):
    """``make()``, its GeometryError (without a place) named at ``where``; a malformed value is GeometryError."""
    try:
        return make()
    except GeometryError as exc:
        raise GeometryError(exc.what, where=exc.where or where, hint=exc.hint) from None
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"malformed camera value ({exc})", where=where) from None


def _writes_lens_keys(geom: Geometry) -> bool:
    """``pixels``, ``output_pixels``, ``camera`` go in the file when the geometry states its pixels or its camera
    is more than a K (a bare K, as in synthetic geometries, is written as ``K`` alone)."""
    cam = geom.camera
    bare = cam is None or (cam.dist is None and cam.image_size is None and cam.source == "unknown")
    return geom.pixels is not None or geom.output_pixels is not None or not bare


def geometry_to_dict(geom: Geometry) -> dict[str, Any]:
    """The YAML mapping for ``geom`` (inverse of geometry_from_dict)."""
    d: dict[str, Any] = {
        "p0": geom.p0_px,
        "p1": geom.p1_px,
        "Z0": geom.Z0_rel,
        "Z1": geom.Z1_rel,
        "G": geom.G_0_from_1,
        "g": geom.g_0_from_1,
        "image_size": list(geom.image_size),
    }
    if geom.fov is not None:
        d["fov"] = geom.fov.as_dict()
    if geom.ids is not None:
        d["ids"] = list(geom.ids)
    if geom.camera is not None:
        d["K"] = geom.camera.K
    if _writes_lens_keys(geom):
        d["pixels"] = geom.pixels or "raw"
        d["output_pixels"] = geom.output_pixels or "raw"
        d["camera"] = None if geom.camera is None else geom.camera.as_dict()
    d.update(geom.meta)
    return d


def load_geometry(path: "str | os.PathLike[str]") -> Geometry:
    """Read and validate a geometry YAML file (``-`` = stdin); aliases and files above the size cap
    (``ibvsplan.io.yamlio.max_file_bytes``) are refused."""
    return geometry_from_dict(load_yaml_file(path, "geometry file", allow_aliases=False), where=str(path))


def check_geometry_path(path: "str | os.PathLike[str]") -> None:
    """A geometry file is YAML: ``*.yaml``, ``*.yml`` or ``-`` (InputError otherwise, before any work)."""
    from pathlib import Path

    s = str(path)
    if s != "-" and Path(s).suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"a geometry file is YAML, not {Path(s).suffix or '(no suffix)'!r}", where=s,
                         hint="name the output *.yaml (or - for stdout)")


def save_geometry(geom: Geometry, path: "str | os.PathLike[str]") -> None:
    """Write ``geom`` as YAML, atomically (``-`` = stdout); same geometry -> same bytes."""
    check_geometry_path(path)
    write_text_atomic(path, "# ibvsplan geometry file (Z0, Z1, g share one unknown scale zeta)\n" + dump_yaml(geometry_to_dict(geom)))
