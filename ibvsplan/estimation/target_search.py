"""``--features auto``: look for a calibration target in both views before natural features (arrays in).

Order and cheap rejection (a pair without a target pays about 20-40 ms at 640x480, measured in
``benchmarks/bench_auto_features.py``):

1. **Markers**: one pass of cv2.aruco's detector over the dictionaries of ``AUTO_DICTIONARIES`` at once
   (``detectMarkersMultiDict``: the quads are found once, then decoded against each dictionary).  A quad decoded by
   several dictionaries keeps the first of that list (an AprilTag 36h11 also decodes as a 16h5 tag).  The goal
   image is searched only when the initial one shows a marker.  Markers of one dictionary seen in both views that
   fit a ChArUco board's layout (``charuco.infer_layout``) make a **ChArUco** target (its chessboard corners);
   otherwise the markers themselves, when they are at least ``MIN_MARKER_PX`` in side.
2. **Chessboard** of any size: ``chessboard_size`` on the initial image (its black squares, a few ms), then the
   exact-size detector on both views (the goal image must show a complete board of the same size).
3. Of the targets found in both views that move (a corner at least ``STATIC_PX``: a static tag in a fixed
   camera's scene says nothing of the object that moved), the one with the most corners in both (at least ``MIN_CORNERS``; among
   equals a ChArUco board, whose squares also make a chessboard, then a chessboard, then markers); none: SIFT, as
   ``--features sift``.

``stats['auto']`` says what was found: ``chessboard 9x6``, ``apriltag 36h11, 12 tags``, ``aruco DICT_4X4_50,
3 markers``, ``charuco 5x7 DICT_4X4_50, 24 corners`` or ``sift``; ``Correspondences.kind`` is the explicit spelling
of the target found (``chessboard:9x6``, ``apriltag:36h11``, ...), which ``--features`` takes too.
"""

from __future__ import annotations

import numpy as np

from ..errors import EstimationError
from .features import Correspondences

__all__ = ["AUTO", "AUTO_DICTIONARIES", "find_target", "detect_all_markers", "MIN_MARKER_PX",
           "MIN_CORNERS", "STATIC_PX"]

AUTO = "auto"
#: (name in the report, spelling of --features, cv2.aruco dictionary name), in order of preference for a quad that
#: decodes in several.  The 4x4 ArUco dictionary stops at 250 ids: DICT_4X4_1000 corrects no bit error and decodes
#: clutter (6 % of random 4x4 patterns are among its codes); name it explicitly (aruco:DICT_4X4_1000) if needed.
AUTO_DICTIONARIES = (
    ("apriltag 36h11", "apriltag:36h11", "DICT_APRILTAG_36h11"),
    ("apriltag 25h9", "apriltag:25h9", "DICT_APRILTAG_25h9"),
    ("apriltag 16h5", "apriltag:16h5", "DICT_APRILTAG_16h5"),
    ("aruco DICT_6X6", "aruco:DICT_6X6", "DICT_6X6_1000"),
    ("aruco DICT_5X5", "aruco:DICT_5X5", "DICT_5X5_1000"),
    ("aruco DICT_ARUCO_ORIGINAL", "aruco:DICT_ARUCO_ORIGINAL", "DICT_ARUCO_ORIGINAL"),
    ("aruco DICT_4X4", "aruco:DICT_4X4", "DICT_4X4_250"),
)
#: markers smaller than this (median side, px, in either view) are too small a target: natural features instead
MIN_MARKER_PX = 15.0
#: a target needs this many corners seen in both views
MIN_CORNERS = 4
#: two quads decoded by different dictionaries are one marker when their centres are closer than this x its side
SAME_QUAD = 0.25
#: a target none of whose corners moves this far (px) is static: the pair goes to natural features
STATIC_PX = 1.5


def _dictionary_size_name(prefix: str, max_id: int) -> str:
    """``aruco:DICT_5X5`` + largest id -> the smallest predefined dictionary holding it (``DICT_5X5_50`` ...)."""
    if not prefix.startswith("aruco:DICT_") or prefix.endswith("ORIGINAL"):
        return prefix
    size = next(n for n in (50, 100, 250, 1000) if max_id < n)
    return f"{prefix}_{size}"


def detect_all_markers(img: np.ndarray, roi=None, mask=None) -> list[dict[int, np.ndarray]]:
    """Per entry of ``AUTO_DICTIONARIES``, {marker id: (4, 2) corners} found in the gray uint8 ``img`` (one detector
    pass).  Ids found twice in one dictionary are dropped (ambiguous); a quad decoded by several dictionaries
    counts for the first."""
    import cv2

    from .targets import _apply_roi

    im = _apply_roi(img, roi, mask)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    dicts = [cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)) for _, _, name in AUTO_DICTIONARIES]
    det = cv2.aruco.ArucoDetector(dicts[0], params)
    det.setDictionaries(dicts)
    corners, ids, _, which = det.detectMarkersMultiDict(im)
    out: list[dict[int, np.ndarray]] = [{} for _ in AUTO_DICTIONARIES]
    if ids is None or len(corners) == 0:
        return out
    quads = [np.asarray(c, np.float64).reshape(4, 2) for c in corners]
    dup: set[tuple[int, int]] = set()
    kept: list[tuple[int, np.ndarray]] = []
    for q, i, d in sorted(zip(quads, np.asarray(ids).ravel(), np.asarray(which).ravel()), key=lambda r: int(r[2])):
        cen, side = q.mean(axis=0), float(np.mean(np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1)))
        if any(np.linalg.norm(cen - c) < SAME_QUAD * side for _, c in kept):
            continue  # the same quad, decoded by a dictionary earlier in the list
        kept.append((int(d), cen))
        if int(i) in out[int(d)]:
            dup.add((int(d), int(i)))
        out[int(d)][int(i)] = q
    for d, i in dup:
        del out[d][i]
    return out


def _side_px(quads) -> float:
    q = np.asarray(list(quads), np.float64)
    return float(np.median(np.linalg.norm(q - np.roll(q, -1, axis=1), axis=2)))


def _marker_candidates(img0, img1, roi0, roi1, mask0, mask1) -> list[Correspondences]:
    """Targets made of markers (ChArUco boards or markers alone) seen in both views, one per dictionary."""
    import cv2

    from .charuco import infer_layout
    from .targets import charuco_correspondences, marker_correspondences

    found0 = detect_all_markers(img0, roi0, mask0)
    if not any(found0):
        return []
    found1 = detect_all_markers(img1, roi1, mask1)
    out = []
    for (name, spell, dname), m0, m1 in zip(AUTO_DICTIONARIES, found0, found1):
        common = sorted(set(m0) & set(m1))
        if not common:
            continue
        dict_id = getattr(cv2.aruco, dname)
        spec = _dictionary_size_name(spell, max(max(m0), max(m1)))
        layout = infer_layout(dict_id, [m0, m1])
        if layout is not None:
            cspec = f"charuco:{layout.cols}x{layout.rows}:{spec.split(':', 1)[1]}"
            try:
                corr = charuco_correspondences(img0, img1, m0, m1, layout, cspec)
            except EstimationError:  # fewer than 4 corners in both: the markers alone below
                corr = None
            if corr is not None:
                corr.stats["auto"] = f"charuco {layout.cols}x{layout.rows} {spec.split(':', 1)[1]}, {corr.n} corners"
                out.append(corr)
                continue
        if min(_side_px(m0[i] for i in common), _side_px(m1[i] for i in common)) < MIN_MARKER_PX:
            continue
        corr = marker_correspondences({i: m0[i] for i in common}, {i: m1[i] for i in common}, spec)
        corr.stats["keypoints0"], corr.stats["keypoints1"] = 4 * len(m0), 4 * len(m1)
        unit = "tags" if name.startswith("apriltag") else "markers"
        corr.stats["auto"] = f"{name.split(' ', 1)[0]} {spec.split(':', 1)[1]}, {len(common)} {unit if len(common) > 1 else unit[:-1]}"
        out.append(corr)
    return out


def _chessboard_candidate(img0, img1, roi0, roi1, mask0, mask1) -> Correspondences | None:
    """A chessboard of any size, complete in both views, with the same size."""
    from .chessboard_size import chessboard_size
    from .targets import _apply_roi, chessboard_correspondences, detect_chessboard

    im0, im1 = _apply_roi(img0, roi0, mask0), _apply_roi(img1, roi1, mask1)
    size = chessboard_size(im0)
    if size is None or chessboard_size(im1) != size:
        return None
    c0, c1 = detect_chessboard(im0, size), detect_chessboard(im1, size)
    if c0 is None or c1 is None:
        return None
    spec = f"chessboard:{size[0]}x{size[1]}"
    try:
        corr = chessboard_correspondences(img0, img1, c0, c1, size, spec)
    except EstimationError:  # an orientation the colours cannot tell: natural features instead
        return None
    corr.stats["auto"] = f"chessboard {size[0]}x{size[1]}"
    return corr


def find_target(img0: np.ndarray, img1: np.ndarray, roi0=None, roi1=None, mask0=None, mask1=None) -> Correspondences | None:
    """The calibration target seen in both gray uint8 views with the most corners (module doc), as exact
    correspondences with its geometry, or None."""
    markers = _marker_candidates(img0, img1, roi0, roi1, mask0, mask1)
    board = _chessboard_candidate(img0, img1, roi0, roi1, mask0, mask1)
    # among equals the first: a ChArUco board (its squares also make a chessboard), a chessboard, then markers
    cands = [c for c in markers if c.kind.startswith("charuco:")] + ([board] if board is not None else []) + \
        [c for c in markers if not c.kind.startswith("charuco:")]
    # a target that does not move (a tag on the wall of a fixed camera's scene) says nothing of what moved: natural
    # features and their motion segmentation judge the pair
    cands = [c for c in cands if c.n >= MIN_CORNERS and float(np.max(np.linalg.norm(c.p1_px - c.p0_px, axis=1))) >= STATIC_PX]
    if not cands:
        return None
    return max(cands, key=lambda c: c.n)

