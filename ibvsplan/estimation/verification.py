"""Stage 5, verification: is the two-view model real, and is each inlier confirmed by more than its epipolar line?

Evidence (natural features ``sift``/``orb`` only; targets and ``--matches`` keep their own rules): the model
is refused (EstimationError, exit 5, with the numbers) unless

* it has at least ``MIN_INLIERS`` inliers (confirmed by their neighbours, see below), and at most
  ``MAX_UNSUPPORTED_FRACTION`` of its inliers contradict their neighbours,
* they are at least ``MIN_INLIER_RATIO`` of the matches given to it (the matches of the chosen motion),
* their convex hull covers at least ``MIN_SPREAD`` of the image (a clump of points fixes no motion), and
* it beats chance: ``log10 NFA <= MAX_LOG10_NFA`` (``evidence.log10_nfa``: the expected number of models as
  good among random matches), and
* its rotation is determined by the matches: refitted on each of ``FOLDS`` interleaved folds of the inliers
  it stays within ``MAX_ROTATION_SPREAD_DEG`` (a few matches on a small object fit many motions), and every fold
  gives a model (a fold that gives none is evidence too: "k of 3 folds give no model").  The translation
  direction K^-1 g of the folds is compared too: above ``TRANSLATION_SPREAD_WARN_DEG`` a warning with the numbers
  (not a refusal: on small parallax the image paths depend on it little, the camera path does).

Support (a false match that slides along its epipolar line satisfies the epipolar constraint and gets a
wrong depth): for the ``essential`` model (and the calibration-free ``probe`` and ``infinity`` models, whose
depths are epipolar too) the inverse depth of each inlier i is predicted from its
``SUPPORT_K`` nearest inliers (goal image) by a robust local affine fit (exact for a plane), and eq. 3 with
that depth puts i at ``pi(G p1_i + g / Z1_pred)``; farther than ``SUPPORT_PX`` from the measured ``p0_i``,
the inlier is unsupported and never kept.  (A homography or rotation fixes the position in 2-D: a
slid match is no inlier there.)  The descriptor ratio is kept for the selection, which prefers matches at
least ``RATIO_MARGIN`` below the ratio test's threshold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import EstimationError
from .evidence import MAX_LOG10_NFA, SAMPLE_SIZE, alpha_epipolar, alpha_transfer, log10_nfa
from .geometry import rotation_angle_deg, spread_fraction, translation_effect_px

__all__ = ["Verification", "verify", "neighbour_disagreement", "rotation_spread_deg", "fold_spread", "FoldSpread",
           "TRANSLATION_SPREAD_WARN_DEG", "MAX_ROTATION_SPREAD_DEG", "MIN_INLIERS", "MIN_INLIER_RATIO", "MIN_SPREAD",
           "SUPPORT_K", "SUPPORT_PX", "RATIO_MARGIN", "WELL_SUPPORTED_PX"]

MIN_INLIERS = 12
MIN_INLIER_RATIO = 0.25
MIN_SPREAD = 0.003
SUPPORT_K = 8
#: ... or this many single neighbours whose inverse depth puts it within SUPPORT_PX
SUPPORT_MIN = 2
#: the support check needs this many inliers (else every inlier counts as supported)
SUPPORT_MIN_POINTS = 8
#: agreement tolerance (px); at least 2 x the RANSAC threshold
SUPPORT_PX = 3.0
#: the selection prefers points that disagree with their neighbours by at most this (px)
WELL_SUPPORTED_PX = 1.0
#: a model whose inliers contradict their neighbours this often is refused (the motion itself is suspect)
MAX_UNSUPPORTED_FRACTION = 0.25
#: unsupported inliers are dropped silently up to this fraction (a few false matches), and warned about above
UNSUPPORTED_WARN_FRACTION = 0.05
#: stability: the rotation refitted on each of FOLDS interleaved folds of the inliers (<= FOLD_POINTS each) must
#: stay within MAX_ROTATION_SPREAD_DEG of the model's (a warning above ROTATION_SPREAD_WARN_DEG)
FOLDS = 3
FOLD_POINTS = 200
MAX_ROTATION_SPREAD_DEG = 5.0
ROTATION_SPREAD_WARN_DEG = 2.0
#: ... and the translation direction (K^-1 g) refitted on the folds: a warning above this (deg), never a refusal:
#: on short moves (visp_rbt_sequence with its K, 1-5 cm at 0.9 m, direction 5-83 deg off) the planned image paths
#: stay within 2.5 px of the ground-truth ones (the estimated R, t and depths explain the same small parallax);
#: the camera path (--camera-path) is what the direction changes
TRANSLATION_SPREAD_WARN_DEG = 10.0
#: matches whose ratio (best / second best distance) is this far below the ratio test's threshold are preferred
RATIO_MARGIN = 0.1
#: models whose depths come from a 1-D (epipolar) fit, so that a match slid along its line gets a wrong depth:
#: their inliers are checked against their neighbours (the probe's and infinity's depths are epipolar too)
SUPPORT_MODELS = ("essential", "probe", "infinity")


@dataclass(frozen=True)
class Verification:
    """Output contract of :func:`verify`.  Per model inlier (k,): ``supported`` bool (confirmed by the
    neighbours; all True where not checked), ``disagreement_px`` float (0 where not checked); ``checked``: the
    support check ran; ``evidence``: the numbers (candidates, inliers, inlier_ratio, spread, log10_nfa,
    support_checked, unsupported); ``warnings``."""

    supported: np.ndarray
    disagreement_px: np.ndarray
    checked: bool = False
    evidence: dict = field(default_factory=dict)
    warnings: tuple = ()

    def __post_init__(self) -> None:
        sup = np.asarray(self.supported, bool).ravel()
        dis = np.asarray(self.disagreement_px, np.float64).ravel()
        if sup.shape != dis.shape:
            raise ValueError("supported and disagreement_px must have one entry per inlier")
        sup.setflags(write=False)
        dis.setflags(write=False)
        object.__setattr__(self, "supported", sup)
        object.__setattr__(self, "disagreement_px", dis)
        object.__setattr__(self, "evidence", dict(self.evidence))
        object.__setattr__(self, "warnings", tuple(self.warnings))


def neighbour_disagreement(G: np.ndarray, g: np.ndarray, p0_px: np.ndarray, p1_px: np.ndarray, Z1_rel: np.ndarray,
                           k: int = SUPPORT_K) -> np.ndarray:
    """Per point (m,): how far (px) eq. 3 puts ``p0_i`` when its inverse depth is predicted from its ``k`` nearest
    neighbours (goal image) instead of its own triangulation.

    The inverse depth of a plane is affine in the image, so the prediction is a robust (Cauchy-weighted,
    3 passes) local affine fit 1/Z1 ~ a + b u + c v over the neighbours, ridge-regularised for collinear
    neighbourhoods.  A match slid along its epipolar line by s px disagrees by ~s px; a true match on a smooth
    surface by its noise."""
    from .neighbours import knn

    m = p0_px.shape[0]
    if m < 4:
        return np.zeros(m)
    kk = min(k, m - 1)
    _, nb = knn(p1_px, p1_px, kk, exclude_self=True)                 # (m, kk)
    rho = 1.0 / Z1_rel
    scale = 0.01                                                      # slopes per 100 px: conditioning
    X = np.concatenate([np.ones((m, kk, 1)), (p1_px[nb] - p1_px[:, None, :]) * scale], axis=2)   # (m, kk, 3)
    y = rho[nb]                                                       # (m, kk)
    w = np.ones((m, kk))
    ridge = np.diag([0.0, 1e-3, 1e-3]) * np.median(rho) ** 2
    for _ in range(3):
        A = np.einsum("mk,mki,mkj->mij", w, X, X) + ridge
        b = np.einsum("mk,mki,mk->mi", w, X, y)
        beta = np.linalg.solve(A + 1e-12 * np.eye(3), b[..., None])[..., 0]
        r = y - np.einsum("mki,mi->mk", X, beta)
        sig = 1.4826 * np.median(np.abs(r), axis=1, keepdims=True) + 1e-9 * np.median(rho)
        w = 1.0 / (1.0 + (r / (2.5 * sig)) ** 2)
    rot = np.c_[p1_px, np.ones(m)] @ G.T
    # candidates for i's inverse depth: the local fit, and each neighbour's own (mixed neighbourhoods at a
    # depth edge: the neighbours on i's surface confirm it); the disagreement is the best fit's error, or the
    # SUPPORT_MIN-th best single neighbour's
    cand = np.concatenate([beta[:, :1], y], axis=1)                   # (m, 1 + kk)
    q = rot[:, None, :] + cand[:, :, None] * g[None, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.nan_to_num(np.linalg.norm(q[..., :2] / q[..., 2:3] - p0_px[:, None, :], axis=2), nan=np.inf)
    single = np.sort(e[:, 1:], axis=1)[:, min(SUPPORT_MIN, kk) - 1]
    return np.minimum(e[:, 0], single)


def _nfa(model: str, n: int, k: int, thr: float, image_size) -> float:
    if model == "essential":
        return log10_nfa(n, k, SAMPLE_SIZE["essential"], alpha_epipolar(thr, image_size))
    # the calibration-free routes keep tracks that reproject within 2 x the threshold
    if model == "probe":    # the goal camera resected from the probe's affine points: a 2-D transfer per track
        return log10_nfa(n, k, SAMPLE_SIZE["resection"], alpha_transfer(2.0 * thr, image_size))
    if model == "infinity":  # G known from the far matches: the near ones fit F = [g]_x G (1-D error, g: 2 dof)
        return log10_nfa(n, k, SAMPLE_SIZE["translation"], alpha_epipolar(2.0 * thr, image_size))
    s = SAMPLE_SIZE["rotation"] if model == "rotation" else SAMPLE_SIZE["homography"]
    return log10_nfa(n, k, s, alpha_transfer(thr, image_size))


@dataclass(frozen=True)
class FoldSpread:
    """How much the motion depends on which inliers are used (:func:`fold_spread`): ``rotation_deg``, the largest
    angle between the model's R_0_from_1 and a fold's; ``translation_deg``, the largest angle between the model's
    translation direction K^-1 g (frame 0 = initial camera) and a fold's (None when g = 0 for the model or for
    every fold); ``failed``: how many of the ``FOLDS`` folds gave no model (their angles are not counted)."""

    rotation_deg: float
    translation_deg: float | None
    failed: int


def fold_spread(model, p0_px: np.ndarray, p1_px: np.ndarray, refit) -> FoldSpread | None:
    """Refit the model (``refit(p0, p1) -> TwoViewModel``) on each of ``FOLDS`` interleaved folds of its inliers
    (each fold leaves one in FOLDS out; at most ``FOLD_POINTS`` per fold) and compare the rotation and the
    translation direction with the model's.  ``p0_px``, ``p1_px`` (n, 2): the points the model's inliers index.
    None when the model has no R (a K-free route) or no rotation to check."""
    if refit is None or model.R_0_from_1 is None or model.model == "rotation" or model.depths != "observable":
        return None
    inl = model.inliers
    step = max(1, int(np.ceil(inl.size / (FOLD_POINTS * FOLDS / (FOLDS - 1)))))
    inl = inl[::step]
    t_ref = model.t_0_from_1
    t_ref = None if t_ref is None or not np.linalg.norm(t_ref) > 0 else t_ref / np.linalg.norm(t_ref)
    rot, trans, failed = 0.0, None, 0
    for f in range(FOLDS):
        sub = inl[np.arange(inl.size) % FOLDS != f]
        try:
            m = refit(p0_px[sub], p1_px[sub])
        except EstimationError:
            failed += 1
            continue
        if m.R_0_from_1 is None:
            return None
        R = model.R_0_from_1.T @ m.R_0_from_1
        rot = max(rot, rotation_angle_deg(R))
        t = m.t_0_from_1
        if t_ref is not None and t is not None and np.linalg.norm(t) > 0:
            c = float(np.clip(t_ref @ (t / np.linalg.norm(t)), -1.0, 1.0))
            trans = max(trans or 0.0, float(np.degrees(np.arccos(c))))
    return FoldSpread(rot, trans, failed)


def rotation_spread_deg(model, p0_px: np.ndarray, p1_px: np.ndarray, refit) -> float | None:
    """The rotation part of :func:`fold_spread` (deg; None where it does not apply, NaN when a fold gave no model)."""
    fs = fold_spread(model, p0_px, p1_px, refit)
    return None if fs is None else (float("nan") if fs.failed else fs.rotation_deg)


def verify(model, p0_px: np.ndarray, p1_px: np.ndarray, image_size: tuple[int, int], *, kind: str, exact: bool,
           ransac_px: float, matches_total: int | None = None, refit=None) -> Verification:
    """Stage 5: evidence for ``model`` (a TwoViewModel fitted to ``p0_px``, ``p1_px`` (n, 2), the matches of the
    chosen motion) and neighbour support of its inliers.  ``refit(p0, p1) -> TwoViewModel``: the same route on
    a subset (for the rotation's stability).  Raises EstimationError (exit 5) with the numbers when the
    evidence is too weak (natural features only)."""
    n = int(p0_px.shape[0]) if model.n_candidates is None else model.n_candidates
    k = model.n
    P0, P1 = p0_px[model.inliers], p1_px[model.inliers]
    thr = max(ransac_px, 3.0) if exact else ransac_px
    spread = spread_fraction(P0, image_size) if k >= 3 else 0.0
    nfa = _nfa(model.model, n, k, thr, image_size)
    ratio = k / max(n, 1)
    features = kind in ("sift", "orb")
    disagreement = np.zeros(k)
    checked = (model.model in SUPPORT_MODELS and model.depths == "observable" and features and not exact
               and k >= SUPPORT_MIN_POINTS)
    if checked:
        disagreement = neighbour_disagreement(model.G_0_from_1, model.g_0_from_1, P0, P1, model.Z1_rel)
    supported = disagreement <= max(SUPPORT_PX, 2.0 * thr)
    n_sup = int(supported.sum())
    fs = fold_spread(model, p0_px, p1_px, refit) if features and not exact else None
    spread_R = None if fs is None or fs.failed else fs.rotation_deg
    spread_t = None if fs is None or fs.failed else fs.translation_deg
    evidence = {"candidates": n, "inliers": k, "inlier_ratio": round(ratio, 4), "spread": round(spread, 4),
                "log10_nfa": round(float(nfa), 1) if np.isfinite(nfa) else None,
                "support_checked": bool(checked), "unsupported": int(k - n_sup)}
    if fs is not None:
        evidence["rotation_spread_deg"] = None if spread_R is None else round(spread_R, 2)
        if fs.translation_deg is not None and not fs.failed:
            evidence["translation_spread_deg"] = round(fs.translation_deg, 2)
        evidence["folds_without_model"] = int(fs.failed)
    if matches_total is not None:
        evidence["matches"] = int(matches_total)
    warnings: list[str] = []
    if features:
        numbers = (f"{k} inliers of {n} matches ({100 * ratio:.0f} %)"
                   + (f", {n_sup} confirmed by their neighbours" if checked else "")
                   + f", spread {100 * spread:.2f} % of the image, log10 NFA {nfa:.1f}"
                   + ("" if fs is None else f", {fs.failed} of {FOLDS} folds of the inliers give no model" if fs.failed
                      else f", rotation varies by {spread_R:.1f} deg across {FOLDS} folds of the inliers"))
        why = []
        if n_sup < MIN_INLIERS:
            why.append(f"fewer than {MIN_INLIERS} {'confirmed ' if checked else ''}inliers")
        if ratio < MIN_INLIER_RATIO:
            why.append(f"inlier ratio below {100 * MIN_INLIER_RATIO:.0f} %")
        if checked and k - n_sup > MAX_UNSUPPORTED_FRACTION * k:
            why.append(f"more than {100 * MAX_UNSUPPORTED_FRACTION:.0f} % of the inliers contradict their neighbours' depths")
        if spread < MIN_SPREAD:
            why.append(f"spread below {100 * MIN_SPREAD:.1f} %")
        if not nfa <= MAX_LOG10_NFA:
            why.append(f"no better than chance (log10 NFA > {MAX_LOG10_NFA:g})")
        if fs is not None and fs.failed:
            why.append(f"the rotation is not determined by the matches ({fs.failed} of {FOLDS} folds of the inliers give no model)")
        if spread_R is not None and not spread_R <= MAX_ROTATION_SPREAD_DEG:
            why.append(f"the rotation is not determined by the matches (varies by more than {MAX_ROTATION_SPREAD_DEG:g} deg)")
        if why:
            raise EstimationError(
                f"the images do not show one rigid motion clearly enough to plan: {numbers}: {', '.join(why)}",
                hint="check that both images show the same scene; try a --roi on the object, a target (--features "
                     "chessboard:COLSxROWS | aruco:DICT | apriltag:FAMILY), or --matches FILE")
    if spread_t is not None and spread_t > TRANSLATION_SPREAD_WARN_DEG:
        eff = float(np.max(translation_effect_px(model.G_0_from_1, model.g_0_from_1, P1, model.Z1_rel)))
        warnings.append(f"the translation direction varies by {spread_t:.1f} deg across {FOLDS} folds of the {k} inliers "
                        f"(it moves the points by at most {eff:.0f} px beyond the rotation, so the image paths depend "
                        "on it little; the camera path does): a longer camera move, a target or more texture would do better")
    if spread_R is not None and ROTATION_SPREAD_WARN_DEG < spread_R <= MAX_ROTATION_SPREAD_DEG:
        warnings.append(f"the rotation varies by {spread_R:.1f} deg across {FOLDS} folds of the {k} inliers: expect "
                        f"errors of that order (a target or more texture would do better)")
    if checked and k - n_sup >= max(3, UNSUPPORTED_WARN_FRACTION * k):
        warnings.append(f"{k - n_sup} of {k} inliers are not confirmed by their neighbours (their depth disagrees: "
                        f"false matches along the epipolar line?) and are not used")
    if n_sup < 3:
        raise EstimationError(f"only {n_sup} inliers are confirmed by their neighbours",
                              hint="give more matches, a --roi on the object, or a target")
    return Verification(supported, disagreement, bool(checked), evidence, warnings)
