"""Stage 1, correspondences: two gray images (or the user's matches) -> matched raw pixels.

``find_correspondences(img0, img1, features, matches, roi0, roi1, mask0, mask1)`` returns a
:class:`~ibvsplan.estimation.features.Correspondences` (the contract: ``p0_px``, ``p1_px`` (n, 2) raw pixels,
``ids`` (n,), ``kind``, ``score`` (n,) descriptor distance ratio or None, ``stats``, ``exact``):

* ``matches`` given (``--matches``): those pixels (checked to lie inside the images), kind ``matches``;
* a target spelling (``chessboard:CxR``, ``aruco:DICT``, ``apriltag:FAMILY``, ``charuco:CxR:DICT``): exact corner ids,
  ``exact=True``, and the target's geometry (``target_xyz``, ``target_group``);
* ``auto``: a target found in both views (``target_search``: any chessboard, common marker dictionaries, ChArUco
  boards), else SIFT; ``stats['auto']`` says which;
* ``sift`` / ``orb``: ratio test + mutual check; matches that repeat another one (the same pixel in both
  images within ``DUPLICATE_PX``: SIFT returns one keypoint per dominant orientation) are dropped, so that
  every match counts once as evidence.

``find_tracks(img0, img1, img2, ...)`` is the same stage for three views (the translation probe, issue 9):
initial-goal and initial-probe correspondences joined on their ids (the keypoint in the initial image, the
target corner, the matches file's row) into tracks seen in all three views.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from .features import Correspondences

__all__ = ["find_correspondences", "find_tracks", "auto_correspondences", "drop_duplicates", "DUPLICATE_PX"]

#: two matches closer than this (px) in both images are one match
DUPLICATE_PX = 0.5


def drop_duplicates(corr: Correspondences, tol_px: float = DUPLICATE_PX) -> Correspondences:
    """Keep the first (best ratio, else first in order) of matches that coincide in both images."""
    if corr.n < 2:
        return corr
    key = np.round(np.hstack([corr.p0_px, corr.p1_px]) / tol_px).astype(np.int64)
    order = np.arange(corr.n) if corr.score is None else np.argsort(corr.score, kind="stable")
    _, first = np.unique(key[order], axis=0, return_index=True)
    keep = np.sort(order[first])
    if keep.size == corr.n:
        return corr
    out = corr.subset(keep)
    out.stats["duplicates_dropped"] = int(corr.n - keep.size)
    return out


def _check_inside(p: np.ndarray, name: str, W_img: int, H_img: int, columns: str) -> None:
    out = (p[:, 0] < -0.5) | (p[:, 0] > W_img - 0.5) | (p[:, 1] < -0.5) | (p[:, 1] > H_img - 0.5)
    if out.any():
        raise InputError(f"{int(out.sum())} matched point(s) lie outside the {name} image ({W_img}x{H_img})",
                         hint=f"matches are {columns} in pixels of these images")


def find_correspondences(img0: np.ndarray, img1: np.ndarray, features: str = "sift", matches=None, roi0=None,
                         roi1=None, mask0=None, mask1=None, timings: dict | None = None) -> Correspondences:
    """Matched raw pixels between ``img0`` (initial) and ``img1`` (goal), gray uint8 (H, W) of one size.

    Raises InputError (exit 3) for user matches outside the images, EstimationError (exit 5) when nothing
    can be matched (too few keypoints, no target)."""
    tm = timings if timings is not None else {}
    H_img, W_img = img0.shape[:2]
    t0 = time.perf_counter()
    if matches is not None:
        m = tuple(matches)
        p0r, p1r = np.asarray(m[0], float).reshape(-1, 2), np.asarray(m[1], float).reshape(-1, 2)
        ids = list(m[2]) if len(m) > 2 and m[2] is not None else [str(i) for i in range(p0r.shape[0])]
        for name, p in (("initial", p0r), ("goal", p1r)):
            _check_inside(p, name, W_img, H_img, "u0,v0 (initial) and u1,v1 (goal)")
        return Correspondences(p0r, p1r, [str(i) for i in ids], "matches", None,
                               {"keypoints0": int(p0r.shape[0]), "keypoints1": int(p1r.shape[0]),
                                "matches": int(p0r.shape[0])}, exact=False)
    from .targets import is_target_spec, target_correspondences

    spec = str(features).strip()
    if spec.lower() == "auto":
        return auto_correspondences(img0, img1, roi0, roi1, mask0, mask1, timings=tm)
    if is_target_spec(spec):
        corr = target_correspondences(img0, img1, spec, roi0, roi1, mask0, mask1)
        tm["detect"] = tm.get("detect", 0.0) + time.perf_counter() - t0
        return corr
    from .features import match_features

    return drop_duplicates(match_features(img0, img1, spec.lower(), roi0, roi1, mask0, mask1, timings=tm))


def auto_correspondences(img0: np.ndarray, img1: np.ndarray, roi0=None, roi1=None, mask0=None, mask1=None,
                         timings: dict | None = None) -> Correspondences:
    """Stage 1 for ``--features auto``: the target found in both views (``target_search.find_target``), else SIFT
    matches (``features.match_features``, duplicates dropped as for ``--features sift``; OpenCV's RNG seeded with 0
    first, as the pipeline does before stage 1, so the matches are those of ``--features sift``).  ``stats['auto']``
    names what was used; ``timings['detect']`` includes the search."""
    import cv2

    from .features import match_features
    from .target_search import find_target

    tm = timings if timings is not None else {}
    t0 = time.perf_counter()
    corr = find_target(img0, img1, roi0, roi1, mask0, mask1)
    tm["target_search"] = tm.get("target_search", 0.0) + time.perf_counter() - t0
    if corr is not None:
        tm["detect"] = tm.get("detect", 0.0) + time.perf_counter() - t0
        return corr
    # the search drew from OpenCV's RNG (the sector-based chessboard detector); FLANN's trees draw from it too:
    # seeded as the pipeline seeds stage 1, auto without a target gives exactly --features sift's matches
    cv2.setRNGSeed(0)
    corr = drop_duplicates(match_features(img0, img1, "sift", roi0, roi1, mask0, mask1, timings=tm))
    corr.stats["auto"] = "sift"
    return corr


def _auto_for_three(img0, img1, img2, roi0, roi1, mask0, mask1, tm: dict) -> tuple[str, str]:
    """``--features auto`` for three views: (spelling, what was found) of the target seen in the initial and goal
    views when the probe view shows the same one, else SIFT."""
    from .target_search import find_target

    t0 = time.perf_counter()
    t01 = find_target(img0, img1, roi0, roi1, mask0, mask1)
    t02 = None if t01 is None else find_target(img0, img2, roi0, roi0, mask0, mask0)
    tm["target_search"] = tm.get("target_search", 0.0) + time.perf_counter() - t0
    if t01 is not None and t02 is not None and t02.kind == t01.kind:
        return t01.kind, str(t01.stats["auto"])
    return "sift", "sift"


def find_tracks(img0: np.ndarray, img1: np.ndarray, img2: np.ndarray | None, features: str = "sift", matches=None,
                roi0=None, roi1=None, mask0=None, mask1=None, timings: dict | None = None) -> tuple[Correspondences, np.ndarray]:
    """Stage 1 for three views: tracks seen in the initial (``img0``), goal (``img1``) and probe (``img2``) images.

    Returns (``Correspondences`` of the tracks' initial/goal raw pixels, in the order of the initial-goal
    matches, ``p2_px`` (n, 2) their raw pixels in the probe image).  ``matches`` with a probe column pair
    (``.p2_px``, the ``u2,v2`` columns of a matches file) are the tracks as given (``img2`` may then be None);
    otherwise the initial image is matched to the goal and to the probe (natural features: detected once, so
    the ids name the same keypoints; targets: the same corner ids) and the two sets are joined on their ids.
    The probe image is searched with the initial image's ``roi0`` / ``mask0`` (the probe is a small
    translation of the initial view).  ``stats`` adds ``matches_initial_goal``, ``matches_initial_probe`` and
    ``tracks``.  Raises as :func:`find_correspondences`; InputError (exit 3) for probe points outside the image
    or a matches file without ``u2,v2``."""
    from .probe import join_tracks

    tm = timings if timings is not None else {}
    H_img, W_img = img0.shape[:2]
    if matches is not None:
        p2 = getattr(matches, "p2_px", None)
        if p2 is None and len(tuple(matches)) > 3:
            p2 = tuple(matches)[3]
        if p2 is None:
            raise InputError("the matches file has no u2,v2 columns (the points in the probe image)",
                             hint="add u2,v2 to every row of --matches, or drop --matches to detect features")
        corr = find_correspondences(img0, img1, features, tuple(matches)[:3], timings=tm)
        p2 = np.asarray(p2, np.float64).reshape(-1, 2)
        if p2.shape != corr.p0_px.shape or not np.all(np.isfinite(p2)):
            raise InputError(f"the matches have {p2.shape[0]} probe points for {corr.n} rows",
                             hint="give u2,v2 on every row")
        _check_inside(p2, "probe", W_img, H_img, "u2,v2 (probe)")
        corr.stats.update(matches_initial_goal=corr.n, matches_initial_probe=corr.n, tracks=corr.n)
        return corr, p2
    if img2 is None:
        raise InputError("no probe image given", hint="give --probe PROBE (or --probe-index I for a bag)")
    from .targets import is_target_spec

    spec, auto = str(features).strip(), None
    if spec.lower() == "auto":
        spec, auto = _auto_for_three(img0, img1, img2, roi0, roi1, mask0, mask1, tm)
    if is_target_spec(spec):
        c01 = find_correspondences(img0, img1, spec, None, roi0, roi1, mask0, mask1, timings=tm)
        c02 = find_correspondences(img0, img2, spec, None, roi0, roi0, mask0, mask0, timings=tm)
    else:
        from .features import detect, match_features

        kind = spec.lower()
        t0 = time.perf_counter()
        initial = detect(img0, kind, roi0, mask0)
        tm["detect"] = tm.get("detect", 0.0) + time.perf_counter() - t0
        c01 = drop_duplicates(match_features(img0, img1, kind, roi0, roi1, mask0, mask1, timings=tm, initial=initial))
        c02 = drop_duplicates(match_features(img0, img2, kind, roi0, roi0, mask0, mask0, timings=tm, initial=initial))
    _p0, p2, _p1, ids = join_tracks(c01.ids, c01.p0_px, c01.p1_px, c02.ids, c02.p0_px, c02.p1_px)
    where = {i: k for k, i in enumerate(c01.ids)}
    corr = c01.subset(np.array([where[i] for i in ids], dtype=np.int64))
    corr.stats.update(matches_initial_goal=c01.n, matches_initial_probe=c02.n, tracks=corr.n)
    if auto is not None:
        corr.stats["auto"] = auto
    if "keypoints1" in c02.stats:
        corr.stats["keypoints_probe"] = int(c02.stats["keypoints1"])
    return corr, p2
