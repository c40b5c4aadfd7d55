"""Camera calibration files -> the camera (:class:`ibvsplan.types.Camera`, as its input-side
:class:`ibvsplan.estimation.camera.CameraModel`: a bad value is InputError, exit 3, naming the file).

Formats (detected from the content):

* ROS ``camera_info`` YAML (camera_calibration / camera_info_manager): ``image_width``,
  ``image_height``, ``camera_matrix: {rows, cols, data}``, ``distortion_model``,
  ``distortion_coefficients: {rows, cols, data}``.  Also a plain YAML/JSON with ``K`` (9 or 3x3)
  and optional ``D``, ``width``, ``height`` (a CameraInfo message dumped by ``rostopic echo``).
* OpenCV FileStorage YAML (``%YAML:1.0``) or XML (``<opencv_storage>``) with ``camera_matrix``
  (or ``cameraMatrix``, ``K``), optional ``distortion_coefficients`` (``dist_coeffs``, ``distCoeffs``,
  ``D``) and ``image_width``/``image_height``.
* ViSP ``camera.xml`` (vpXmlParserCamera): ``px, py, u0, v0`` and ``kud`` (undistorted -> distorted
  radial coefficient, i.e. OpenCV k1: ViSP's u = u0 + px x (1 + kud r^2)) of the first ``<model>``,
  preferring ``perspectiveProjWithDistortion``; ``image_width``/``image_height`` of its ``<camera>``.
* ViSP vpCameraParameters as JSON (or YAML): ``px, py, u0, v0``, ``model`` (``kud`` with a
  ``...WithDistortion`` model), optional ``w, h`` (the RBT tracker's ``cam.json``).
* ViSP model-based tracker configuration (vpMbtXmlGenericParser, ``<conf><camera><u0/><v0/><px/><py/>``):
  a pinhole camera (the tracker reads no distortion there), no image size.

Fisheye (``equidistant``) models are not supported (InputError).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["load_camera", "camera_info_yaml", "write_camera_info"]


def _mat(v, where, name):
    if isinstance(v, dict) and "data" in v:
        a = np.asarray(v["data"], float)
        r, c = int(v.get("rows", 0) or 0), int(v.get("cols", 0) or 0)
        if r and c and a.size == r * c:
            a = a.reshape(r, c)
        return a
    try:
        return np.asarray(v, float)
    except (TypeError, ValueError):
        raise InputError(f"{name} is not numeric", where=where) from None


def _from_mapping(d: dict, where: str):
    from ..estimation.camera import CameraModel

    keys = {k.lower(): k for k in d}
    kname = next((keys[k] for k in ("camera_matrix", "cameramatrix", "k", "intrinsics") if k in keys), None)
    if kname is None and all(k in keys for k in ("px", "py", "u0", "v0")):
        return _visp_mapping(d, keys, where)
    if kname is None:
        raise InputError("calibration file has no camera_matrix", where=where,
                         hint="expected a ROS camera_info YAML (camera_matrix, distortion_coefficients), an OpenCV "
                              "FileStorage with camera_matrix, or a ViSP camera (camera.xml, or JSON with px, py, u0, v0)")
    K = _mat(d[kname], where, "camera_matrix").reshape(-1)
    if K.size != 9:
        raise InputError(f"camera_matrix has {K.size} values, expected 9", where=where)
    model = str(d.get(keys.get("distortion_model", ""), "") or "").lower()
    if model in ("equidistant", "fisheye", "kannala_brandt"):
        raise InputError(f"distortion model {model!r} (fisheye) is not supported", where=where,
                         hint="rectify the images first, or give a plumb_bob / rational_polynomial calibration")
    dname = next((keys[k] for k in ("distortion_coefficients", "dist_coeffs", "distcoeffs", "d", "distortion") if k in keys), None)
    dist = None
    if dname is not None and d[dname] is not None:
        dist = _mat(d[dname], where, "distortion_coefficients").reshape(-1)
    w = d.get(keys.get("image_width", keys.get("width", "")), None)
    h = d.get(keys.get("image_height", keys.get("height", "")), None)
    size = (int(w), int(h)) if w and h else None
    return CameraModel(K=K.reshape(3, 3), dist=dist, image_size=size, source=f"file:{where}")


def _visp_mapping(d: dict, keys: dict, where: str):
    """ViSP vpCameraParameters as JSON/YAML (e.g. the RBT tracker's cam.json): ``px, py, u0, v0``, ``model``
    (``...WithDistortion``: ``kud`` = OpenCV k1, as in camera.xml; Kannala-Brandt: not supported), optional
    image size ``w, h`` (or ``width, height``, ``image_width, image_height``)."""
    from ..estimation.camera import CameraModel

    def num(name):
        v = d[keys[name]]
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise InputError(f"ViSP camera {name} is not a number: {v!r}", where=where) from None
        if not np.isfinite(x):
            raise InputError(f"ViSP camera {name} is not finite: {v!r}", where=where)
        return x

    model = str(d.get(keys.get("model", ""), "") or "")
    if "kannala" in model.lower():
        raise InputError(f"ViSP camera model {model!r} (fisheye) is not supported", where=where,
                         hint="rectify the images first, or give a perspective calibration")
    px, py, u0, v0 = num("px"), num("py"), num("u0"), num("v0")
    kud = num("kud") if ("withdistortion" in model.lower().replace("_", "") and "kud" in keys) else 0.0
    size = None
    for wk, hk in (("w", "h"), ("width", "height"), ("image_width", "image_height")):
        if wk in keys and hk in keys:
            try:
                w, h = int(d[keys[wk]]), int(d[keys[hk]])
            except (TypeError, ValueError):
                break
            size = (w, h) if w > 0 and h > 0 else None
            break
    K = np.array([[px, 0, u0], [0, py, v0], [0, 0, 1.0]])
    return CameraModel(K=K, dist=[kud, 0, 0, 0, 0] if kud else None, image_size=size, source=f"file:{where}")


def _opencv_filestorage(path: Path):
    import cv2

    from .images import quiet_stderr

    fs = None
    try:  # on garbage OpenCV's parser raises (cv2.error, or SystemError from the bindings) and prints
        with quiet_stderr():
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
            if not fs.isOpened():
                return None
            d = {}
            for name in ("camera_matrix", "cameraMatrix", "K", "distortion_coefficients", "dist_coeffs", "distCoeffs", "D",
                         "image_width", "image_height", "distortion_model"):
                node = fs.getNode(name)
                if node.empty():
                    continue
                if node.isString():
                    d[name] = node.string()
                elif node.isInt() or node.isReal():
                    d[name] = node.real()
                else:
                    m = node.mat()
                    if m is not None:
                        d[name] = m
            return d or None
    except (cv2.error, SystemError) as exc:
        from .images import cv_error_reason

        raise InputError(f"cannot parse the OpenCV FileStorage camera file ({cv_error_reason(exc)})", where=str(path),
                         hint="expected camera_matrix (and distortion_coefficients) in OpenCV YAML/XML, or a ViSP camera.xml") from None
    finally:
        if fs is not None:
            fs.release()


def _visp_xml(text: str, where: str):
    from ..estimation.camera import CameraModel
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(f"camera XML is malformed ({exc})", where=where) from None
    cams = [c for c in root.iter("camera") if c.find("model") is not None or c.find("px") is not None]
    if not cams:
        raise InputError("ViSP camera XML has no <camera> with <model> or <px>", where=where,
                         hint="expected a vpXmlParserCamera file (<camera><model>...) or a tracker config (<conf><camera><px>...)")
    cam = cams[0]
    models = cam.findall("model")
    if models:  # vpXmlParserCamera: one <model> per projection model
        models.sort(key=lambda m: 0 if (m.findtext("type") or "").strip() == "perspectiveProjWithDistortion" else 1)
        m = models[0]
        with_dist = (m.findtext("type") or "").strip() == "perspectiveProjWithDistortion"
        kind = "ViSP camera XML"
    else:  # model-based tracker config (vpMbtXmlGenericParser): <camera> holds u0, v0, px, py, no distortion
        m, with_dist, kind = cam, False, "ViSP tracker XML <camera>"

    def num(tag, default=None):
        t = m.findtext(tag)
        if t is None or not t.strip():
            if default is None:
                raise InputError(f"{kind} lacks <{tag}>", where=where, hint="it needs px, py, u0 and v0")
            return default
        try:
            return float(t)
        except ValueError:
            raise InputError(f"{kind} <{tag}> is not a number: {t.strip()!r}", where=where) from None

    px, py, u0, v0 = num("px"), num("py"), num("u0"), num("v0")
    kud = num("kud", 0.0) if with_dist else 0.0
    w = cam.findtext("image_width") or cam.findtext("width")
    h = cam.findtext("image_height") or cam.findtext("height")
    try:
        size = (int(w), int(h)) if w and h and int(w) > 0 and int(h) > 0 else None
    except ValueError:
        size = None
    K = np.array([[px, 0, u0], [0, py, v0], [0, 0, 1.0]])
    return CameraModel(K=K, dist=[kud, 0, 0, 0, 0] if kud else None, image_size=size, source=f"file:{where}")


def load_camera(path: "str | os.PathLike[str]"):
    """Read a calibration file (ROS camera_info YAML, OpenCV FileStorage YAML/XML, ViSP camera.xml or tracker config)."""
    p = Path(path)
    where = str(p)
    from .yamlio import read_text_file

    text = read_text_file(p, "camera file", errors="replace")
    head = text.lstrip()[:200]
    if head.startswith("%YAML") or "<opencv_storage>" in text[:2000]:
        d = _opencv_filestorage(p)
        if d is None:
            raise InputError("cannot parse OpenCV FileStorage camera file", where=where)
        return _from_mapping(d, where)
    if head.startswith("<") or head.startswith("<?xml"):
        if re.search(r"<px>", text):
            return _visp_xml(text, where)
        d = _opencv_filestorage(p)
        if d:
            return _from_mapping(d, where)
        raise InputError("unknown camera XML format", where=where, hint="expected OpenCV FileStorage, ViSP camera.xml or a ViSP tracker config")
    from .yamlio import parse_yaml

    d = parse_yaml(text, where, "camera file", allow_aliases=False)
    if not isinstance(d, dict):
        raise InputError("camera file must be a mapping with camera_matrix", where=where)
    return _from_mapping(d, where)


# ------------------------------------------------------------------------------------------ writer
def camera_info_yaml(K: np.ndarray, dist: np.ndarray, image_size: tuple[int, int], distortion_model: str = "plumb_bob",
                     camera_name: str = "camera", comment: str | None = None) -> str:
    """ROS ``camera_info`` YAML text (camera_calibration's layout, read back by :func:`load_camera`): ``image_width``,
    ``image_height``, ``camera_name``, ``camera_matrix``, ``distortion_model``, ``distortion_coefficients``,
    ``rectification_matrix`` (identity: a monocular camera) and ``projection_matrix`` (the rectified camera,
    ``cv2.getOptimalNewCameraMatrix`` with alpha 0, as ROS's calibrator writes it).  Numbers with 9 significant
    digits: the same calibration gives the same bytes.  ``comment``: lines written first, as ``#`` comments."""
    import cv2

    K = np.asarray(K, np.float64).reshape(3, 3)
    D = np.asarray(dist, np.float64).ravel()
    w, h = (int(v) for v in image_size)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(D))) or K[0, 0] <= 0 or K[1, 1] <= 0 or w <= 0 or h <= 0:
        raise InputError("camera_info: K, distortion and image size must be finite and positive")
    P = np.zeros((3, 4))
    P[:, :3] = cv2.getOptimalNewCameraMatrix(K, D, (w, h), 0.0)[0] if np.any(D) else K
    num = lambda v: format(float(v) + 0.0, ".9g")  # noqa: E731 (+0.0: no "-0")

    def mat(name: str, a: np.ndarray) -> list[str]:
        rows, cols = a.shape if a.ndim == 2 else (1, a.size)
        return [f"{name}:", f"  rows: {rows}", f"  cols: {cols}", "  data: [" + ", ".join(num(v) for v in a.ravel()) + "]"]

    lines = [f"# {c}" for c in (comment or "").splitlines()]
    lines += [f"image_width: {w}", f"image_height: {h}", f"camera_name: {camera_name}", *mat("camera_matrix", K),
              f"distortion_model: {distortion_model}", *mat("distortion_coefficients", D.reshape(1, -1)),
              *mat("rectification_matrix", np.eye(3)), *mat("projection_matrix", P)]
    return "\n".join(lines) + "\n"


def write_camera_info(path: "str | os.PathLike[str]", K: np.ndarray, dist: np.ndarray, image_size: tuple[int, int],
                      distortion_model: str = "plumb_bob", camera_name: str = "camera", comment: str | None = None) -> None:
    """Write :func:`camera_info_yaml` to ``path`` atomically (temp file + rename; ``-`` = stdout)."""
    from .atomic import write_text_atomic

    write_text_atomic(path, camera_info_yaml(K, dist, image_size, distortion_model, camera_name, comment))
