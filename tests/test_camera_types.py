"""Typed contracts (issue 18): one camera type, Geometry.camera / pixels / output_pixels instead of meta keys,
the geometry file's bytes, known_K without a fake geometry, one source for the camera poses, no import circle
around types.py and the core."""

from __future__ import annotations

import ast
import dataclasses
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from ibvsplan.errors import GeometryError, InputError
from ibvsplan.estimation.camera import CameraModel, coarse_camera
from ibvsplan.io.geometry_file import geometry_from_dict, geometry_to_dict, load_geometry, save_geometry
from ibvsplan.synthetic import paper_replica
from ibvsplan.types import Camera, Geometry

PKG = Path(__file__).resolve().parents[1] / "ibvsplan"
K = np.array([[535.0, 0, 319.5], [0, 535.0, 239.5], [0, 0, 1]])
D = [-0.169, -0.112, 0.0, 0.0, 0.0]


# ---------------------------------------------------------------------------------------------- the camera
def test_camera_normalises_and_validates():
    cam = Camera(2.0 * K, D, (640, 480), "file:c.yaml")
    assert np.array_equal(cam.K, K) and not cam.K.flags.writeable and cam.dist.tolist() == D
    assert (cam.fx, cam.cy, cam.has_distortion) == (535.0, 239.5, True)
    assert Camera(K, [0, 0, 0, 0, 0]).dist is None and Camera(K, []).dist is None  # no distortion -> None
    for bad, needle in (([[1, 2], [3, 4]], "finite 3x3"), (np.diag([-1.0, 1, 1]), "non-positive focal"),
                        (np.diag([1.0, 1, 0]), "K[2,2] = 0"), ("abc", "not numeric")):
        with pytest.raises(GeometryError, match=re.escape(needle)):
            Camera(bad)
    with pytest.raises(GeometryError, match="3 distortion coefficients"):
        Camera(K, [0.1, 0.2, 0.3])


def test_camera_model_is_the_camera_with_input_errors():
    cam = CameraModel(K, D, (640, 480), "bag:/cam/camera_info")
    assert isinstance(cam, Camera) and isinstance(cam.with_K(2 * K), CameraModel)
    with pytest.raises(InputError) as e:
        CameraModel(np.diag([-1.0, 1, 1]), source="file:x.yaml")
    assert e.value.where == "file:x.yaml" and "non-positive focal" in e.value.what
    assert coarse_camera((640, 480)).source == "coarse-guess"
    # a calibration made at twice the resolution: K scaled about the pixel centres, the lens kept
    half = cam.scaled_to((320, 240))
    assert half.image_size == (320, 240) and np.array_equal(half.dist, cam.dist)
    assert np.allclose(half.K, [[267.5, 0, 159.5], [0, 267.5, 119.5], [0, 0, 1]])


def test_camera_lens_round_trip_and_dict():
    cam = Camera(K, D, (640, 480), "t")
    p = np.array([[100.0, 120.0], [320.0, 240.0], [600.0, 50.0]])
    assert np.abs(cam.undistort_px(cam.distort_px(p)) - p).max() < 1e-6
    assert np.array_equal(Camera(K).distort_px(p), p)  # no distortion: identity
    assert Camera.from_dict(cam.as_dict()).as_dict() == cam.as_dict()
    assert list(cam.as_dict()) == ["K", "source", "dist", "image_size"]  # the geometry file's order
    assert Camera.from_dict({"dist": None}, K=K).source == "unknown"  # K from the file's top level
    with pytest.raises(GeometryError, match="camera has no K"):
        Camera.from_dict({"dist": D})


# ---------------------------------------------------------------------------------------------- Geometry
def _geometry(**kw) -> Geometry:
    g = paper_replica().geometry()
    return dataclasses.replace(g, **kw)


def test_geometry_camera_field_and_deprecated_K():
    g = paper_replica().geometry()
    assert isinstance(g.camera, Camera) and np.array_equal(g.K, paper_replica().K)
    assert (g.pixels, g.output_pixels) == (None, None) and "camera" not in g.meta
    with pytest.warns(DeprecationWarning, match="camera=Camera"):
        old = Geometry(p0_px=g.p0_px, p1_px=g.p1_px, Z0_rel=g.Z0_rel, Z1_rel=g.Z1_rel, G_0_from_1=g.G_0_from_1,
                       g_0_from_1=g.g_0_from_1, image_size=g.image_size, K=2 * g.K)
    assert np.array_equal(old.K, g.K) and old.camera.source == "unknown"
    with pytest.warns(DeprecationWarning):
        assert dataclasses.replace(g, K=None).camera is None  # replace(K=None) still drops the intrinsics
    lens = Camera(g.K, D, g.image_size, "t")
    with pytest.warns(DeprecationWarning):
        assert dataclasses.replace(_geometry(camera=lens), K=3 * g.K).camera.dist.tolist() == D  # K changes, lens stays
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert dataclasses.replace(g, camera=lens).camera is lens  # the new way warns nothing
    with pytest.raises(GeometryError, match="pixels is 'distorted'"):
        _geometry(pixels="distorted")
    with pytest.raises(GeometryError, match="camera must be a Camera"):
        _geometry(camera=g.K)


def test_old_meta_keys_move_to_the_typed_fields():
    g = paper_replica().geometry()
    rec = Camera(g.K, D, g.image_size, "file:c.yaml").as_dict()
    with pytest.warns(DeprecationWarning, match="typed fields"):
        m = _geometry(camera=None, meta={"pixels": "undistorted", "output_pixels": "raw", "camera": rec, "note": 1})
    assert (m.pixels, m.output_pixels, m.camera.source, m.meta) == ("undistorted", "raw", "file:c.yaml", {"note": 1})


# ---------------------------------------------------------------------------------------------- the file
#: the key order of a geometry written by `estimate` before the typed fields (the file's contract)
ESTIMATE_KEYS = ["p0", "p1", "Z0", "Z1", "G", "g", "image_size", "fov", "ids", "K", "pixels", "output_pixels", "camera",
                 "zeta_note", "estimation"]


def test_geometry_file_keeps_its_keys_and_bytes(tmp_path):
    g = paper_replica().geometry()
    # a synthetic geometry (a bare K): no lens keys, as before
    assert list(geometry_to_dict(g)) == ["p0", "p1", "Z0", "Z1", "G", "g", "image_size", "K", "source", "zeta"]
    est = _geometry(camera=Camera(g.K, D, g.image_size, "file:c.yaml"), pixels="undistorted", output_pixels="raw",
                    fov=g.full_fov, ids=tuple(f"k{i}" for i in range(g.m)), meta={"zeta_note": "z", "estimation": {"x": 1}})
    d = geometry_to_dict(est)
    assert list(d) == ESTIMATE_KEYS
    assert d["camera"] == {"K": g.K.tolist(), "source": "file:c.yaml", "dist": D, "image_size": list(g.image_size)}
    save_geometry(est, tmp_path / "a.yaml")
    back = load_geometry(tmp_path / "a.yaml")
    assert (back.pixels, back.output_pixels, back.camera.source, back.meta) == ("undistorted", "raw", "file:c.yaml",
                                                                                 est.meta)
    save_geometry(back, tmp_path / "b.yaml")
    assert (tmp_path / "a.yaml").read_bytes() == (tmp_path / "b.yaml").read_bytes()
    # estimated without K (a calibration-free route): camera null, no K
    nok = geometry_to_dict(dataclasses.replace(est, camera=None, pixels="raw"))
    assert nok["camera"] is None and "K" not in nok and list(nok) == [k for k in ESTIMATE_KEYS if k != "K"]
    assert geometry_from_dict(nok).camera is None


# ---------------------------------------------------------------------------------------------- users
def test_known_K_takes_a_camera_a_geometry_or_none():
    from ibvsplan.core.kinematics import known_K

    g = paper_replica().geometry()
    assert np.array_equal(known_K(g, "--normalized"), g.K) and np.array_equal(known_K(g.camera, "x"), g.K)
    with pytest.raises(InputError, match="has none"):
        known_K(None, "--camera-path")
    with pytest.raises(InputError, match="coarse guess"):
        known_K(_geometry(camera=Camera(g.K, source="coarse-guess")), "--normalized")


def test_raw_output_camera_reads_the_typed_fields():
    from ibvsplan.core.lens import raw_output_camera

    g = paper_replica().geometry()
    lens = Camera(g.K, D, None, "t")
    assert raw_output_camera(g) is None  # raw pixels
    assert raw_output_camera(_geometry(camera=lens, pixels="undistorted", output_pixels="undistorted")) is None
    cam = raw_output_camera(_geometry(camera=lens, pixels="undistorted"))
    assert cam.dist.tolist() == D and cam.image_size == g.image_size  # the sensor defaults to the geometry's
    with pytest.raises(GeometryError, match="missing"):
        raw_output_camera(_geometry(camera=None, pixels="undistorted"))


def test_figures_and_tum_file_share_the_camera_poses():
    from ibvsplan.core.kinematics import camera_frames, camera_poses, quaternions_from_rotations
    from ibvsplan.core.planner import plan
    from ibvsplan.viz.figures import plan_camera_path

    sc = paper_replica()
    p = plan(sc.geometry(), "cmin", samples=31)
    C, R = plan_camera_path(p, sc.K)
    C2, q = camera_poses(p, sc.K)
    assert np.array_equal(C, C2) and np.array_equal(quaternions_from_rotations(R), q)
    # G(tau) of any scale and sign gives the same poses (det normalised before the projection onto SO(3))
    neg = dataclasses.replace(p, G_0_from_tau=-2.0 * p.G_0_from_tau)
    assert np.allclose(camera_frames(neg, sc.K)[1], R, atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0) and np.allclose(R[-1], sc.R_0_from_1, atol=1e-9)


# ---------------------------------------------------------------------------------------------- imports
def _imports(path: Path, module: str) -> set[str]:
    """Every ibvsplan module imported by ``path`` (module level and inside functions)."""
    pkg = module.rsplit(".", 1)[0] if path.name != "__init__.py" else module
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("ibvsplan")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            if base.startswith("ibvsplan"):
                out.add(base)
                out |= {f"{base}.{a.name}" for a in node.names}
    return out


def test_types_and_core_are_in_no_import_circle():
    mods = {}
    for f in PKG.rglob("*.py"):
        name = ".".join(("ibvsplan",) + f.relative_to(PKG).with_suffix("").parts).removesuffix(".__init__")
        mods[name] = f
    def inside(a: str, b: str) -> bool:  # a package and its own modules (the algorithm registry) are one unit
        return a.startswith(b + ".") or b.startswith(a + ".")

    graph = {m: {i for i in _imports(f, m) if i in mods and i != m and not inside(i, m)} for m, f in mods.items()}

    def reaches(a: str, b: str) -> bool:
        seen, todo = set(), [a]
        while todo:
            for n in graph[todo.pop()] - seen:
                if n == b:
                    return True
                seen.add(n)
                todo.append(n)
        return False

    ours = [m for m in mods if m == "ibvsplan.types" or m.startswith("ibvsplan.core")]
    circles = [(m, i) for m in ours for i in graph[m] if reaches(i, m)]
    assert not circles, circles
    # types.py imports only the leaf math of the core: nothing that plans or reads files
    assert {i for i in graph["ibvsplan.types"]} <= {"ibvsplan.errors", "ibvsplan.core", "ibvsplan.core.lens",
                                                    "ibvsplan.core.sampling"}
