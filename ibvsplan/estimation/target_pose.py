"""Two-view route ``target``: the motion from a target's known geometry, PnP on each view (needs K).

A homography between two views of a board leaves the board's metric shape unused, and on real boards its
decomposition is 1-4 deg off (ViSP 2022 set: 1.9 deg median against the robot, 0.6 deg by PnP).  A target knows
its shape up to scale (``Correspondences.target_xyz``: a chessboard's grid, a ChArUco board, each marker's
square), so each view has its pose, and (paper eq. 2, frame 0 = initial camera)::

    X_c0 = R0 X + t0,  X_c1 = R1 X + t1   =>   x0 = R_0_from_1 x1 + t_0_from_1,  R_0_from_1 = R0 R1^T,
                                                t_0_from_1 = t0 - R_0_from_1 t1.

* **One rigid piece** (a board, one marker): ``cv2.solvePnPGeneric`` (IPPE: the two poses a plane admits, with
  their reprojection errors), refined by Levenberg-Marquardt (``solvePnPRefineLM``).  A plane seen small and
  nearly face-on fits two poses (a flip about the plane); when the second pose of a view reprojects within
  ``AMBIGUOUS_PX`` (or ``AMBIGUOUS_RATIO`` x the first) and the two give rotations more than
  ``AMBIGUOUS_DEG`` apart, the motion is ambiguous: refused (EstimationError) with both rotations.
* **Several markers** (a marker sheet, or markers on one rigid object: their placement is unknown): every marker's
  candidate motions vote; the rotation agreed by the most markers within ``AGREE_DEG`` wins, markers that agree
  with none of their candidates are left out (a warning names them), and one bundle adjustment
  (``scipy.optimize.least_squares``) refines the motion with every kept marker's pose in view 1 and size (the
  first marker's side fixes the scale).

Depths are the pieces' depths in each view (positive in front), scaled so that the median initial depth is 1;
the residual of a corner is the larger of its reprojection errors in the two views.

The route registers itself (``@register_route("target")``, :mod:`ibvsplan.estimation.registry`; loaded by
``routes.load``); ``pipeline.resolve_route`` selects it for a target's corners with a given K, and the pipeline
passes the chosen corners' ``target_xyz`` and ``target_group`` as the route's keywords.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import EstimationError
from .geometry import rotation_angle_deg
from .registry import RANSAC_PX, TwoViewModel, register_route

__all__ = ["TargetMotion", "target_motion", "AMBIGUOUS_CHI2", "AMBIGUOUS_DEG", "AGREE_DEG", "SIGMA_FLOOR_PX",
           "ROTATION_STD_WARN_DEG", "ROTATION_STD_MAX_DEG"]

#: corner noise assumed at least (px): a 4-corner marker's own residual says little
SIGMA_FLOOR_PX = 0.25
#: another planar pose (IPPE's flip) is a real alternative when its extra squared reprojection error is within this
#: many noise variances, and it changes the motion's rotation by more than AMBIGUOUS_DEG
AMBIGUOUS_CHI2 = 9.0
AMBIGUOUS_DEG = 1.5
#: markers whose motions agree within this angle (deg), or 3 sigma of their own rotation, move together; after the
#: bundle adjustment a marker whose rms is over this factor x the median (and 1 px) is left out
AGREE_DEG = 3.0
PIECE_RMS_FACTOR = 3.0
#: the rotation's uncertainty (1 sigma, deg, largest axis) from the corners' noise: a warning above the first, a
#: refusal above the second (ViSP eye-to-hand, one 4.8 cm tag: 0.4-3.4 deg; the 9x6 boards: 0.1-0.6 deg)
ROTATION_STD_WARN_DEG = 0.5
ROTATION_STD_MAX_DEG = 1.0


@dataclass(frozen=True)
class TargetMotion:
    """Result of :func:`target_motion`: ``R_0_from_1`` (3, 3), ``t_0_from_1`` (3,) (scaled: median Z0 = 1),
    ``Z0``, ``Z1`` (n,) depths of every corner (NaN for corners of pieces left out), ``residual_px`` (n,) (inf there),
    ``kept`` (n,) bool (the corner's piece was used), ``warnings``, ``checks`` (pieces used and agreeing, the
    rotation's uncertainty ``rotation_std_deg``, ``reprojection_rms_px``)."""

    R_0_from_1: np.ndarray
    t_0_from_1: np.ndarray
    Z0: np.ndarray
    Z1: np.ndarray
    residual_px: np.ndarray
    kept: np.ndarray
    warnings: tuple = ()
    checks: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        from ..types import as_array

        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen)
        set_("R_0_from_1", as_array(self.R_0_from_1, (3, 3), "R"))
        set_("t_0_from_1", as_array(self.t_0_from_1, (3,), "t"))
        kept = np.asarray(self.kept, bool).ravel()
        for name in ("Z0", "Z1", "residual_px"):
            a = np.asarray(getattr(self, name), np.float64).ravel()
            if a.shape != kept.shape or not np.all(np.isfinite(a[kept])):
                raise ValueError(f"TargetMotion.{name} needs one finite value per kept corner")
            set_(name, a)
        set_("kept", kept)
        set_("warnings", tuple(self.warnings))
        set_("checks", dict(self.checks))


def _rvec(R):
    import cv2

    return cv2.Rodrigues(np.asarray(R, np.float64))[0].ravel()


def _rmat(r):
    import cv2

    return cv2.Rodrigues(np.asarray(r, np.float64).reshape(3, 1))[0]


def _project(K, X):
    q = X @ K.T
    return q[:, :2] / q[:, 2:3]


def _poses(obj: np.ndarray, img: np.ndarray, K: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Candidate poses (R, t, reprojection rms px) of a planar piece (k, 3 with z = 0) seen at ideal pixels
    ``img`` (k, 2), best first (IPPE's two, each refined by Levenberg-Marquardt)."""
    import cv2

    o = np.ascontiguousarray(obj, np.float64).reshape(-1, 1, 3)
    i = np.ascontiguousarray(img, np.float64).reshape(-1, 1, 2)
    flags = cv2.SOLVEPNP_IPPE_SQUARE if obj.shape[0] == 4 and np.allclose(obj, _square()) else cv2.SOLVEPNP_IPPE
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(o, i, K, None, flags=flags)
    except cv2.error:
        return []
    out = []
    for rv, tv in zip(rvecs[:n], tvecs[:n]):
        rv, tv = cv2.solvePnPRefineLM(o, i, K, None, rv.copy(), tv.copy())
        R, t = _rmat(rv), np.asarray(tv, np.float64).ravel()
        X = obj @ R.T + t
        if not np.all(X[:, 2] > 0):
            continue
        rms = float(np.sqrt(np.mean(np.sum((_project(K, X) - img) ** 2, axis=1))))
        out.append((R, t, rms))
    return sorted(out, key=lambda s: s[2])


def _square() -> np.ndarray:
    from .targets import MARKER_XYZ

    return MARKER_XYZ


def _motions(obj, p0, p1, K) -> list[tuple[np.ndarray, np.ndarray, float, tuple]]:
    """Candidate motions (R_0_from_1, t_0_from_1, cost = rms0^2 + rms1^2, (pose0, pose1)) of one piece."""
    out = []
    for R0, t0, e0 in _poses(obj, p0, K):
        for R1, t1, e1 in _poses(obj, p1, K):
            R = R0 @ R1.T
            out.append((R, t0 - R @ t1, e0 ** 2 + e1 ** 2, ((R0, t0, e0), (R1, t1, e1))))
    return sorted(out, key=lambda m: m[2])


def _ambiguity(cands, n: int) -> tuple[float, float] | None:
    """(angle deg between the best motion and a real alternative, the alternative's rms px) or None.  An
    alternative is real when its extra squared error over the ``n`` corners of both views is within
    ``AMBIGUOUS_CHI2`` of the noise (sigma: the best fit's rms, at least ``SIGMA_FLOOR_PX``)."""
    best = cands[0]
    (_, _, e0), (_, _, e1) = best[3]
    sigma2 = max(SIGMA_FLOOR_PX, e0, e1) ** 2
    for R, _, _, ((_, _, f0), (_, _, f1)) in cands[1:]:
        extra = n * ((f0 ** 2 - e0 ** 2) + (f1 ** 2 - e1 ** 2)) / sigma2
        ang = rotation_angle_deg(best[0].T @ R)
        if extra <= AMBIGUOUS_CHI2 and ang > AMBIGUOUS_DEG:
            return ang, max(f0, f1)
    return None


def _rotation_cov(obj: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray, sigma: float) -> np.ndarray:
    """(3, 3) covariance (rad^2) of a piece's rotation (left perturbation exp(w) R) from its corners' reprojection
    with noise ``sigma`` px: sigma^2 (J^T J)^-1 over rotation and translation, the rotation block."""
    def proj(w, dt):
        X = obj @ (_rmat(w) @ R).T + t + dt
        return _project(K, X).ravel()

    J = np.zeros((2 * obj.shape[0], 6))
    z, e = np.zeros(3), 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = e
        J[:, k] = (proj(d, z) - proj(-d, z)) / (2 * e)
        J[:, 3 + k] = (proj(z, d) - proj(z, -d)) / (2 * e)
    return sigma ** 2 * np.linalg.pinv(J.T @ J)[:3, :3]


def _vote(per_piece: list[list], tol_deg: list[float]) -> list[int | None]:
    """Per piece, the index of its candidate motion on the rotation most pieces agree with (piece g agrees within
    ``tol_deg[g]``; among equals the lowest summed cost), or None for a piece that agrees with none."""
    best, best_key = None, None
    for cands in per_piece:
        for R, _, _, _ in cands:
            near = [[k for k, c in enumerate(cs) if rotation_angle_deg(R.T @ c[0]) <= tol] for cs, tol in zip(per_piece, tol_deg)]
            key = (sum(bool(n) for n in near), -sum(min(cs[k][2] for k in n) for cs, n in zip(per_piece, near) if n))
            if best_key is None or key > best_key:
                best, best_key = near, key
    return [min(n, key=lambda k: cs[k][2]) if n else None for cs, n in zip(per_piece, best)]


def _piece_std_deg(obj, cand, K) -> float:
    """Rotation uncertainty (1 sigma, deg) of one piece's motion ``cand`` (noise: its rms, at least the floor)."""
    R, _, _, ((R0, t0, e0), (R1, t1, e1)) = cand
    cov = _rotation_cov(obj, R0, t0, K, 1.0) + R @ _rotation_cov(obj, R1, t1, K, 1.0) @ R.T
    return float(np.degrees(np.sqrt(max(np.linalg.eigvalsh(cov)[-1], 0.0)))) * max(SIGMA_FLOOR_PX, e0, e1)


def _bundle(K, pieces, p0, p1, R, t, poses1):
    """Refine the motion (R, t) with every piece's pose in view 1 and size (the first's fixed) on the reprojection
    errors of both views.  Returns (R, t, [(R_g, t_g, s_g)], (3, 3) covariance of R's left perturbation for unit
    noise, residual sum of squares, degrees of freedom)."""
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix

    G = len(pieces)
    x0 = np.concatenate([np.zeros(3), t] + [np.r_[_rvec(Rg), tg] for Rg, tg in poses1] + [np.zeros(G - 1)])

    def unpack(x):
        ps = [(_rmat(x[6 + 6 * g:9 + 6 * g]), x[9 + 6 * g:12 + 6 * g], 1.0 if g == 0 else float(np.exp(x[5 + 6 * G + g])))
              for g in range(G)]
        return _rmat(x[:3]) @ R, x[3:6], ps

    def resid(x):
        Rm, tm, ps = unpack(x)
        r = []
        for (idx, obj), (Rg, tg, sg) in zip(pieces, ps):
            X1 = (sg * obj) @ Rg.T + tg
            r.append((_project(K, X1 @ Rm.T + tm) - p0[idx]).ravel())
            r.append((_project(K, X1) - p1[idx]).ravel())
        return np.concatenate(r)

    m = sum(4 * len(idx) for idx, _ in pieces)
    sp = lil_matrix((m, x0.size), dtype=int)
    row = 0
    for g, (idx, _) in enumerate(pieces):
        sp[row:row + 4 * len(idx), :6] = 1
        sp[row:row + 4 * len(idx), 6 + 6 * g:12 + 6 * g] = 1
        if g > 0:
            sp[row:row + 4 * len(idx), 5 + 6 * G + g] = 1
        row += 4 * len(idx)
    sol = least_squares(resid, x0, jac_sparsity=sp, method="trf", x_scale="jac", max_nfev=200)
    J = sol.jac.toarray() if hasattr(sol.jac, "toarray") else np.asarray(sol.jac)
    cov = np.linalg.pinv(J.T @ J)[:3, :3]
    Rm, tm, ps = unpack(sol.x)
    return Rm, tm, ps, cov, float(np.sum(sol.fun ** 2)), m - x0.size


def _single_piece(obj, cands, n: int, K) -> tuple:
    """The motion of one rigid piece: its best candidate, refused when ambiguous.  Returns (R, t, [(R1, t1, 1)],
    (3, 3) rotation covariance for unit noise, residual sum of squares, degrees of freedom)."""
    amb = _ambiguity(cands, n)
    if amb is not None:
        raise EstimationError(
            f"the target's pose is ambiguous: two poses of the {'marker' if n == 4 else 'board'} fit its corners (the "
            f"other within {amb[1]:.2f} px) and give rotations {amb[0]:.1f} deg apart (a small or face-on plane)",
            hint="tilt the target more, bring it closer, add markers, or use --features sift")
    R, t, _, ((R0, t0, e0), (R1, t1, e1)) = cands[0]
    cov = _rotation_cov(obj, R0, t0, K, 1.0) + R @ _rotation_cov(obj, R1, t1, K, 1.0) @ R.T
    return R, t, [(R1, t1, 1.0)], cov, n * (e0 ** 2 + e1 ** 2), 4 * n - 12


def _several_pieces(per, usable, groups, xyz, p0, p1, K):
    """Markers: vote on the rotation (each agreeing within max(AGREE_DEG, 3 sigma of its own rotation)), bundle-adjust
    the agreeing ones, drop those whose reprojection rms is then above ``PIECE_RMS_FACTOR`` x the median (and 1 px)
    and adjust again.  Returns (pieces used, R, t, poses, covariance, rss, dof, number of markers left out)."""
    tol = [max(AGREE_DEG, 3.0 * _piece_std_deg(xyz[groups[k]], per[k][0], K)) for k in usable]
    choice = _vote([per[k] for k in usable], tol)
    kept = [(k, per[k][c]) for k, c in zip(usable, choice) if c is not None]
    for attempt in range(2):
        pieces = [(groups[k], xyz[groups[k]]) for k, _ in kept]
        if len(kept) == 1:
            k, m = kept[0]
            R, t, poses, cov, rss, dof = _single_piece(xyz[groups[k]], [m] + [c for c in per[k] if c is not m], groups[k].size, K)
            break
        R, t, poses, cov, rss, dof = _bundle(K, pieces, p0, p1, kept[0][1][0], kept[0][1][1], [(m[3][1][0], m[3][1][1]) for _, m in kept])
        rms = np.array([_piece_rms(K, idx, obj, p0, p1, R, t, pose) for (idx, obj), pose in zip(pieces, poses)])
        bad = rms > max(1.0, PIECE_RMS_FACTOR * float(np.median(rms)))
        if attempt == 1 or not bad.any() or bad.all():
            break
        kept = [km for km, b in zip(kept, bad) if not b]
    return pieces, R, t, poses, cov, rss, dof, len(usable) - len(pieces)


def _piece_rms(K, idx, obj, p0, p1, R, t, pose) -> float:
    Rg, tg, sg = pose
    X1 = (sg * obj) @ Rg.T + tg
    e = np.concatenate([_project(K, X1 @ R.T + t) - p0[idx], _project(K, X1) - p1[idx]])
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))


def _groups(group: np.ndarray) -> list[np.ndarray]:
    """Indices of each rigid piece's corners, in the order of the piece ids."""
    return [np.flatnonzero(group == g) for g in np.unique(group)]


def target_motion(p0_px: np.ndarray, p1_px: np.ndarray, K: np.ndarray, target_xyz: np.ndarray,
                  target_group: np.ndarray) -> TargetMotion:
    """The motion between two views of a target of known geometry (module doc).  ``p0_px``, ``p1_px`` (n, 2)
    ideal pixels of its corners, ``target_xyz`` (n, 3) and ``target_group`` (n,) their geometry
    (``Correspondences``).  EstimationError when no piece gives a pose, the motion is ambiguous or the corners fix
    the rotation no better than ``ROTATION_STD_MAX_DEG``."""
    p0, p1 = np.asarray(p0_px, np.float64), np.asarray(p1_px, np.float64)
    xyz, grp = np.asarray(target_xyz, np.float64), np.asarray(target_group)
    groups = [g for g in _groups(grp) if g.size >= 4]
    per = [_motions(xyz[g], p0[g], p1[g], K) for g in groups]
    usable = [k for k, c in enumerate(per) if c]
    if not usable:
        raise EstimationError("the target's corners give no pose in both views", hint="check the camera file (K)")
    warnings: list[str] = []
    checks: dict = {"pieces": len(groups)}
    if len(usable) == 1:
        k = usable[0]
        pieces = [(groups[k], xyz[groups[k]])]
        R, t, poses, cov, rss, dof = _single_piece(xyz[groups[k]], per[k], groups[k].size, K)
    else:
        pieces, R, t, poses, cov, rss, dof, left = _several_pieces(per, usable, groups, xyz, p0, p1, K)
        if left:
            warnings.append(f"{left} of {len(usable)} markers move differently from the others and are not used")
        checks["pieces_agreeing"] = len(pieces)
    sigma = max(SIGMA_FLOOR_PX, float(np.sqrt(rss / max(dof, 1))))
    std = float(np.degrees(np.sqrt(max(np.linalg.eigvalsh(cov)[-1], 0.0)))) * sigma
    checks["rotation_std_deg"] = round(std, 3)
    if std > ROTATION_STD_MAX_DEG:
        raise EstimationError(
            f"the target fixes the rotation only to +-{std:.1f} deg (1 sigma, from {sum(g.size for g, _ in pieces)} corners "
            f"with {sigma:.2f} px noise): it is too small or too face-on in the images",
            hint="bring the target closer or tilt it, add markers, or use --features sift")
    if std > ROTATION_STD_WARN_DEG:
        warnings.append(f"the target fixes the rotation to +-{std:.1f} deg (1 sigma): a larger or more tilted target "
                        "would do better")
    n = p0.shape[0]
    Z0, Z1, res = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.inf)
    kept_mask = np.zeros(n, bool)
    for (idx, obj), (Rg, tg, sg) in zip(pieces, poses):
        X1 = (sg * obj) @ Rg.T + tg
        X0 = X1 @ R.T + t
        Z0[idx], Z1[idx], kept_mask[idx] = X0[:, 2], X1[:, 2], True
        res[idx] = np.maximum(np.linalg.norm(_project(K, X0) - p0[idx], axis=1), np.linalg.norm(_project(K, X1) - p1[idx], axis=1))
    scale = 1.0 / float(np.median(Z0[kept_mask]))
    checks["reprojection_rms_px"] = round(float(np.sqrt(np.mean(res[kept_mask] ** 2))), 4)
    return TargetMotion(R, t * scale, Z0 * scale, Z1 * scale, res, kept_mask, warnings, checks)


@register_route("target")
def _target_route(p0, p1, calibration, *, target_xyz=None, target_group=None, ransac_px: float = RANSAC_PX,
                  exact: bool = True, **_ignored) -> TwoViewModel:
    """Route ``target``: the motion from the target's geometry with the calibration stage's K (module doc).
    Inliers: corners of the pieces used whose residual is within 2 x the threshold (3 px for targets)."""
    if target_xyz is None or target_group is None:
        raise EstimationError("the target route needs the target's geometry", hint="use a target (--features auto)")
    K = calibration.camera.K
    m = target_motion(p0, p1, K, target_xyz, target_group)
    thr = max(ransac_px, 3.0)
    inl = np.flatnonzero(m.kept & (m.residual_px <= 2.0 * thr) & (m.Z0 > 0) & (m.Z1 > 0))
    if inl.size < 4:
        raise EstimationError(f"only {inl.size} target corners reproject within {2 * thr:.1f} px in both views",
                              hint="check the camera file (K, distortion) and that the target is flat")
    Ki = np.linalg.inv(K)
    R, t = m.R_0_from_1, m.t_0_from_1
    return TwoViewModel(route="target", model="target", G_0_from_1=K @ R @ Ki, g_0_from_1=K @ t, inliers=inl,
                        Z0_rel=m.Z0[inl], Z1_rel=m.Z1[inl], residual_px=m.residual_px[inl],
                        theta_deg=rotation_angle_deg(R), R_0_from_1=R, t_0_from_1=t, warnings=m.warnings, checks=m.checks)

