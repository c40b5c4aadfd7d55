"""The inner-corner grid of a chessboard of unknown size (``--features auto``): a gray image in, (COLS, ROWS) out.

OpenCV's chessboard detectors need the size, and trying sizes costs 0.1-0.3 s per failed size; its sector-based
detector with ``CALIB_CB_LARGER`` returns partial or mis-connected grids on busy backgrounds (the ViSP 2022 set).
We count the squares instead, as the classic detector finds them:

1. **Black squares**: adaptive threshold (block ``BLOCK_FRACTION`` of the short side), the white grown by
   ``DILATE`` pixels so that black squares touching at a corner come apart, contours approximated by convex
   quadrilaterals (not touching the image border).  A few milliseconds at 640x480.
2. **Lattice**: two black squares of a chessboard touch at a corner (closer than ``TOUCH_FRACTION`` of their
   side).  Walking the largest connected set from one square, each touch is a diagonal step (+-1, +-1) in square
   coordinates, read from which corner touches which (the corners are in clockwise order: perspective keeps the
   handedness of a board seen from its front).  A walk that reaches a square at two positions is no board.
3. **Size and completeness**: the squares span (COLS + 1) x (ROWS + 1) squares, so COLS x ROWS inner corners.
   The set must hold the black squares of that rectangle (all but ``MAX_MISSING``), and on each of the four
   sides the line of squares just outside it must be visible (in the strip next to the board) and plain (the board's margin or frame: no checker alternation along it,
   ``square levels`` through the homography of the squares' centres).  A board that goes on beyond the image
   border is refused: two views of different parts of it would be numbered alike.

The caller checks the size with the exact-size detector (``targets.detect_chessboard``), which gives the accurate
corners.  Sizes are reported as (larger, smaller): the detectors number a board in either orientation.
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["chessboard_size", "black_squares", "square_lattice", "MIN_SIDE", "MIN_CORNERS"]

#: smallest inner-corner count per side, and of the whole grid
MIN_SIDE = 3
MIN_CORNERS = 12
#: adaptive-threshold block as a fraction of the image's short side (OpenCV's classic detector: 0.2 and 0.1)
BLOCK_FRACTION = 0.2
#: passes (white dilation px, threshold offset C): the first whose board is complete wins
PASSES = ((2, 0), (1, 0), (2, 5))
#: two squares touch when corners are closer than this fraction of their mean side
TOUCH_FRACTION = 0.35
#: a line of squares continues the checker pattern when consecutive squares alternate by at least this fraction of
#: the board's contrast, on this fraction of the pairs; the line outside a board must not
ALTERNATION = 0.5
ALTERNATION_AGREEMENT = 0.5
#: ... judged in the strip of the line next to the board, from STRIP of a square to it (a margin cut short by the
#: image border is still seen there), on this fraction of the line's squares at least (else the board may go on)
STRIP = np.array([0.15, 0.25])
MIN_VISIBLE = 0.6
#: black squares of the board's rectangle that may be missing (glare, a reflection): this fraction
MAX_MISSING = 0.1
#: the board's own squares: contrast (gray levels) between black and white at least this
MIN_CONTRAST = 20.0

_DIRS = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])  # lattice direction of the corners, clockwise from top-left


def black_squares(img: np.ndarray, dilate: int = 2, offset: float = 0.0) -> np.ndarray:
    """Candidate black squares of a gray uint8 image: (n, 4, 2) convex quadrilaterals, corners clockwise (image
    coordinates, y down), none touching the image border."""
    import cv2

    h, w = img.shape[:2]
    block = int(BLOCK_FRACTION * min(h, w)) | 1
    th = cv2.adaptiveThreshold(img, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, max(block, 3), offset)
    if dilate:
        th = cv2.dilate(th, np.ones((3, 3), np.uint8), iterations=dilate)
    contours, _ = cv2.findContours(255 - th, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    quads = []
    for c in contours:
        area = cv2.contourArea(c)
        if area < 30 or area > 0.1 * h * w:
            continue
        q = cv2.approxPolyDP(c, 0.06 * cv2.arcLength(c, True), True)
        if len(q) != 4 or not cv2.isContourConvex(q):
            continue
        q = q.reshape(4, 2).astype(np.float64)
        if q[:, 0].min() <= 1 or q[:, 1].min() <= 1 or q[:, 0].max() >= w - 2 or q[:, 1].max() >= h - 2:
            continue
        e1, e2 = q[1] - q[0], q[2] - q[0]
        if e1[0] * e2[1] - e1[1] * e2[0] < 0:  # counter-clockwise on screen: reverse
            q = q[::-1]
        sides = np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1)
        if sides.min() >= 0.25 * sides.max():
            quads.append(q)
    return np.array(quads, np.float64).reshape(-1, 4, 2)


def _touches(quads: np.ndarray) -> list[list[tuple[int, int, int]]]:
    """Per square, its touches (own corner k, other square j, its corner m): corners closer than TOUCH_FRACTION
    of the smaller square's side, between squares of similar size."""
    from scipy.spatial import cKDTree

    n = quads.shape[0]
    side = np.linalg.norm(quads - np.roll(quads, -1, axis=1), axis=2).mean(axis=1)
    pts = quads.reshape(-1, 2)
    nb: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
    for a, b in sorted(cKDTree(pts).query_pairs(r=TOUCH_FRACTION * float(np.max(side)))):
        i, k, j, m = a // 4, a % 4, b // 4, b % 4
        if i == j or max(side[i], side[j]) > 2.5 * min(side[i], side[j]):
            continue
        if np.linalg.norm(pts[a] - pts[b]) <= TOUCH_FRACTION * min(side[i], side[j]):
            nb[i].append((k, j, m))
            nb[j].append((m, i, k))
    return nb


def square_lattice(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The largest set of touching black squares with their square coordinates: (indices (k,) into ``quads``,
    lattice (k, 2) int (column, row) of each square, min at 0), or None when the walk is inconsistent or finds
    fewer than two squares."""
    nb = _touches(quads)
    comp_of = -np.ones(len(quads), int)
    comps: list[list[int]] = []
    for s in range(len(quads)):
        if comp_of[s] >= 0 or not nb[s]:
            continue
        comp_of[s] = len(comps)
        comp, todo = [s], [s]
        while todo:
            for _, j, _ in nb[todo.pop()]:
                if comp_of[j] < 0:
                    comp_of[j] = comp_of[s]
                    comp.append(j)
                    todo.append(j)
        comps.append(comp)
    if not comps:
        return None
    comp = max(comps, key=len)
    # walk: corner k of square i points along _DIRS[(k + rot[i]) % 4]
    rot, uv = {comp[0]: 0}, {comp[0]: (0, 0)}
    queue = deque([comp[0]])
    while queue:
        i = queue.popleft()
        for k, j, m in nb[i]:
            d = _DIRS[(k + rot[i]) % 4]
            rj = (int(np.flatnonzero((_DIRS == -d).all(axis=1))[0]) - m) % 4
            pos = (uv[i][0] + int(d[0]), uv[i][1] + int(d[1]))
            if j in uv:
                if uv[j] != pos or rot[j] != rj:
                    return None
                continue
            rot[j], uv[j] = rj, pos
            queue.append(j)
    idx = np.array(sorted(uv), int)
    lat = np.array([uv[i] for i in idx], int)
    if len(np.unique(lat, axis=0)) != len(lat):
        return None
    return idx, lat - lat.min(axis=0)


def _levels(img: np.ndarray, H: np.ndarray, u: np.ndarray, v: np.ndarray, ou=None, ov=None, need: int = 3) -> np.ndarray:
    """Mean gray level of squares (column u, row v) through H (square coordinates -> pixels), from samples at
    offsets (``ou``, ``ov``: fractions of the square, default a 3 x 3 grid at 0.3, 0.5, 0.7); a square with fewer
    than ``need`` samples in the image is NaN."""
    from .targets import _bilinear

    if ou is None:
        off = np.array([0.5, 0.3, 0.7])
        ou, ov = (a.ravel() for a in np.meshgrid(off, off))
    ou, ov = np.broadcast_arrays(np.asarray(ou, float), np.asarray(ov, float))
    uv = np.stack([u[:, None] + ou.ravel()[None], v[:, None] + ov.ravel()[None], np.ones((u.size, ou.size))], axis=-1)
    q = uv @ H.T
    p = q[..., :2] / q[..., 2:3]
    h, w = img.shape[:2]
    ok = np.isfinite(p).all(-1) & (p[..., 0] >= 0) & (p[..., 0] <= w - 1) & (p[..., 1] >= 0) & (p[..., 1] <= h - 1)
    vals = _bilinear(img, np.where(ok[..., None], p, 0.0))
    n = ok.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n >= need, (vals * ok).sum(axis=1) / n, np.nan)


def _outer_line(img: np.ndarray, H: np.ndarray, side: str, cols: int, rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, levels) of the line of squares just outside the board on ``side`` (L, R, T, B), sampled in the strip
    next to the board (``STRIP`` of a square from its outer squares, across the line's middle): a margin cut short
    by the image border is still seen there."""
    along = np.array([0.3, 0.5, 0.7])
    if side in "LR":
        u, v = np.full(rows, -1 if side == "L" else cols), np.arange(rows)
        ou, ov = np.meshgrid(1.0 - STRIP if side == "L" else STRIP, along)
    else:
        u, v = np.arange(cols), np.full(cols, -1 if side == "T" else rows)
        ov, ou = np.meshgrid(1.0 - STRIP if side == "T" else STRIP, along)
    return u, v, _levels(img, H, u, v, ou.ravel(), ov.ravel(), need=2)


def _board_complete(img: np.ndarray, quads: np.ndarray, lat: np.ndarray) -> bool:
    """Every black square of the lattice's rectangle is there, the board shows a checker contrast, and the four
    lines of squares around the rectangle are visible and plain (module doc, step 3)."""
    import cv2

    cols, rows = lat.max(axis=0) + 1
    parity = int(lat[0].sum() % 2)
    if lat.shape[0] < (1.0 - MAX_MISSING) * sum(1 for u in range(cols) for v in range(rows) if (u + v) % 2 == parity):
        return False
    H, _ = cv2.findHomography(lat + 0.5, quads.mean(axis=1), 0)
    if H is None:
        return False
    uu, vv = np.meshgrid(np.arange(cols), np.arange(rows))
    inside = _levels(img, H, uu.ravel(), vv.ravel())
    black = (uu.ravel() + vv.ravel()) % 2 == parity
    if not np.isfinite(inside).all():
        return False
    contrast = float(np.median(inside[~black]) - np.median(inside[black]))
    if contrast < MIN_CONTRAST:
        return False
    for side in "LRTB":
        u, v, a = _outer_line(img, H, side, cols, rows)
        seen = np.isfinite(a)
        if seen.mean() < MIN_VISIBLE:
            return False  # the board may go on beyond the image border
        par = np.where((u + v) % 2 == parity, -1.0, 1.0)  # a continued pattern: white (+) where the parity says so
        step = par[:-1] * (a[:-1] - a[1:]) / contrast
        pairs = seen[:-1] & seen[1:]
        if pairs.any() and float(np.mean(step[pairs] >= ALTERNATION)) >= ALTERNATION_AGREEMENT:
            return False  # the checker goes on: a part of a larger board
    return True


def chessboard_size(img: np.ndarray) -> tuple[int, int] | None:
    """(COLS, ROWS) inner corners of the chessboard in the gray uint8 ``img``, the larger count first, or None:
    no complete board (module doc), or one smaller than ``MIN_SIDE`` on a side or ``MIN_CORNERS`` in all."""
    for dilate, offset in PASSES:
        quads = black_squares(img, dilate, offset)
        if quads.shape[0] < MIN_CORNERS // 2:
            continue
        lat = square_lattice(quads)
        if lat is None:
            continue
        idx, uv = lat
        c, r = (int(x) for x in uv.max(axis=0))  # (squares - 1) per side = inner corners
        if min(c, r) < MIN_SIDE or c * r < MIN_CORNERS:
            continue
        if _board_complete(img, quads[idx], uv):
            return (max(c, r), min(c, r))
    return None
