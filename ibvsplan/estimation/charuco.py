"""ChArUco boards (cv2.aruco): the board's layout from its markers, then its chessboard corners.

A ChArUco board of COLS x ROWS squares carries a marker in every white square, numbered row-major from 0; its
chessboard corners (ids row-major over the (COLS - 1) x (ROWS - 1) inner corners) are interpolated from the
markers around them and refined on the image (``cv2.aruco.CharucoDetector``).  That needs the board: its size, its
marker-to-square ratio and whether it follows OpenCV's pattern before 4.6 (``legacy``: boards with an even number
of rows start with the other colour; calib.io boards too).  We infer what the user does not give from the
markers seen:

* **layout** (COLS, ROWS, legacy): for each hypothesis the marker centres of the board (square units) are mapped to
  the detected centres by one homography per view; a hypothesis fits when the residual is below
  ``LAYOUT_RMS`` of the marker side in every view with at least ``MIN_MARKERS`` non-collinear markers.  ROWS only
  bounds the ids (the corner ids depend on COLS alone): the smallest that holds every id seen.
* **ratio**: the marker side over the square side that best maps the board's marker corners on the detected ones
  (a grid of ``RATIOS``).

Every view is searched with the same layout, so that the corner ids agree between views.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CharucoLayout", "infer_layout", "charuco_corners", "make_board", "MIN_MARKERS", "LAYOUT_RMS"]

#: markers a view needs for the layout fit, and the fit's residual limit (fraction of the marker side)
MIN_MARKERS = 4
LAYOUT_RMS = 0.08
#: board widths tried when the size is not given (squares per row)
COLS_RANGE = range(3, 25)
#: marker side / square side candidates
RATIOS = np.round(np.arange(0.30, 0.951, 0.01), 2)


@dataclass(frozen=True)
class CharucoLayout:
    """A ChArUco board: ``cols`` x ``rows`` squares, ``dict_id`` (cv2.aruco dictionary), ``ratio`` (marker side /
    square side), ``legacy`` (OpenCV's pattern before 4.6), ``rms`` (layout fit, fraction of the marker side)."""

    cols: int
    rows: int
    dict_id: int
    ratio: float
    legacy: bool
    rms: float = 0.0


def make_board(cols: int, rows: int, dict_id: int, ratio: float = 0.5, legacy: bool = False):
    """cv2.aruco.CharucoBoard of cols x rows squares of side 1 (marker side ``ratio``)."""
    import cv2

    b = cv2.aruco.CharucoBoard((int(cols), int(rows)), 1.0, float(ratio), cv2.aruco.getPredefinedDictionary(dict_id))
    b.setLegacyPattern(bool(legacy))
    return b


def _board_markers(cols: int, rows: int, dict_id: int, legacy: bool, ratio: float = 1.0) -> dict[int, np.ndarray]:
    """{marker id: (4, 2) corners on the board plane (square units)} for a marker side ``ratio``."""
    b = make_board(cols, rows, dict_id, 0.5, legacy)
    obj = np.asarray(b.getObjPoints(), np.float64)[:, :, :2]
    cen = obj.mean(axis=1, keepdims=True)
    corners = cen + (obj - cen) * (ratio / 0.5)
    return {int(i): c for i, c in zip(np.asarray(b.getIds()).ravel(), corners)}


def _rows_for(cols: int, max_id: int, dict_id: int, legacy: bool) -> int | None:
    """The fewest rows (>= 2) of a board ``cols`` wide that carries marker ``max_id`` (None beyond 64 rows)."""
    per_two_rows = cols  # two rows of squares carry cols markers
    rows = max(2, 2 * (max_id // per_two_rows))
    while rows <= 64:
        if len(_board_markers(cols, rows, dict_id, legacy)) > max_id:
            return rows
        rows += 1
    return None


def _fit_rms(board_pts: np.ndarray, img_pts: np.ndarray, side_px: float) -> float:
    """RMS (fraction of ``side_px``) of the homography board -> image fitted to the points."""
    import cv2

    H, _ = cv2.findHomography(board_pts, img_pts, 0)
    if H is None:
        return np.inf
    q = np.c_[board_pts, np.ones(len(board_pts))] @ H.T
    return float(np.sqrt(np.mean(np.sum((q[:, :2] / q[:, 2:3] - img_pts) ** 2, axis=1)))) / max(side_px, 1e-9)


def _spread_ok(pts: np.ndarray) -> bool:
    """Board points (k, 2) not (nearly) collinear: their smaller principal extent is at least half a square."""
    if len(pts) < MIN_MARKERS:
        return False
    return float(np.sqrt(np.linalg.eigvalsh(np.cov(pts.T))[0])) >= 0.5


def _side_px(corners: np.ndarray) -> float:
    return float(np.median(np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2)))


def _layout_rms(layout_markers: dict[int, np.ndarray], views: list[dict[int, np.ndarray]]) -> float:
    worst = 0.0
    for v in views:
        ids = [i for i in sorted(v) if i in layout_markers]
        if len(ids) < len(v):  # a marker the board does not carry
            return np.inf
        b = np.array([layout_markers[i].mean(axis=0) for i in ids])
        if not _spread_ok(b):
            return np.inf
        im = np.array([v[i] for i in ids])
        worst = max(worst, _fit_rms(b, im.mean(axis=1), _side_px(im)))
    return worst


def _best_ratio(cols: int, rows: int, dict_id: int, legacy: bool, views: list[dict[int, np.ndarray]]) -> float:
    """The marker/square ratio among ``RATIOS`` that maps the board's marker corners best (summed over views)."""
    import cv2

    ref = _board_markers(cols, rows, dict_id, legacy, 1.0)
    cost = np.zeros(RATIOS.size)
    for v in views:
        ids = sorted(v)
        cen = np.array([ref[i].mean(axis=0) for i in ids])
        unit = np.array([ref[i] for i in ids]) - cen[:, None]          # corner offsets at ratio 1
        im = np.array([v[i] for i in ids])
        H, _ = cv2.findHomography(cen, im.mean(axis=1), 0)
        if H is None:
            continue
        pts = cen[None, :, None, :] + RATIOS[:, None, None, None] * unit[None]   # (R, k, 4, 2)
        q = np.concatenate([pts, np.ones(pts.shape[:-1] + (1,))], axis=-1) @ H.T
        err = np.linalg.norm(q[..., :2] / q[..., 2:3] - im[None], axis=-1)
        cost += np.mean(err ** 2, axis=(1, 2)) / _side_px(im) ** 2
    return float(RATIOS[int(np.argmin(cost))])


def infer_layout(dict_id: int, views: list[dict[int, np.ndarray]], size: tuple[int, int] | None = None) -> CharucoLayout | None:
    """The ChArUco board that the markers ``views`` ({id: (4, 2) corners} per view, one dictionary) fit (module
    doc), or None.  ``size`` (COLS, ROWS) squares when known; else every width in ``COLS_RANGE``."""
    views = [v for v in views if v]
    if not views or any(len(v) < MIN_MARKERS for v in views):
        return None
    max_id = max(max(v) for v in views)
    best = None
    for cols in ([size[0]] if size else COLS_RANGE):
        for legacy in (False, True):
            rows0 = size[1] if size else _rows_for(cols, max_id, dict_id, legacy)
            for rows in ([rows0] if size or rows0 is None else [rows0, rows0 + 1]):
                if rows is None:
                    continue
                rms = _layout_rms(_board_markers(cols, rows, dict_id, legacy), views)
                if rms <= LAYOUT_RMS and (best is None or rms < best[0] - 1e-9):
                    best = (rms, cols, rows, legacy)
    if best is None:
        return None
    rms, cols, rows, legacy = best
    return CharucoLayout(cols, rows, dict_id, _best_ratio(cols, rows, dict_id, legacy, views), legacy, round(rms, 4))


def charuco_corners(img: np.ndarray, layout: CharucoLayout, markers: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
    """{corner id: (2,) refined pixel} of the board's chessboard corners in ``img`` from its detected ``markers``."""
    import cv2

    if not markers:
        return {}
    board = make_board(layout.cols, layout.rows, layout.dict_id, layout.ratio, layout.legacy)
    det = cv2.aruco.CharucoDetector(board)
    ids = sorted(markers)
    mc = [np.asarray(markers[i], np.float32).reshape(1, 4, 2) for i in ids]
    mi = np.array(ids, np.int32).reshape(-1, 1)
    cc, ci, _, _ = det.detectBoard(img, markerCorners=mc, markerIds=mi)
    if ci is None or cc is None:
        return {}
    return {int(i): np.asarray(c, np.float64).reshape(2) for c, i in zip(cc, np.asarray(ci).ravel())}


def corner_xyz(layout: CharucoLayout, ids) -> np.ndarray:
    """(n, 3) board coordinates (square units, z = 0) of chessboard corner ``ids``."""
    b = make_board(layout.cols, layout.rows, layout.dict_id, layout.ratio, layout.legacy)
    allc = np.asarray(b.getChessboardCorners(), np.float64).reshape(-1, 3)
    return allc[np.asarray(list(ids), int)]
