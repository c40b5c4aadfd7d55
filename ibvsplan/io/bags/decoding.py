"""Decoding image messages: ``sensor_msgs/Image`` and ``CompressedImage`` -> gray uint8 (H, W).

* ``sensor_msgs/Image``: mono8/8UC1, mono16/16UC1, rgb8, bgr8, rgba8, bgra8, 8UC3
  (taken as bgr), 8UC4 (bgra), rgb16/bgr16/rgba16/bgra16, 32FC1, Bayer (8 and 16 bit,
  all four patterns), yuv422/uyvy and yuyv; padded rows (``step`` > width * bytes per
  pixel) and big-endian data (``is_bigendian``).  Everything becomes gray uint8:
  16-bit data is shifted right so its largest value fits in 8 bits (12-bit sensors
  keep their contrast; data made as ``img8 << 8`` comes back exactly); float images
  are min-max normalised.
* ``sensor_msgs/CompressedImage``: whatever ``cv2.imdecode`` reads (JPEG, PNG, ...),
  whatever the ``format`` string says (``jpeg``, ``png``, ``rgb8; jpeg compressed bgr8``,
  ``16UC1; png compressed``; a payload compressed from rgb8 has its channels swapped
  back).  ``compressedDepth`` and QOI payloads are refused with "unsupported encoding".

Images above ``max_pixels`` (None = 100 megapixels, :mod:`ibvsplan.io.images`) are refused before
anything is allocated or decoded.  Every failure is a BagError (exit 6).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import BagError, on_out_of_memory
from ..images import check_pixels, decode_bytes, scale_to_u8

__all__ = [
    "IMAGE_MSGTYPE",
    "COMPRESSED_MSGTYPE",
    "IMAGE_MSGTYPES",
    "ENCODINGS",
    "SUPPORTED_ENCODINGS",
    "decode_image",
    "image_msg_to_gray",
    "compressed_msg_to_gray",
    "encoding_of",
    "header_ns",
]

IMAGE_MSGTYPE = "sensor_msgs/msg/Image"
COMPRESSED_MSGTYPE = "sensor_msgs/msg/CompressedImage"
IMAGE_MSGTYPES = (IMAGE_MSGTYPE, COMPRESSED_MSGTYPE)

#: ``sensor_msgs/Image`` encoding -> (numpy dtype code, channels)
ENCODINGS: dict[str, tuple[str, int]] = {
    "mono8": ("u1", 1), "8UC1": ("u1", 1), "mono16": ("u2", 1), "16UC1": ("u2", 1),
    "rgb8": ("u1", 3), "bgr8": ("u1", 3), "8UC3": ("u1", 3), "rgba8": ("u1", 4), "bgra8": ("u1", 4), "8UC4": ("u1", 4),
    "rgb16": ("u2", 3), "bgr16": ("u2", 3), "16UC3": ("u2", 3), "rgba16": ("u2", 4), "bgra16": ("u2", 4),
    "32FC1": ("f4", 1), "64FC1": ("f8", 1), "16SC1": ("i2", 1), "32SC1": ("i4", 1),
    "yuv422": ("u1", 2), "uyvy": ("u1", 2), "yuyv": ("u1", 2), "yuv422_yuy2": ("u1", 2),
}
for _p in ("rggb", "bggr", "gbrg", "grbg"):
    ENCODINGS[f"bayer_{_p}8"] = ("u1", 1)
    ENCODINGS[f"bayer_{_p}16"] = ("u2", 1)
SUPPORTED_ENCODINGS = tuple(ENCODINGS)


def _unsupported(what: str, where: str | None) -> BagError:
    return BagError(
        f"unsupported encoding: {what}",
        where=where,
        hint="republish as sensor_msgs/Image (mono8/rgb8/bgr8/...) or as a JPEG/PNG CompressedImage",
    )


def _to_gray8_array(img: np.ndarray, order: str = "bgr") -> np.ndarray:
    """Gray uint8 from an (H, W) or (H, W, C) array of any numeric dtype (channel order ``order``)."""
    import cv2

    if img.ndim == 3:
        if img.dtype != np.uint8 and img.dtype != np.uint16:
            img = img.astype(np.float32)
        c = img.shape[2]
        if c == 1:
            img = img[:, :, 0]
        else:
            code = {
                ("rgb", 3): cv2.COLOR_RGB2GRAY, ("bgr", 3): cv2.COLOR_BGR2GRAY,
                ("rgb", 4): cv2.COLOR_RGBA2GRAY, ("bgr", 4): cv2.COLOR_BGRA2GRAY,
            }.get((order, c))
            if code is None:
                raise _unsupported(f"{c}-channel image", None)
            img = cv2.cvtColor(np.ascontiguousarray(img), code)
    return scale_to_u8(img)


def image_msg_to_gray(msg: Any, where: str | None = None, max_pixels: int | None = None) -> np.ndarray:
    """A ``sensor_msgs/Image`` as a gray uint8 (H, W) array (see the module doc for encodings); more than
    ``max_pixels`` (None = 100 megapixels) is refused before anything is allocated."""
    enc = str(msg.encoding)
    if enc not in ENCODINGS:
        raise _unsupported(f"Image encoding {enc!r}", where)
    return _gray_of(_pixel_array(msg, enc, where, max_pixels), enc)


def _pixel_array(msg: Any, enc: str, where: str | None, max_pixels: int | None) -> np.ndarray:
    """The message's pixels as an (H, W) or (H, W, C) array in native byte order: row padding (``step``)
    dropped, big-endian data swapped; size, step and data length checked first."""
    dts, ch = ENCODINGS[enc]
    dt = np.dtype(dts).newbyteorder(">" if msg.is_bigendian else "<")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    check_pixels(w, h, max_pixels, where, BagError, "image message")
    row_bytes = w * ch * dt.itemsize
    data = np.frombuffer(msg.data, np.uint8) if not isinstance(msg.data, np.ndarray) else msg.data.view(np.uint8)
    if h == 0 or w == 0:
        raise BagError(f"image message is empty ({w}x{h})", where=where)
    if step < row_bytes:
        raise BagError(f"image step {step} < width*bytes per pixel {row_bytes} ({enc} {w}x{h})", where=where)
    need = (h - 1) * step + row_bytes
    if data.size < need:
        raise BagError(f"image data truncated: {data.size} bytes for {enc} {w}x{h} step {step} (need {need})", where=where)
    if data.size >= h * step:
        rows = data[: h * step].reshape(h, step)[:, :row_bytes]
    else:  # last row without its padding
        rows = np.stack([data[i * step : i * step + row_bytes] for i in range(h)])
    img = np.ascontiguousarray(rows).view(dt).reshape((h, w) + ((ch,) if ch > 1 else ()))
    return img.astype(dt.newbyteorder("="), copy=False)


def _gray_of(img: np.ndarray, enc: str) -> np.ndarray:
    """Gray uint8 of the pixel array of an Image with encoding ``enc`` (Bayer, YUV 4:2:2, RGB/BGR, mono)."""
    import cv2

    if enc.startswith("bayer_"):
        pat = enc[6:10]
        if img.dtype != np.uint8:
            img = scale_to_u8(img)
        # OpenCV names a Bayer pattern by the 2x2 block starting at (1, 1), ROS by the one at (0, 0):
        # ROS rggb = OpenCV BG (as in cv_bridge; checked against a synthetic mosaic in the tests).
        code = {
            "rggb": cv2.COLOR_BayerBG2GRAY, "bggr": cv2.COLOR_BayerRG2GRAY,
            "gbrg": cv2.COLOR_BayerGR2GRAY, "grbg": cv2.COLOR_BayerGB2GRAY,
        }[pat]
        return cv2.cvtColor(np.ascontiguousarray(img), code)
    if enc in ("yuv422", "uyvy"):
        return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_YUV2GRAY_UYVY)
    if enc in ("yuyv", "yuv422_yuy2"):
        return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_YUV2GRAY_YUY2)
    order = "rgb" if enc.startswith("rgb") else "bgr"
    return _to_gray8_array(img, order)


def compressed_msg_to_gray(msg: Any, where: str | None = None, max_pixels: int | None = None) -> np.ndarray:
    """A ``sensor_msgs/CompressedImage`` as a gray uint8 (H, W) array; a payload whose header claims more
    than ``max_pixels`` (None = 100 megapixels) is refused before decoding."""
    fmt = str(msg.format)
    low = fmt.lower()
    buf = np.frombuffer(msg.data, np.uint8) if not isinstance(msg.data, np.ndarray) else msg.data.view(np.uint8)
    if "compresseddepth" in low:
        raise _unsupported(f"CompressedImage format {fmt!r} (compressedDepth: a depth map, not an image to plan on)", where)
    if low.startswith("qoi") or " qoi" in low or ";qoi" in low or bytes(buf[:4]) == b"qoif":
        raise _unsupported(f"CompressedImage format {fmt!r} (QOI; OpenCV cannot decode it)", where)
    if buf.size == 0:
        raise BagError(f"CompressedImage is empty (format {fmt!r})", where=where)
    img = decode_bytes(buf, where, max_pixels=max_pixels, error=BagError, what="CompressedImage")
    if img is None:
        kind = "JPEG" if bytes(buf[:2]) == b"\xff\xd8" else "PNG" if bytes(buf[:4]) == b"\x89PNG" else "unknown"
        if kind == "unknown":
            raise _unsupported(f"CompressedImage format {fmt!r} (payload starts {bytes(buf[:4])!r})", where)
        raise BagError(
            f"undecodable CompressedImage: {kind} data is corrupt or truncated ({buf.size} bytes, format {fmt!r})",
            where=where,
            hint="choose other frames with --initial-index/--goal-index",
        )
    # image_transport's compressed plugin converts to the target encoding before cv::imencode,
    # which treats the channels as BGR: "... compressed rgb8" means the decoded channels are RGB.
    order = "rgb" if ("compressed rgb" in low) else "bgr"
    return _to_gray8_array(img, order)


def decode_image(msg: Any, msgtype: str, where: str | None = None, max_pixels: int | None = None) -> np.ndarray:
    """Any supported image message as gray uint8 (H, W) (``max_pixels``: see :func:`image_msg_to_gray`); a failed
    allocation is an out-of-memory UsageError (exit 2), not a bad message."""
    with on_out_of_memory("decoding an image message", where):
        if msgtype == IMAGE_MSGTYPE:
            return image_msg_to_gray(msg, where, max_pixels)
        if msgtype == COMPRESSED_MSGTYPE:
            return compressed_msg_to_gray(msg, where, max_pixels)
    raise BagError(f"{msgtype} is not an image message type", where=where)


def encoding_of(msg: Any, msgtype: str) -> str:
    """The encoding an ImagePair reports: an Image's ``encoding``, ``compressed:<format>`` for a CompressedImage."""
    return str(msg.encoding) if msgtype == IMAGE_MSGTYPE else f"compressed:{msg.format}"


def header_ns(msg: Any) -> int:
    """The message's ``header.stamp`` in ns (0 when it has no header)."""
    try:
        st = msg.header.stamp
        return int(st.sec) * 10**9 + int(st.nanosec)
    except AttributeError:
        return 0


