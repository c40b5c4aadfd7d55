"""Read an image file as a gray uint8 array (H, W), with clear errors and a pixel limit.

Decompression bombs: a 460 KB PNG can claim 20000 x 20000 pixels and take gigabytes to decode.
:func:`header_size` reads the size from the header (PNG, JPEG, BMP, GIF, TIFF, WebP, PNM/PAM/PFM)
without decoding, and :func:`check_pixels` refuses more than ``max_pixels`` (default
:data:`DEFAULT_MAX_PIXELS` = 100 megapixels, ``--max-pixels N``) before the decoder runs.  Other
formats OpenCV reads (EXR, HDR, JPEG 2000, ...) are bounded by OpenCV's own 1-gigapixel cap.
The same check applies to bag messages (:mod:`ibvsplan.io.bags`).

Huge files: :func:`read_image_file` reads the first 64 KB first; a file that does not start like a
format OpenCV decodes (:func:`looks_like_image`: a 2 GB file of zeros, a PDF) is refused without
reading the rest, and a header above the pixel limit is refused before the file is read whole.

Decoder noise: libpng, libjpeg and OpenCV print warnings straight to file descriptor 2
("libpng warning: iCCP: ...", "Corrupt JPEG data: ..."); :func:`quiet_stderr` captures them around
every decode, and a failed decode becomes one error line that quotes the decoder's reason.
"""

from __future__ import annotations

import contextlib
import os
import struct
import sys
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import InputError, is_out_of_memory, on_out_of_memory, out_of_memory

__all__ = ["read_gray", "read_mask", "header_size", "check_pixels", "scale_to_u8", "quiet_stderr", "decode_bytes",
           "cv_error_reason", "looks_like_image", "read_image_file", "HEAD_BYTES",
           "DEFAULT_MAX_PIXELS"]

DEFAULT_MAX_PIXELS = 100_000_000


# ---------------------------------------------------------------------------------------------
# header sizes (no decoding)


def _jpeg_size(b: bytes) -> tuple[int, int] | None:
    i, n = 2, len(b)
    while i + 4 <= n:
        if b[i] != 0xFF:
            return None
        while i < n and b[i] == 0xFF:  # fill bytes
            i += 1
        if i >= n:
            return None
        marker = b[i]
        i += 1
        if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:
            continue  # no length
        if i + 2 > n:
            return None
        seg = struct.unpack(">H", b[i : i + 2])[0]
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # SOFn
            if i + 7 > n:
                return None
            h, w = struct.unpack(">HH", b[i + 3 : i + 7])
            return w, h
        if marker == 0xDA or seg < 2:  # start of scan before any frame header
            return None
        i += seg
    return None


def _pnm_size(b: bytes) -> tuple[int, int] | None:
    head = b[:4096]
    if head[:2] == b"P7":  # PAM: WIDTH w / HEIGHT h lines
        vals = {}
        for ln in head.split(b"\n")[1:]:
            parts = ln.split()
            if len(parts) == 2 and parts[0] in (b"WIDTH", b"HEIGHT"):
                vals[parts[0]] = parts[1]
            if ln.strip() == b"ENDHDR":
                break
        try:
            return int(vals[b"WIDTH"]), int(vals[b"HEIGHT"])
        except (KeyError, ValueError):
            return None
    tokens: list[bytes] = []
    for ln in head[2:].split(b"\n"):
        tokens += ln.split(b"#", 1)[0].split()
        if len(tokens) >= 2:
            break
    try:
        return int(tokens[0]), int(tokens[1])
    except (IndexError, ValueError):
        return None


def _tiff_size(b: bytes) -> tuple[int, int] | None:
    e = "<" if b[:2] == b"II" else ">"
    try:
        if struct.unpack(e + "H", b[2:4])[0] != 42:
            return None  # BigTIFF (43) and others: not parsed
        off = struct.unpack(e + "I", b[4:8])[0]
        count = struct.unpack(e + "H", b[off : off + 2])[0]
        vals: dict[int, int] = {}
        for k in range(count):
            tag, typ, _n = struct.unpack(e + "HHI", b[off + 2 + 12 * k : off + 10 + 12 * k])
            raw = b[off + 10 + 12 * k : off + 14 + 12 * k]
            if tag in (256, 257):
                vals[tag] = struct.unpack(e + "H", raw[:2])[0] if typ == 3 else struct.unpack(e + "I", raw)[0]
        return vals[256], vals[257]
    except (struct.error, KeyError):
        return None


def _webp_size(b: bytes) -> tuple[int, int] | None:
    kind = b[12:16]
    try:
        if kind == b"VP8 ":
            w, h = struct.unpack("<HH", b[26:30])
            return w & 0x3FFF, h & 0x3FFF
        if kind == b"VP8L":
            b0, b1, b2, b3 = b[21:25]
            return 1 + (((b1 & 0x3F) << 8) | b0), 1 + (((b3 & 0xF) << 10) | (b2 << 2) | ((b1 & 0xC0) >> 6))
        if kind == b"VP8X":
            return 1 + int.from_bytes(b[24:27], "little"), 1 + int.from_bytes(b[27:30], "little")
    except ValueError:
        return None
    return None


def header_size(data: "bytes | np.ndarray") -> tuple[int, int] | None:
    """(width, height) from an encoded image's header without decoding it; None for a format not parsed
    here or a header too short to tell."""
    b = bytes(data[:65536]) if isinstance(data, np.ndarray) else bytes(data[:65536])
    try:
        if b[:8] == b"\x89PNG\r\n\x1a\n" and b[12:16] == b"IHDR":
            return struct.unpack(">II", b[16:24])
        if b[:2] == b"\xff\xd8":
            return _jpeg_size(b)
        if b[:2] == b"BM" and len(b) >= 26:
            if struct.unpack("<I", b[14:18])[0] == 12:  # OS/2 header
                return struct.unpack("<HH", b[18:22])
            w, h = struct.unpack("<ii", b[18:26])
            return abs(w), abs(h)
        if b[:6] in (b"GIF87a", b"GIF89a"):
            return struct.unpack("<HH", b[6:10])
        if b[:4] in (b"II*\x00", b"MM\x00*"):
            return _tiff_size(b)
        if b[:4] == b"RIFF" and b[8:12] == b"WEBP":
            return _webp_size(b)
        if len(b) > 2 and b[:1] == b"P" and b[1:2] in b"1234567fF" and b[2:3] in b" \t\r\n":
            return _pnm_size(b)
    except struct.error:
        return None
    return None


#: the first bytes of the formats OpenCV decodes (imgcodecs' decoder signatures; PNM/PAM/PFM, WebP and
#: ISO-BMFF/AVIF are told by :func:`looks_like_image` itself)
_SIGNATURES = (
    b"\x89PNG\r\n\x1a\n", b"\xff\xd8", b"BM", b"GIF87a", b"GIF89a",  # PNG, JPEG, BMP, GIF
    b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+",  # TIFF, BigTIFF
    b"\x00\x00\x00\x0cjP  \r\n\x87\n", b"\xff\x4f\xff\x51",  # JPEG 2000 (JP2, codestream)
    b"\x76\x2f\x31\x01", b"#?RADIANCE", b"#?RGBE", b"\x59\xa6\x6a\x95",  # OpenEXR, Radiance HDR, Sun raster
)
#: how much of a file :func:`read_image_file` reads before it knows the file is an image
HEAD_BYTES = 65536


def looks_like_image(head: "bytes | np.ndarray") -> bool:
    """True when ``head`` (a file's first bytes) starts like a format OpenCV can decode; False for anything else
    (an empty file, zeros, a PDF): such a file cannot be an image, whatever its size or name."""
    b = bytes(head[:16])
    if b.startswith(_SIGNATURES):
        return True
    if b[:4] == b"RIFF" and b[8:12] == b"WEBP":
        return True
    if b[4:8] == b"ftyp":  # ISO-BMFF: AVIF (and its relatives, which the decoder then judges)
        return True
    return len(b) > 2 and b[:1] == b"P" and b[1:2] in b"1234567fF" and b[2:3] in b" \t\r\n"


def read_image_file(path: "str | os.PathLike[str]", what: str = "image", max_pixels: "int | None" = None
                    ) -> "np.ndarray | None":
    """The encoded bytes of an image file (uint8, for :func:`decode_bytes`), or None when the file is empty or
    does not start like an image (:func:`looks_like_image`): then only its first :data:`HEAD_BYTES` are read
    (a 2 GB file of zeros costs 64 KB, not 2 GB).  A header claiming more than ``max_pixels`` is refused
    (InputError) before the file is read whole; OSError is the caller's to word."""
    with open(path, "rb") as f:
        head = f.read(HEAD_BYTES)
        if not looks_like_image(head):
            return None
        size = header_size(head)
        if size is not None:
            check_pixels(size[0], size[1], max_pixels, str(path), InputError, what)
        if len(head) < HEAD_BYTES:
            return np.frombuffer(head, np.uint8)
        try:
            f.seek(0)
        except OSError:  # a pipe: the rest follows the head
            return np.frombuffer(head + f.read(), np.uint8)
        return np.fromfile(f, dtype=np.uint8)


def check_pixels(width: int, height: int, max_pixels: "int | None", where: "str | None", error=InputError,
                 what: str = "image") -> None:
    """Raise ``error`` when ``width * height`` exceeds ``max_pixels`` (None = :data:`DEFAULT_MAX_PIXELS`)."""
    limit = DEFAULT_MAX_PIXELS if max_pixels is None else int(max_pixels)
    n = int(width) * int(height)
    if n > limit:
        raise error(f"{what} is {int(width)}x{int(height)} = {n / 1e6:.1f} megapixels, more than the limit of "
                    f"{limit / 1e6:g} megapixels (not decoded)", where=where,
                    hint="a small file claiming a huge size is a decompression bomb; if the image is real, "
                         "raise the limit with --max-pixels N")


# ---------------------------------------------------------------------------------------------
# decoding


class _Captured:
    text = ""


@contextlib.contextmanager
def quiet_stderr() -> Iterator[_Captured]:
    """Capture what C libraries write to file descriptor 2 (libpng/libjpeg/OpenCV warnings) meanwhile.

    The captured text is in the yielded object's ``text`` afterwards (an error message may quote it).
    Process-wide while active (a decode takes milliseconds); a no-op when fd 2 cannot be duplicated.
    """
    import tempfile

    cap = _Captured()
    try:
        sys.stderr.flush()
    except (AttributeError, OSError, ValueError):
        pass
    try:
        saved = os.dup(2)
    except OSError:
        yield cap
        return
    try:
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield cap
            finally:
                os.dup2(saved, 2)
                tmp.seek(0)
                cap.text = tmp.read(4096).decode("utf-8", "replace")
    finally:
        os.close(saved)


def _decoder_reason(text: str) -> str:
    """The last line a decoder printed, without OpenCV's log prefix (``[ERROR:0@1.168] global grfmt_png.cpp:296
    readHeader ``: a timestamp would make the message differ from run to run)."""
    import re

    lines = [" ".join(ln.split()) for ln in text.splitlines() if ln.strip()]
    if not lines:
        return ""
    return re.sub(r"^\[\s*[A-Z]+:\d+@[\d.]+\]\s+(global\s+)?\S+:\d+\s+\w+\s+", "", lines[-1])[:160]


def cv_error_reason(exc: BaseException) -> str:
    """A short reason from an OpenCV exception (``cv2.error``, or the SystemError the bindings raise around one):
    ``/io/opencv/.../persistence.cpp:160: error: (-215:Assertion failed) nelems == ... in function 'read'`` ->
    ``Assertion failed: nelems == ... in function 'read'``."""
    import re

    if isinstance(exc, SystemError) and (exc.__cause__ or exc.__context__) is not None:
        exc = exc.__cause__ or exc.__context__  # type: ignore[assignment]
    text = " ".join(str(exc).split())
    m = re.search(r"error: \((-?\d+):([^)]*)\)\s*(.*)", text)
    if m:
        text = f"{m.group(2).strip()}: {m.group(3).strip()}" if m.group(3).strip() else m.group(2).strip()
    return _decoder_reason(text) or exc.__class__.__name__


def decode_bytes(buf: np.ndarray, where: "str | None", *, max_pixels: "int | None" = None, error=InputError,
                 what: str = "image") -> "np.ndarray | None":
    """``cv2.imdecode(buf, IMREAD_UNCHANGED)`` after the header pixel check, quietly.

    Returns None when the data is not an image OpenCV can decode (the caller words that error);
    raises ``error`` for a size above the limit, and for a decoder that fails on a header it accepted
    (quoting the decoder's reason).
    """
    import cv2

    size = header_size(buf)
    if size is not None:
        check_pixels(size[0], size[1], max_pixels, where, error, what)
    decoding = f"decoding the {what}" + ("" if size is None else f" ({int(size[0])}x{int(size[1])} pixels)")
    try:
        with quiet_stderr() as cap:
            img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except (cv2.error, SystemError, MemoryError) as exc:
        if is_out_of_memory(exc):  # the memory, not the file: ulimit -v, a container's limit
            raise out_of_memory(decoding, where) from None
        raise error(f"{what} cannot be decoded ({cv_error_reason(exc)})", where=where,
                    hint="the file is corrupt or not what its header says; re-export it as PNG or JPEG") from None
    if img is not None and size is None:
        check_pixels(img.shape[1], img.shape[0], max_pixels, where, error, what)
    if img is None and cap.text.strip():
        reason = _decoder_reason(cap.text)
        if "memory" in reason.lower():  # libpng's "Out of memory", OpenCV's "Insufficient memory" as a log line
            raise out_of_memory(decoding, where)
        raise error(f"{what} is corrupt or truncated ({reason})", where=where,
                    hint="re-export or re-copy it")
    return img


def scale_to_u8(img: np.ndarray) -> np.ndarray:
    """Gray or colour array of any numeric dtype -> uint8 with the same shape.

    Unsigned 8/16-bit data is shifted right just enough for its largest value to fit in 8 bits (12-bit
    data in 16-bit words keeps its contrast; ``img8 << 8`` comes back exactly); other dtypes are min-max
    normalised (NaN and inf count as 0).
    """
    if img.dtype == np.uint8:
        return np.ascontiguousarray(img)
    if img.dtype.kind == "u" and img.dtype.itemsize <= 2:
        mx = int(img.max()) if img.size else 0
        shift = max(0, mx.bit_length() - 8)
        return np.ascontiguousarray((img >> shift).astype(np.uint8))
    f = np.nan_to_num(img.astype(np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    lo, hi = (float(f.min()), float(f.max())) if f.size else (0.0, 0.0)
    if hi <= lo:
        return np.zeros(f.shape, np.uint8)
    return np.clip(np.rint((f - lo) * (255.0 / (hi - lo))), 0, 255).astype(np.uint8)


def read_gray(path: "str | os.PathLike[str]", what: str = "image", max_pixels: "int | None" = None) -> np.ndarray:
    """Gray uint8 (H, W) from any format cv2 reads (colour is converted, 16-bit and float data scaled by
    their actual range, see :func:`scale_to_u8`); more than ``max_pixels`` pixels (None = 100 megapixels)
    is refused from the header, before decoding.  InputError (exit 3) for anything unreadable."""
    import cv2

    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} not found", where=str(p), hint="check the path")
    if p.is_dir():
        raise InputError(f"{what} is a directory, not an image file", where=str(p),
                         hint="give two image files, or one bag (file or ROS2 bag directory) alone")
    with on_out_of_memory(f"reading the {what}", str(p)):
        try:
            data = read_image_file(p, what, max_pixels)
        except OSError as exc:
            raise InputError(f"cannot read {what} ({exc.strerror or exc})", where=str(p),
                             hint="check the path and permissions") from None
        img = decode_bytes(data, str(p), max_pixels=max_pixels, what=what) if data is not None else None
        if img is None:
            raise InputError(f"{what} is not a readable image (empty, truncated or unknown format)", where=str(p),
                             hint="use PNG, JPEG, BMP, TIFF or PGM files")
        if img.ndim == 3:
            if img.shape[2] in (3, 4):
                if img.dtype not in (np.uint8, np.uint16, np.float32):
                    img = img.astype(np.float32)
                img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
            else:
                img = img[..., 0]
        return scale_to_u8(img)


def read_mask(path: "str | os.PathLike[str]", max_pixels: "int | None" = None) -> np.ndarray:
    """A detection mask image: non-zero pixels are used."""
    return read_gray(path, "mask image", max_pixels=max_pixels)
