"""Target correspondences: chessboard inner corners, ArUco and AprilTag marker corners (cv2 / cv2.aruco).

Spellings (``--features``): ``chessboard:COLSxROWS`` (inner corners, e.g. ``chessboard:9x6``),
``aruco:DICT_4X4_50`` (any ``cv2.aruco.DICT_*`` name, ``DICT_`` optional), ``apriltag:36h11``
(``16h5``, ``25h9``, ``36h10``, ``36h11``), ``charuco:COLSxROWS:DICT`` (a ChArUco board of COLS x ROWS squares,
e.g. ``charuco:5x7:DICT_4X4_50``; its marker ratio and pattern version are read from the markers: ``charuco``).
``auto`` (``target_search``) finds any of these itself.

Ids are stable: chessboard corner ``c<k>`` (row-major index in the initial image),
marker corner ``m<marker id>.<corner 0..3>`` (corner order of cv2.aruco: clockwise from top-left
of the marker), ChArUco corner ``q<corner id>`` (OpenCV's numbering of the board).  Every target also gives its
geometry (``Correspondences.target_xyz``, ``target_group``) for the pose of each view (``target_pose``).

Chessboard orientation rule: a detector numbers the inner corners of each image on its own, and a corner
grid looks the same after a half turn (and quarter turns for square grids), so the goal numbering is chosen
among the grid symmetries (``_grid_permutations``).  The squares decide first: a board of C x R inner corners
has (C+1) x (R+1) squares, and when C + R is odd (9x6, the common board) a half turn swaps the colours of
the squares, so the colour of the square next to the first corner fixes the orientation.  We read it
robustly: the mean gray level of every inner square, and the sign of (even - odd squares) over all
neighbouring pairs (``MIN_SQUARE_CONTRAST`` gray levels, ``MIN_SQUARE_AGREEMENT`` of the pairs); numberings
whose sign differs from the initial image's are impossible.  For square boards with C odd the colours rule
out the quarter turns.  When more than one numbering remains (C + R even: a truly symmetric board) or the
colours cannot be read, the board's surroundings vote: for each numbering we take the board homography (goal
-> initial) and count SIFT matches of the whole images that it transfers within ``VOTE_PX`` (features on the
board's frame, table, ... agree only with the right numbering).  The numbering with the most votes wins if
it has at least ``MIN_VOTES`` and twice the runner-up's; otherwise (textureless surroundings) a symmetric
board falls back to the numbering with the smallest in-plane rotation (the board turned less than 90 deg
about its normal) with a warning, and ``chessboard:8x6:flip`` takes the other numbering; a C + R odd board
whose colours cannot be read is refused (EstimationError) rather than guessed.  ``:flip`` is refused for
C + R odd boards (InputError): nothing is ambiguous there.  The rule used is in the stats
(``board_orientation_rule``: ``square-colours``, ``feature-votes``, ``smallest-inplane-rotation``).
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import EstimationError, InputError
from .features import Correspondences, _mask_for

__all__ = ["parse_target", "target_correspondences", "detect_chessboard", "orient_chessboard", "square_colour_sign",
           "detect_markers", "is_target_spec", "chessboard_correspondences", "marker_correspondences",
           "charuco_correspondences", "MARKER_XYZ"]

APRILTAG_FAMILIES = ("16h5", "25h9", "36h10", "36h11")
VOTE_PX = 8.0
MIN_VOTES = 6
#: features closer to the board than this many squares beyond its inner corners do not vote
BOARD_PAD_SQUARES = 1.5
#: the square colours decide when (even - odd squares) has this median gray-level gap over neighbouring
#: pairs, with this fraction of the pairs agreeing in sign (a lit, sharp board: 100-200 levels, all pairs)
MIN_SQUARE_CONTRAST = 8.0
MIN_SQUARE_AGREEMENT = 0.9


def _feature_votes(img0, img1, Hs, board0, size_cr) -> list[int]:
    """Number of SIFT matches (outside the whole board in the initial image: its outer squares and a
    half-square rim, ``BOARD_PAD_SQUARES`` beyond the inner corners) that each homography goal -> initial
    transfers within VOTE_PX."""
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
    # off-board features break the symmetry; on-board ones (corners of the outer squares too: they repeat
    # under the symmetry and match their twins) agree with every numbering
    cols, rows = size_cr
    grid = np.stack(np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float)), axis=-1).reshape(-1, 2)
    Hg, _ = cv2.findHomography(grid, board0, 0)
    pad = BOARD_PAD_SQUARES
    box = np.array([[-pad, -pad], [cols - 1 + pad, -pad], [cols - 1 + pad, rows - 1 + pad], [-pad, rows - 1 + pad]])
    outline = cv2.perspectiveTransform(box.reshape(-1, 1, 2), Hg) if Hg is not None else board0.reshape(-1, 1, 2)
    hull = cv2.convexHull(outline.astype(np.float32))
    off = np.array([cv2.pointPolygonTest(hull, (float(x), float(y)), True) < -2.0 for x, y in a], bool)
    a, b = a[off], b[off]
    votes = []
    for H in Hs:
        q = np.hstack([b, np.ones((b.shape[0], 1))]) @ H.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = q[:, :2] / q[:, 2:3]
        votes.append(int(np.sum(np.linalg.norm(t - a, axis=1) < VOTE_PX)))
    return votes


def is_target_spec(spec: str) -> bool:
    return spec.split(":", 1)[0].lower() in ("chessboard", "aruco", "apriltag", "charuco")


def _aruco_dict(arg: str) -> int:
    """cv2.aruco dictionary id of ``DICT_4X4_50`` (``DICT_`` optional); InputError for an unknown name."""
    import cv2

    name = arg.strip().upper() or "DICT_4X4_50"
    if not name.startswith("DICT_"):
        name = "DICT_" + name
    if not hasattr(cv2.aruco, name):
        names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n == n.upper())
        raise InputError(f"unknown ArUco dictionary {arg!r}", hint="one of " + ", ".join(names))
    return getattr(cv2.aruco, name)


def parse_target(spec: str) -> tuple[str, object]:
    """``chessboard:9x6`` -> ("chessboard", (9, 6, flip)); ``aruco:DICT_4X4_50`` -> ("aruco", cv2 dict id);
    ``apriltag:36h11`` -> ("apriltag", cv2 dict id); ``charuco:5x7:DICT_4X4_50`` -> ("charuco", (5, 7, dict id)),
    the board's squares (not inner corners, as OpenCV's CharucoBoard counts them).  InputError on a bad spelling."""
    import cv2

    kind, _, arg = spec.partition(":")
    kind = kind.lower()
    if kind == "chessboard":
        m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*(?::\s*(flip))?\s*", arg, flags=re.IGNORECASE)
        if not m or int(m.group(1)) < 2 or int(m.group(2)) < 2:
            raise InputError(f"bad chessboard size {arg!r}", hint="give the inner corners as COLSxROWS, e.g. --features chessboard:9x6 (or chessboard:9x6:flip)")
        cols, rows, flip = int(m.group(1)), int(m.group(2)), bool(m.group(3))
        if flip and (cols + rows) % 2 == 1:
            raise InputError(f"chessboard:{cols}x{rows}:flip: a board of {cols}x{rows} inner corners is not symmetric "
                             "(COLS + ROWS is odd: a half turn swaps the square colours, which fix the orientation)",
                             hint=f"use --features chessboard:{cols}x{rows}; :flip is for boards with COLS + ROWS even, e.g. 8x6")
        return "chessboard", (cols, rows, flip)
    if kind == "aruco":
        return "aruco", _aruco_dict(arg)
    if kind == "charuco":
        m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*:\s*([A-Za-z0-9_]+)\s*", arg)
        if not m or int(m.group(1)) < 2 or int(m.group(2)) < 2:
            raise InputError(f"bad ChArUco board {arg!r}", hint="give its squares and dictionary as COLSxROWS:DICT, "
                                                                "e.g. --features charuco:5x7:DICT_4X4_50")
        dname = m.group(3)
        if dname.lower().replace("tag", "") in APRILTAG_FAMILIES:
            dname = "DICT_APRILTAG_" + dname.lower().replace("tag", "")
        return "charuco", (int(m.group(1)), int(m.group(2)), _aruco_dict(dname))
    if kind == "apriltag":
        fam = arg.strip().lower().replace("tag", "") or "36h11"
        if fam not in APRILTAG_FAMILIES:
            raise InputError(f"unknown AprilTag family {arg!r}", hint="one of " + ", ".join(APRILTAG_FAMILIES))
        return "apriltag", getattr(cv2.aruco, f"DICT_APRILTAG_{fam}")
    raise InputError(f"unknown target {spec!r}", hint="use chessboard:COLSxROWS, aruco:DICT_4X4_50, apriltag:36h11 or "
                                                     "charuco:COLSxROWS:DICT")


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


def _bilinear(img: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Gray levels of ``img`` at pixels ``p`` (..., 2) (bilinear, clamped to the image)."""
    h, w = img.shape[:2]
    x = np.clip(p[..., 0], 0, w - 1.001)
    y = np.clip(p[..., 1], 0, h - 1.001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    im = img.astype(np.float64)
    return ((1 - fy) * ((1 - fx) * im[y0, x0] + fx * im[y0, x0 + 1]) + fy * ((1 - fx) * im[y0 + 1, x0] + fx * im[y0 + 1, x0 + 1]))


def square_colour_sign(img: np.ndarray, grid: np.ndarray) -> tuple[float, float]:
    """(contrast, agreement) of the inner squares of a corner grid (rows, cols, 2) of ``img``.

    Square (i, j) lies between corner rows i, i+1 and columns j, j+1; its gray level is the mean of 9 samples
    inside it (the centre of its 4 corners and points 30 / 55 % of the way to each).  ``contrast`` = median over
    horizontally and vertically neighbouring squares of (even - odd square) with parity (i + j) % 2: its sign
    says whether the square next to the first corner is the light or the dark one.  ``agreement`` = fraction
    of the neighbouring pairs with that sign (1 for a sharp, evenly lit board)."""
    q = np.stack([grid[:-1, :-1], grid[:-1, 1:], grid[1:, 1:], grid[1:, :-1]], axis=2)  # (r-1, c-1, 4, 2)
    c = q.mean(axis=2, keepdims=True)
    pts = np.concatenate([c, c + 0.3 * (q - c), c + 0.55 * (q - c)], axis=2)  # (r-1, c-1, 9, 2)
    vals = _bilinear(img, pts).mean(axis=2)
    i, j = np.indices(vals.shape)
    even = (i + j) % 2 == 0
    dh = np.where(even[:, :-1], 1.0, -1.0) * (vals[:, :-1] - vals[:, 1:])
    dv = np.where(even[:-1, :], 1.0, -1.0) * (vals[:-1, :] - vals[1:, :])
    d = np.concatenate([dh.ravel(), dv.ravel()])
    contrast = float(np.median(d))
    agreement = float(np.mean(np.sign(d) == np.sign(contrast))) if contrast != 0 else 0.0
    return contrast, agreement


def _colours_decisive(contrast: float, agreement: float) -> bool:
    return abs(contrast) >= MIN_SQUARE_CONTRAST and agreement >= MIN_SQUARE_AGREEMENT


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


def orient_chessboard(img0: np.ndarray, img1: np.ndarray, c0: np.ndarray, c1: np.ndarray, size_cr: tuple[int, int],
                      flip: bool = False) -> tuple[np.ndarray, dict]:
    """Number the goal corners ``c1`` (n, 2) like the initial ones ``c0`` (row-major, as detected): the
    orientation rule of the module doc.  ``size_cr`` = (COLS, ROWS) inner corners.  Returns (goal corners in
    the initial numbering (n, 2), stats: ``board_orientation_rule``, ``board_orientation_votes``,
    ``board_inplane_rotation_deg``, ``board_square_contrast``, ``warnings``).  EstimationError if the
    corners fit no homography, or a C + R odd board's orientation cannot be told."""
    import cv2

    cols, rows = size_cr
    size = (img0.shape[1], img0.shape[0])
    cands = []
    for perm in _grid_permutations(cols, rows):
        q1 = c1[perm]
        H, _ = cv2.findHomography(q1, c0, 0)
        if H is not None:
            cands.append((_inplane_rotation_deg(H, size), q1, H))
    if not cands:
        raise EstimationError("chessboard corners do not fit a homography", hint="check the board size")
    # 1. the square colours (see module doc): numberings that swap them are impossible
    col0 = square_colour_sign(img0, c0.reshape(rows, cols, 2))
    cols1 = [square_colour_sign(img1, q1.reshape(rows, cols, 2)) for _, q1, _ in cands]
    readable = _colours_decisive(*col0) and all(_colours_decisive(*c) for c in cols1)
    alive = [k for k in range(len(cands)) if not readable or np.sign(cols1[k][0]) == np.sign(col0[0])]
    if not alive:  # pragma: no cover - a half turn of a C + R even board keeps the colours: never empty
        alive = list(range(len(cands)))
    rule, votes = "square-colours", None  # votes only where the colours leave a choice
    warn = []
    if len(alive) > 1:
        # 2. the surroundings vote among what the colours left (a symmetric board, or colours unreadable)
        votes = _feature_votes(img0, img1, [cands[k][2] for k in range(len(cands))], c0, (cols, rows))
        order = sorted(alive, key=lambda k: (-votes[k], cands[k][0]))
        rule = "feature-votes"
        if votes[order[0]] < max(MIN_VOTES, 2 * votes[order[1]]):
            if (cols + rows) % 2 == 1:
                raise EstimationError(
                    f"cannot tell the orientation of the {cols}x{rows} chessboard: its square colours are unreadable "
                    f"(contrast {col0[0]:.0f} / {', '.join(f'{c[0]:.0f}' for c in cols1)} gray levels, agreement "
                    f"{min([col0[1]] + [c[1] for c in cols1]):.2f}) and its surroundings do not tell",
                    hint="light the board evenly and keep it sharp, or use a marker target (aruco/apriltag)")
            # 3. a truly symmetric board with blank surroundings: assume less than 90 deg about its normal
            rule = "smallest-inplane-rotation"
            order = sorted(alive, key=lambda k: cands[k][0])
            warn.append(f"chessboard orientation is ambiguous (the {cols}x{rows} grid is symmetric and its surroundings do not tell): "
                        "assumed the board turned less than 90 deg about its normal; if the camera rolled more, use "
                        f"--features chessboard:{cols}x{rows}:flip, a board with COLS + ROWS odd (e.g. 9x6), or a marker target (aruco/apriltag)")
        if flip:
            order = order[1:] + order[:1]
            rule += "+flip"
        order += [k for k in range(len(cands)) if k not in alive]
    else:  # the colours decided (C + R odd: :flip was refused by parse_target)
        order = alive + [k for k in range(len(cands)) if k not in alive]
    best = cands[order[0]]
    return best[1], {"board_inplane_rotation_deg": round(best[0], 3), "board_orientation_rule": rule,
                     "board_orientation_votes": [] if votes is None else [int(votes[i]) for i in order],
                     "board_square_contrast": [round(col0[0], 1)] + [round(c[0], 1) for c in cols1], "warnings": warn}


#: a marker's corners in its own frame (side 1, centred; cv2.aruco's clockwise order from the top-left, y up: the
#: object points of cv2.SOLVEPNP_IPPE_SQUARE)
MARKER_XYZ = np.array([[-0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, -0.5, 0.0]])


def chessboard_correspondences(img0: np.ndarray, img1: np.ndarray, c0: np.ndarray, c1: np.ndarray,
                               size_cr: tuple[int, int], spec: str, flip: bool = False) -> Correspondences:
    """Correspondences of a chessboard's inner corners ``c0``, ``c1`` (cols*rows, 2, row-major as detected) of
    ``size_cr`` = (COLS, ROWS): the goal corners numbered like the initial ones (``orient_chessboard``), ids
    ``c<k>``, the board geometry (corner k at column k % COLS, row k // COLS, square units) for the pose."""
    cols, rows = size_cr
    q1, stats = orient_chessboard(img0, img1, c0, c1, (cols, rows), flip)
    k = np.arange(cols * rows)
    xyz = np.stack([k % cols, k // cols, np.zeros(k.size)], axis=1).astype(np.float64)
    return Correspondences(c0, q1, [f"c{i}" for i in k], spec, None,
                           {"keypoints0": int(c0.shape[0]), "keypoints1": int(c1.shape[0]), "matches": int(c0.shape[0]), **stats},
                           exact=True, target_xyz=xyz, target_group=np.zeros(k.size, np.int64))


def marker_correspondences(m0: dict[int, np.ndarray], m1: dict[int, np.ndarray], spec: str) -> Correspondences:
    """Correspondences of the markers seen in both views ({id: (4, 2) corners} each): ids ``m<id>.<corner>``, each
    marker its own rigid piece (``MARKER_XYZ``: its placement on the sheet is unknown).  EstimationError when no
    marker is in both."""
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
                            "markers_common": [int(i) for i in common]}, exact=True,
                           target_xyz=np.tile(MARKER_XYZ, (len(common), 1)), target_group=np.repeat(np.arange(len(common)), 4))


def charuco_correspondences(img0: np.ndarray, img1: np.ndarray, m0: dict[int, np.ndarray], m1: dict[int, np.ndarray],
                            layout, spec: str) -> Correspondences:
    """Correspondences of a ChArUco board's chessboard corners seen in both views (ids ``q<corner id>``; the board
    geometry, square units) from its markers ``m0``, ``m1`` and its ``layout`` (``charuco.CharucoLayout``).
    EstimationError when fewer than 4 corners are in both."""
    from .charuco import charuco_corners, corner_xyz

    q0, q1 = charuco_corners(img0, layout, m0), charuco_corners(img1, layout, m1)
    common = sorted(set(q0) & set(q1))
    if len(common) < 4:
        raise EstimationError(f"only {len(common)} ChArUco corners seen in both images ({len(q0)} in the initial, "
                              f"{len(q1)} in the goal image)", hint="show more of the board in both views")
    return Correspondences(np.array([q0[i] for i in common]), np.array([q1[i] for i in common]), [f"q{i}" for i in common],
                           spec, None, {"keypoints0": len(q0), "keypoints1": len(q1), "matches": len(common),
                                        "charuco": {"squares": [layout.cols, layout.rows], "marker_ratio": layout.ratio,
                                                    "legacy_pattern": layout.legacy, "markers_common": len(set(m0) & set(m1))}},
                           exact=True, target_xyz=corner_xyz(layout, common), target_group=np.zeros(len(common), np.int64))


def target_correspondences(img0: np.ndarray, img1: np.ndarray, spec: str, roi0=None, roi1=None, mask0=None, mask1=None) -> Correspondences:
    """Exact correspondences from a known target seen in both images (EstimationError if not found)."""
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
        return chessboard_correspondences(img0, img1, c0, c1, (cols, rows), spec, flip)
    if kind == "charuco":
        from .charuco import infer_layout

        cols, rows, dict_id = arg  # type: ignore[misc]
        m0, m1 = detect_markers(img0, dict_id, roi0, mask0), detect_markers(img1, dict_id, roi1, mask1)
        layout = infer_layout(dict_id, [m0, m1], (cols, rows))
        if layout is None:
            raise EstimationError(f"the {spec} markers do not fit a {cols}x{rows}-square ChArUco board in both images "
                                  f"({len(m0)} markers in the initial, {len(m1)} in the goal image)",
                                  hint="check the board size in squares (COLSxROWS) and the dictionary; at least "
                                       "4 markers, not in one line, must be visible in each view")
        return charuco_correspondences(img0, img1, m0, m1, layout, spec)
    return marker_correspondences(detect_markers(img0, arg, roi0, mask0), detect_markers(img1, arg, roi1, mask1), spec)  # type: ignore[arg-type]
