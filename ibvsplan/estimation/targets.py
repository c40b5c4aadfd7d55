"""Target correspondences: chessboard inner corners, ArUco and AprilTag marker corners (cv2 / cv2.aruco).

Spellings (``--features``): ``chessboard:COLSxROWS`` (inner corners, e.g. ``chessboard:9x6``),
``aruco:DICT_4X4_50`` (any ``cv2.aruco.DICT_*`` name, ``DICT_`` optional), ``apriltag:36h11``
(``16h5``, ``25h9``, ``36h10``, ``36h11``).

Ids are stable: chessboard corner ``c<k>`` (row-major index in the initial image),
marker corner ``m<marker id>.<corner 0..3>`` (corner order of cv2.aruco: clockwise from top-left
of the marker).

Chessboard orientation rule: a chessboard's corner grid is symmetric under a 180 deg turn (and
90 deg turns for square grids), so a detector may number the corners of the goal image starting
from the opposite corner, and robots do turn the camera by more than 90 deg.  The board alone
cannot tell; its surroundings can.  For each candidate numbering we take the board homography
(goal -> initial) and count SIFT matches of the whole images that it transfers within
``VOTE_PX`` (features on the board's frame, table, ... agree only with the right numbering).  The
numbering with the most votes wins if it has at least ``MIN_VOTES`` and twice the runner-up's;
otherwise (textureless surroundings) we fall back to the numbering with the smallest in-plane
rotation (the board turned less than 90 deg about its normal) and warn.  ``chessboard:9x6:flip``
takes the other numbering.  The rule used is in the stats.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import EstimationError, InputError
from .features import Correspondences, _mask_for

__all__ = ["parse_target", "target_correspondences", "detect_chessboard", "detect_markers", "is_target_spec"]

APRILTAG_FAMILIES = ("16h5", "25h9", "36h10", "36h11")
VOTE_PX = 8.0
MIN_VOTES = 6


def _feature_votes(img0, img1, Hs, board0) -> list[int]:
    """Number of SIFT matches (outside the board's convex hull in the initial image) that each homography
    goal -> initial transfers within VOTE_PX."""
    import cv2

    from .features import detect, match_descriptors

    try:
        q0, d0 = detect(img0, "sift")
        q1, d1 = detect(img1, "sift")
        i0, i1, _ = match_descriptors(d0, d1, "sift", 0.85)
    except cv2.error:
        return [0] * len(Hs)
    if i0.size == 0:
        return [0] * len(Hs)
    a, b = q0[i0], q1[i1]
    hull = cv2.convexHull(board0.astype(np.float32))
    # off-board features break the symmetry; on-board ones agree with every numbering
    off = np.array([cv2.pointPolygonTest(hull, (float(x), float(y)), True) < -2.0 for x, y in a])
    a, b = a[off], b[off]
    votes = []
    for H in Hs:
        q = np.hstack([b, np.ones((b.shape[0], 1))]) @ H.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = q[:, :2] / q[:, 2:3]
        votes.append(int(np.sum(np.linalg.norm(t - a, axis=1) < VOTE_PX)))
    return votes


def is_target_spec(spec: str) -> bool:
    return spec.split(":", 1)[0].lower() in ("chessboard", "aruco", "apriltag")


def parse_target(spec: str) -> tuple[str, object]:
    """``chessboard:9x6`` -> ("chessboard", (9, 6)); ``aruco:DICT_4X4_50`` -> ("aruco", cv2 dict id);
    ``apriltag:36h11`` -> ("apriltag", cv2 dict id).  InputError on a bad spelling."""
    import cv2

    kind, _, arg = spec.partition(":")
    kind = kind.lower()
    if kind == "chessboard":
        m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*(?::\s*(flip))?\s*", arg, flags=re.IGNORECASE)
        if not m or int(m.group(1)) < 2 or int(m.group(2)) < 2:
            raise InputError(f"bad chessboard size {arg!r}", hint="give the inner corners as COLSxROWS, e.g. --features chessboard:9x6 (or chessboard:9x6:flip)")
        return "chessboard", (int(m.group(1)), int(m.group(2)), bool(m.group(3)))
    if kind == "aruco":
        name = arg.strip().upper() or "DICT_4X4_50"
        if not name.startswith("DICT_"):
            name = "DICT_" + name
        if not hasattr(cv2.aruco, name):
            names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n == n.upper())
            raise InputError(f"unknown ArUco dictionary {arg!r}", hint="one of " + ", ".join(names))
        return "aruco", getattr(cv2.aruco, name)
    if kind == "apriltag":
        fam = arg.strip().lower().replace("tag", "") or "36h11"
        if fam not in APRILTAG_FAMILIES:
            raise InputError(f"unknown AprilTag family {arg!r}", hint="one of " + ", ".join(APRILTAG_FAMILIES))
        return "apriltag", getattr(cv2.aruco, f"DICT_APRILTAG_{fam}")
    raise InputError(f"unknown target {spec!r}", hint="use chessboard:COLSxROWS, aruco:DICT_4X4_50 or apriltag:36h11")


def _apply_roi(img, roi, mask):
    m = _mask_for(img, roi, mask)
    if m is None:
        return img
    out = img.copy()
    out[m == 0] = 0
    return out


def detect_chessboard(img: np.ndarray, size: tuple[int, int], roi=None, mask=None) -> np.ndarray | None:
    """(cols*rows, 2) inner corners, row-major, or None.  Tries findChessboardCornersSB, then the classic
    detector with sub-pixel refinement."""
    import cv2

    im = _apply_roi(img, roi, mask)
    ok, c = cv2.findChessboardCornersSB(im, size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if not ok:
        ok, c = cv2.findChessboardCorners(im, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok:
            return None
        c = cv2.cornerSubPix(im, c, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-3))
    return np.asarray(c, dtype=np.float64).reshape(-1, 2)


def _grid_permutations(cols: int, rows: int) -> list[np.ndarray]:
    idx = np.arange(cols * rows).reshape(rows, cols)
    perms = [idx, idx[::-1, ::-1]]
    if cols == rows:
        perms += [np.rot90(idx, 1), np.rot90(idx, 3)]
    return [p.ravel() for p in perms]


def _inplane_rotation_deg(H: np.ndarray, size: tuple[int, int]) -> float:
    """In-plane rotation of a homography around the image centre (angle of its local linear part)."""
    w, h = size
    c = np.array([w / 2.0, h / 2.0, 1.0])
    e = 1.0

    def tr(p):
        q = H @ p
        return q[:2] / q[2]

    du = tr(c + [e, 0, 0]) - tr(c)
    dv = tr(c + [0, e, 0]) - tr(c)
    A = np.stack([du, dv], axis=1)
    U, _, Vt = np.linalg.svd(A)
    Rm = U @ Vt
    if np.linalg.det(Rm) < 0:
        return 180.0
    return abs(float(np.degrees(np.arctan2(Rm[1, 0], Rm[0, 0]))))


def detect_markers(img: np.ndarray, dict_id: int, roi=None, mask=None) -> dict[int, np.ndarray]:
    """{marker id: (4, 2) corners} of one image (duplicate ids are dropped: they are ambiguous)."""
    import cv2

    im = _apply_roi(img, roi, mask)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dict_id), params)
    corners, ids, _ = det.detectMarkers(im)
    out: dict[int, np.ndarray] = {}
    dup: set[int] = set()
    if ids is None:
        return out
    for c, i in zip(corners, np.asarray(ids).ravel()):
        i = int(i)
        if i in out:
            dup.add(i)
        out[i] = np.asarray(c, dtype=np.float64).reshape(4, 2)
    for i in dup:
        del out[i]
    return out


def target_correspondences(img0: np.ndarray, img1: np.ndarray, spec: str, roi0=None, roi1=None, mask0=None, mask1=None) -> Correspondences:
    """Exact correspondences from a known target seen in both images (EstimationError if not found)."""
    import cv2

    kind, arg = parse_target(spec)
    if kind == "chessboard":
        cols, rows, flip = arg  # type: ignore[misc]
        c0 = detect_chessboard(img0, (cols, rows), roi0, mask0)
        c1 = detect_chessboard(img1, (cols, rows), roi1, mask1)
        for name, c in (("initial", c0), ("goal", c1)):
            if c is None:
                raise EstimationError(
                    f"no {cols}x{rows} chessboard found in the {name} image",
                    hint="check the inner-corner count COLSxROWS (e.g. a board of 10x7 squares has 9x6 inner corners) and that the whole board is visible",
                )
        size = (img0.shape[1], img0.shape[0])
        cands = []
        for perm in _grid_permutations(cols, rows):
            q1 = c1[perm]
            H, _ = cv2.findHomography(q1, c0, 0)
            if H is not None:
                cands.append((_inplane_rotation_deg(H, size), q1, H))
        if not cands:
            raise EstimationError("chessboard corners do not fit a homography", hint="check the board size")
        votes = _feature_votes(img0, img1, [c[2] for c in cands], c0)
        rule = "feature-votes"
        order = sorted(range(len(cands)), key=lambda i: (-votes[i], cands[i][0]))
        if len(cands) > 1 and votes[order[0]] < max(MIN_VOTES, 2 * votes[order[1]]):
            rule = "smallest-inplane-rotation"
            order = sorted(range(len(cands)), key=lambda i: cands[i][0])
        warn = []
        if rule != "feature-votes" and len(cands) > 1:
            warn.append(f"chessboard orientation is ambiguous (the {cols}x{rows} grid is symmetric and its surroundings do not tell): "
                        "assumed the board turned less than 90 deg about its normal; if the camera rolled more, use "
                        f"--features chessboard:{cols}x{rows}:flip, or a marker target (aruco/apriltag)")
        if flip and len(cands) > 1:
            order = order[1:] + order[:1]
            rule += "+flip"
        best = cands[order[0]]
        return Correspondences(c0, best[1], [f"c{k}" for k in range(cols * rows)], spec, None,
                               {"keypoints0": int(c0.shape[0]), "keypoints1": int(c1.shape[0]), "matches": int(c0.shape[0]),
                                "board_inplane_rotation_deg": round(best[0], 3), "board_orientation_rule": rule,
                                "board_orientation_votes": [int(votes[i]) for i in order], "warnings": warn}, exact=True)
    m0 = detect_markers(img0, arg, roi0, mask0)  # type: ignore[arg-type]
    m1 = detect_markers(img1, arg, roi1, mask1)  # type: ignore[arg-type]
    common = sorted(set(m0) & set(m1))
    if not common:
        raise EstimationError(
            f"no {spec} marker seen in both images ({len(m0)} in the initial, {len(m1)} in the goal image)",
            hint="check the dictionary/family name and that the markers are visible and large enough",
        )
    p0 = np.vstack([m0[i] for i in common])
    p1 = np.vstack([m1[i] for i in common])
    ids = [f"m{i}.{k}" for i in common for k in range(4)]
    return Correspondences(p0, p1, ids, spec, None,
                           {"keypoints0": 4 * len(m0), "keypoints1": 4 * len(m1), "matches": int(p0.shape[0]),
                            "markers_common": [int(i) for i in common]}, exact=True)
