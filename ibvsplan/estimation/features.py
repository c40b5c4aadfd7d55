"""Natural-feature correspondences: OpenCV SIFT (default) or ORB, ratio test + mutual check.

Arrays in, arrays out.  Returns a :class:`Correspondences` with matched raw
pixels (OpenCV convention), stable ids (``k<index of the keypoint in image 0>``)
and a per-match score (descriptor distance ratio, lower is better).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import EstimationError, InputError

__all__ = ["Correspondences", "match_features", "FEATURE_KINDS", "RATIO", "SIFT_MAX_FEATURES", "SIFT_PRECISE_UPSCALE",
           "ORB_MAX_FEATURES"]

#: Lowe ratio threshold (best / second best distance).
RATIO = 0.8
#: SIFT: cap on keypoints per image (0 = no cap).  4000 keeps a 1280x960 pair under the speed budget.
SIFT_MAX_FEATURES = 4000
#: ORB: keypoints per image.
ORB_MAX_FEATURES = 2500
FEATURE_KINDS = ("sift", "orb")
#: SIFT detects on the half-size image above this long side (px); see ``detect``.
SIFT_HALF_RES_ABOVE = 1000
#: SIFT's first-octave upscale maps pixel x to 2x (unbiased keypoints; OpenCV's default is off).
SIFT_PRECISE_UPSCALE = True


@dataclass(frozen=True)
class Correspondences:
    """Output contract of the correspondence stage: matched raw pixels ``p0_px`` (n, 2) in the initial image and
    ``p1_px`` (n, 2) in the goal image (finite), ``ids`` (n,) stable string ids, ``kind`` (detector name, ``matches``
    for user matches, the target spelling for targets), ``score`` (n,) descriptor distance ratio (lower is
    better) or None, ``stats`` (counts for the report), ``exact`` (a known target: exact ids, no outliers).

    A target also gives its geometry: ``target_xyz`` (n, 3) each corner in the frame of its rigid piece of the
    target, in the piece's own unit (chessboard and ChArUco: the board plane z = 0, one square = 1; a marker:
    its square of side 1 centred at 0, corners in cv2.aruco's clockwise order), and ``target_group`` (n,) int:
    which piece (one for a board; one per marker, whose placement on the sheet is unknown).  None for natural
    features and user matches.  ``estimation.target_pose`` uses them for the motion (PnP on each view)."""

    p0_px: np.ndarray
    p1_px: np.ndarray
    ids: tuple
    kind: str
    score: np.ndarray | None = None
    stats: dict = field(default_factory=dict)
    exact: bool = False
    target_xyz: np.ndarray | None = None
    target_group: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen)
        p0 = np.asarray(self.p0_px, dtype=np.float64).reshape(-1, 2)
        p1 = np.asarray(self.p1_px, dtype=np.float64).reshape(-1, 2)
        ids = tuple(str(i) for i in self.ids)
        if p0.shape != p1.shape or len(ids) != p0.shape[0]:
            raise ValueError("p0_px, p1_px and ids must have the same length")
        if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))):
            raise ValueError("matched pixels must be finite")
        if self.score is not None:
            sc = np.asarray(self.score, dtype=np.float64).ravel()
            if sc.shape != (p0.shape[0],):
                raise ValueError("score must have one entry per match")
            set_("score", sc)
        set_("p0_px", p0)
        set_("p1_px", p1)
        set_("ids", ids)
        if (self.target_xyz is None) != (self.target_group is None):
            raise ValueError("target_xyz and target_group are given together")
        if self.target_xyz is not None:
            xyz = np.asarray(self.target_xyz, dtype=np.float64).reshape(-1, 3)
            grp = np.asarray(self.target_group, dtype=np.int64).ravel()
            if xyz.shape[0] != p0.shape[0] or grp.shape != (p0.shape[0],) or not np.all(np.isfinite(xyz)):
                raise ValueError("target_xyz (n, 3) and target_group (n,) need one finite row per match")
            set_("target_xyz", xyz)
            set_("target_group", grp)

    @property
    def n(self) -> int:
        return int(self.p0_px.shape[0])

    def subset(self, idx: np.ndarray) -> "Correspondences":
        idx = np.asarray(idx)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        return Correspondences(self.p0_px[idx], self.p1_px[idx], [self.ids[i] for i in idx], self.kind,
                               None if self.score is None else self.score[idx], dict(self.stats), self.exact,
                               None if self.target_xyz is None else self.target_xyz[idx],
                               None if self.target_group is None else self.target_group[idx])


def _mask_for(img: np.ndarray, roi, mask) -> np.ndarray | None:
    """uint8 detection mask from an ROI (x, y, w, h) and/or a mask array (non-zero = use)."""
    h, w = img.shape[:2]
    out = None
    if mask is not None:
        m = np.asarray(mask)
        if m.ndim == 3:
            m = m[..., 0]
        if m.shape != (h, w):
            raise InputError(f"mask is {m.shape[1]}x{m.shape[0]} but the image is {w}x{h}", hint="give a mask of the image size")
        out = (m > 0).astype(np.uint8) * 255
    if roi is not None:
        x, y, rw, rh = (int(round(float(v))) for v in roi)
        r = np.zeros((h, w), np.uint8)
        x0, y0, x1, y1 = max(0, x), max(0, y), min(w, x + rw), min(h, y + rh)
        if x1 <= x0 or y1 <= y0:
            raise InputError(f"ROI {x},{y},{rw},{rh} does not overlap the {w}x{h} image", hint="give --roi X,Y,W,H inside the image")
        r[y0:y1, x0:x1] = 255
        out = r if out is None else np.minimum(out, r)
    return out


def _detector(kind: str):
    import cv2

    if kind == "sift":
        # precise upscale: OpenCV's default doubling of the first octave shifts every keypoint by +0.25 px
        # (+0.5 px after the half-resolution mapping of ``detect``), measured against rendered truth
        return cv2.SIFT_create(nfeatures=SIFT_MAX_FEATURES, enable_precise_upscale=SIFT_PRECISE_UPSCALE)
    if kind == "orb":
        return cv2.ORB_create(nfeatures=ORB_MAX_FEATURES, scaleFactor=1.2, nlevels=8, fastThreshold=10)
    raise InputError(f"unknown feature detector {kind!r}", hint="use sift, orb, chessboard:COLSxROWS, aruco:DICT or apriltag:FAMILY")


def detect(img: np.ndarray, kind: str = "sift", roi=None, mask=None):
    """Keypoints (n, 2) float64 and descriptors of one gray uint8 image.

    SIFT on images larger than ``SIFT_HALF_RES_ABOVE`` px (long side) runs on the image halved with
    INTER_AREA: OpenCV's SIFT doubles its input, so this equals a first octave at full resolution,
    3x faster with the same pose accuracy (1280x960 synthetic pair: 0.011 vs 0.017 deg).  Half-size pixel
    i averages full-size pixels 2i and 2i+1, so it maps to (i + 0.5) * 2 - 0.5; with the precise upscale
    (``SIFT_PRECISE_UPSCALE``) the keypoints are unbiased at both sizes (median offset against rendered
    truth < 0.01 px, was +0.25 px at 640x480 and +0.5 px at 1280x960: docs/accuracy.md)."""
    import cv2

    det = _detector(kind)
    m = _mask_for(img, roi, mask)
    h, w = img.shape[:2]
    if kind == "sift" and max(h, w) > SIFT_HALF_RES_ABOVE:
        small = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        ms = None if m is None else cv2.resize(m, (w // 2, h // 2), interpolation=cv2.INTER_NEAREST)
        kps, desc = det.detectAndCompute(small, ms)
        pts = np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)
        sx, sy = w / (w // 2), h / (h // 2)
        pts = (pts + 0.5) * [sx, sy] - 0.5
        return pts, desc
    kps, desc = det.detectAndCompute(img, m)
    pts = np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)
    return pts, desc


def _knn(matcher, a, b, k):
    """(index (n, k), distance (n, k)) of the k nearest neighbours of each row of a in b (-1 / inf if missing)."""
    res = matcher.knnMatch(a, b, k=k)
    idx = np.full((len(a), k), -1, int)
    dist = np.full((len(a), k), np.inf)
    for q, ms in enumerate(res):
        for j, m in enumerate(ms[:k]):
            idx[q, j] = m.trainIdx
            dist[q, j] = m.distance
    return idx, dist


def _matcher(kind: str):
    import cv2

    if kind == "orb":
        return cv2.BFMatcher(cv2.NORM_HAMMING)
    # FLANN kd-trees: 2-3x faster than brute force for SIFT, same pose accuracy (api-notes sec. 1)
    return cv2.FlannBasedMatcher(dict(algorithm=1, trees=4), dict(checks=64))


def match_descriptors(d0, d1, kind: str, ratio: float = RATIO) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lowe ratio test (initial -> goal) + mutual nearest-neighbour check: (i0, i1, ratio) arrays.

    The backward search (goal -> initial) is run only for the goal descriptors that survived the
    ratio test, which keeps the mutual check at ~1.3x the cost of one search."""
    if d0 is None or d1 is None or len(d0) < 2 or len(d1) < 2:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    if kind != "orb":
        d0 = np.ascontiguousarray(d0, np.float32)
        d1 = np.ascontiguousarray(d1, np.float32)
    m = _matcher(kind)
    j, dist = _knn(m, d0, d1, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(dist[:, 1] > 0, dist[:, 0] / dist[:, 1], 0.0)
    ok = (j[:, 0] >= 0) & ((j[:, 1] < 0) | (r < ratio))
    i0 = np.flatnonzero(ok)
    i1 = j[i0, 0]
    if i0.size == 0:
        return i0, i1, r[i0]
    u1, inv = np.unique(i1, return_inverse=True)
    back, _ = _knn(_matcher(kind), d1[u1], d0, 1)
    mutual = back[inv, 0] == i0
    return i0[mutual], i1[mutual], r[i0[mutual]]


def match_features(img0: np.ndarray, img1: np.ndarray, kind: str = "sift", roi0=None, roi1=None, mask0=None, mask1=None,
                   ratio: float = RATIO, timings: dict | None = None, initial=None) -> Correspondences:
    """Detect ``kind`` features in both images and match them (ratio test + mutual nearest neighbour).

    Geometric verification happens later (``twoview``).  Raises EstimationError when an image has
    no features at all.  ``initial``: the (keypoints, descriptors) of ``img0`` from :func:`detect` with the
    same ``kind``, ``roi0``, ``mask0`` (matching one initial image to several others detects it once; the ids
    ``k<index>`` then name the same keypoints in every pair).
    """
    import time

    kind = kind.lower()
    t0 = time.perf_counter()
    q0, d0 = detect(img0, kind, roi0, mask0) if initial is None else initial
    q1, d1 = detect(img1, kind, roi1, mask1)
    t1 = time.perf_counter()
    for name, q in (("initial", q0), ("goal", q1)):
        if q.shape[0] < 5:
            raise EstimationError(
                f"only {q.shape[0]} {kind.upper()} keypoints in the {name} image",
                hint="the image has too little texture: try --features sift, a larger --roi, or a target (chessboard/aruco/apriltag)",
            )
    i0, i1, r = match_descriptors(d0, d1, kind, ratio)
    t2 = time.perf_counter()
    if timings is not None:
        timings["detect"] = timings.get("detect", 0.0) + (t1 - t0)
        timings["match"] = timings.get("match", 0.0) + (t2 - t1)
    order = np.argsort(i0, kind="stable")
    i0, i1, r = i0[order], i1[order], r[order]
    return Correspondences(q0[i0], q1[i1], [f"k{i}" for i in i0], kind, r,
                           {"keypoints0": int(q0.shape[0]), "keypoints1": int(q1.shape[0]), "matches": int(i0.size)})
