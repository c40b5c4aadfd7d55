"""Rotation error of the estimation routes side by side, on the same exact tracks with pixel noise.

    python benchmarks/accuracy_routes.py [--write docs/accuracy-routes.md] [--trials 8]

Routes: the two-view code with the true K, with K off by 10/20/30 % (focal), with the focal
self-calibrated (pycolmap; a coarse guess 1.2 max(W, H) when it fails, as the pipeline does), the
translation probe (three views, no K) and the points at infinity (no K).  Scenes of
``ibvsplan.synthetic_images``: ``far_background`` (a poster with a small box before a backdrop 300 m
away) and ``poster_box`` (the poster with a 12 x 9 cm box 5 cm above it: mostly planar, where
self-calibration fails), 640x480, f = 704 px, "general" motion (25 deg, ~21 cm), probe (4, -2, 1) cm,
300 tracks seen in the three views, the far ones (depth > 50 m) flagged for the infinity route.
Every route sees the same noisy points (Gaussian, per coordinate); RANSAC thresholds max(1.5, 3 sigma)
px for all.  Rotation error: angle between the true R and the rotation nearest to K_used^-1 G K_used
(K_used: the K the route assumed; the true K for the K-free routes); G error: |G - K R K^-1|_F /
|K R K^-1|_F.  Medians over the trials of the estimates a route returned; "refused k/N": trials
where it raised EstimationError (a refusal with its reason, the safe outcome when the evidence is weak).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ibvsplan.errors import EstimationError
from ibvsplan.estimation import probe as probe_mod
from ibvsplan.estimation.calibration import COARSE_FOCAL_FACTOR, self_calibrate_focal
from ibvsplan.estimation.infinity import estimate_infinity
from ibvsplan.estimation.probe import estimate_probe, probe_translation_test
from ibvsplan.estimation.twoview import estimate_two_view
from ibvsplan.synthetic_images import render_probe_triplet, sample_tracks

# the error measures of the route tests (tests/_routes.py): one definition for the tests and these numbers
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _routes import G_rel_err, rot_err_deg as rot_err  # noqa: E402

FAR_M = 50.0
PROBE_T = np.array([0.04, -0.02, 0.01])
#: axes of the probe rotations: in the image plane (the hardest to see), oblique, and the optical axis
AXES = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (1.0, -1.0, 0.5), (0.3, 1.0, 0.2), (0.0, 0.0, 1.0))


def g_err(G, K, R):
    """G_rel_err after scaling G to det 1 (a route's G may carry any scale)."""
    return G_rel_err(G / np.cbrt(np.linalg.det(G)), K, R)


def Kf(K, scale):
    K2 = K.copy()
    K2[0, 0] *= scale
    K2[1, 1] *= scale
    return K2


def noisy(tracks, noise, seed):
    rng = np.random.default_rng(seed)
    return [p + noise * rng.normal(size=p.shape) for p in tracks]


def refusal_reason(ex: EstimationError) -> str:
    w = ex.what
    for key, name in (("not a pure translation", "rotation"), ("coplanar", "coplanar"), ("G is not determined", "uncertain")):
        if key in w:
            return name
    return "other"


def probe_once(t, tracks, noise, seed):
    """The probe route on one noisy draw: (estimate or None, refusal reason or None, checks)."""
    p0, p2, p1 = noisy(tracks, noise, seed)
    thr = max(1.5, 3 * noise)
    K, R = t.K, t.R_0_from_1
    try:
        r = estimate_probe(p0, p2, p1, ransac_px=thr)
        return (rot_err(r.G_0_from_1, K, R), g_err(r.G_0_from_1, K, R), r.checks["G_rel_std"]), None
    except EstimationError as ex:
        return None, refusal_reason(ex)


def probe_unchecked(t, tracks, noise, seed):
    """The probe route with every refusal rule off: (rot err, G err, rule verdicts) -- what the rules prevent."""
    p0, p2, p1 = noisy(tracks, noise, seed)
    thr = max(1.5, 3 * noise)
    try:
        r = estimate_probe(p0, p2, p1, ransac_px=thr, check_translation=False, check_uncertainty=False)
    except EstimationError as ex:
        return None, refusal_reason(ex)
    c = r.checks
    if not c["probe_is_translation"]:
        why = "rotation"
    elif c["off_plane_tracks"] < probe_mod.MIN_OFF_PLANE:
        why = "coplanar"
    elif not c["G_rel_std"] <= probe_mod.MAX_G_REL_STD:
        why = "uncertain"
    else:
        why = None
    return (rot_err(r.G_0_from_1, t.K, t.R_0_from_1), g_err(r.G_0_from_1, t.K, t.R_0_from_1)), why


def run_routes(t, tracks, noise, seed):
    p0, p2, p1 = noisy(tracks, noise, seed)
    thr = max(1.5, 3 * noise)
    K, R = t.K, t.R_0_from_1
    out = {}
    for name, scale in (("true K", 1.0), ("K +10 %", 1.1), ("K +20 %", 1.2), ("K -30 %", 0.7)):
        try:
            tv = estimate_two_view(p0, p1, Kf(K, scale), ransac_px=thr)
            out[name] = (rot_err(tv.G_0_from_1, Kf(K, scale), R), g_err(tv.G_0_from_1, K, R))
        except EstimationError:
            out[name] = None
    est = self_calibrate_focal(p0, p1, t.image_size, max_error_px=thr)
    f = est.f_px if est.f_px is not None else COARSE_FOCAL_FACTOR * max(t.image_size)
    Ks = K.copy()
    Ks[0, 0] = Ks[1, 1] = f
    Ks[0, 2], Ks[1, 2] = (t.image_size[0] - 1) / 2, (t.image_size[1] - 1) / 2
    try:
        tv = estimate_two_view(p0, p1, Ks, K_trusted=est.f_px is not None, ransac_px=thr)
        out["self-calibration"] = (rot_err(tv.G_0_from_1, Ks, R), g_err(tv.G_0_from_1, K, R), est.f_px is None)
    except EstimationError:
        out["self-calibration"] = None
    out["probe"], out["probe refusal"] = probe_once(t, tracks, noise, seed)
    far = t.true_depth0(tracks[0]) > FAR_M
    try:
        r = estimate_infinity(p0, p1, far, ransac_px=thr)
        out["infinity"] = (rot_err(r.G_0_from_1, K, R), g_err(r.G_0_from_1, K, R))
    except EstimationError:
        out["infinity"] = None
    return out


def cell(vals):
    ok = [v for v in vals if v is not None]
    refused = len(vals) - len(ok)
    if not ok:
        return f"refused {refused}/{len(vals)}"
    s = f"{np.median([v[0] for v in ok]):.2f} ({100 * np.median([v[1] for v in ok]):.1f} %)"
    coarse = sum(1 for v in ok if len(v) > 2 and v[2] is True)
    if coarse:
        s += f" [coarse guess in {coarse}]"
    if refused:
        s += f", refused {refused}/{len(vals)}"
    return s


def reasons(why):
    counts = {k: why.count(k) for k in ("rotation", "coplanar", "uncertain", "other") if why.count(k)}
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "-"


def triplet_tracks(scene, probe=tuple(PROBE_T), rot=0.0, axis=(0.0, 1.0, 0.0), n=300):
    t = render_probe_triplet(scene, "general", probe_translation=probe, probe_rotation_deg=rot, probe_axis=axis, images=False)
    _, tracks = sample_tracks(t, n, seed=1)
    return t, tracks


def probe_of_length(cm):
    return tuple(PROBE_T / np.linalg.norm(PROBE_T) * cm / 100.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", help="write the markdown to this file")
    ap.add_argument("--trials", type=int, default=8)
    a = ap.parse_args(argv)
    N = a.trials
    t_start = time.perf_counter()
    lines = ["# Accuracy of the estimation routes (calibration-free G)", "",
             f"`python benchmarks/accuracy_routes.py --trials {N} --write docs/accuracy-routes.md`", "",
             __doc__.split("\n\n", 2)[2].strip(), ""]

    def emit(line=""):
        lines.append(line)
        print(line, file=sys.stderr, flush=True)

    P = probe_mod
    emit("## The probe route's refusal rules (`ibvsplan.estimation.probe`)")
    emit()
    emit("A robot must never get a confident wrong G: when the evidence is weak the route refuses (exit 5) with "
         "the reason and a hint (`--camera`, relief, a pure translation).  In order:")
    emit()
    emit(f"1. fewer than {P.MIN_TRACKS} tracks in the three views; a probe flow below {P.MIN_PROBE_FLOW_PX:g} px (median).")
    emit(f"2. **the probe was not a pure translation** (`probe_translation_test`): the likelihood-ratio statistic of "
         f"the pure translation (F = [e]_x, 2 dof) against a general motion linearised around it (F = [e]_x + Delta, "
         f"Delta symmetric, 6 more dof) exceeds {P.PROBE_TEST_STAT:g} (chi-square with 6 dof for a true "
         f"translation: P = 5e-7; each track's term capped at {P.TRANSLATION_CAP_SIGMAS:g} sigma), *and* the excess "
         f"epipolar error exceeds {P.PROBE_EXCESS_RATIO:g} x the median probe flow; or more than "
         f"{100 * P.PROBE_MAX_OFF_TRANSLATION:.0f} % of the tracks of one rigid motion lie far from every pure "
         "translation.  The linearised alternative is what makes it trustworthy on planes: there a general F fitted "
         "on its own is not unique (F = [e']_x H fits for every e'), over-fits the noise far beyond 6 parameters "
         "and passes through mismatches (phase 1 called a true translation of the planar scene a rotation: 4.79 px "
         "vs 0.13 px).")
    emit(f"3. **coplanar within noise**: fewer than {P.MIN_OFF_PLANE} tracks show parallax against the INITIAL-PROBE "
         f"homography above max({P.OFF_PLANE_MIN_PX:g} px, {P.OFF_PLANE_SIGMAS:g} sigma): G is undetermined "
         "(P1 + v pi^T fits as well: 3 dof).")
    emit(f"4. **G is not determined**: its relative standard deviation exceeds {100 * P.MAX_G_REL_STD:.0f} % (warning "
         f"above {100 * P.WARN_G_REL_STD:.0f} %).  It is the larger of the first-order estimate (scaled central "
         "differences of the reduced bundle Jacobian; the unscaled inverse of phase 1, condition ~1e16, was 2-3 x "
         "optimistic) and a jackknife (each track left out in turn), which covers what one noise sigma cannot: "
         "the few tracks off the plane are often the worst ones (SIFT on a small box's edges: 5 x the plane's noise).")
    emit(f"5. a warning, no refusal: **the probe check is weak** when the smallest excess it can see, sigma sqrt("
         f"{P.PROBE_TEST_STAT:g} / n), exceeds {P.PROBE_WEAK_RATIO:g} x the probe flow: a rotation it cannot see "
         "could still bias G by several % (last tables).")
    emit()

    # ------------------------------------------------------------------ 1. routes side by side
    routes = ["true K", "K +10 %", "K +20 %", "K -30 %", "self-calibration", "probe", "infinity"]
    for scene in ("far_background", "poster_box"):
        t, tracks = triplet_tracks(scene)
        emit(f"## Scene `{scene}`: rotation error deg (G error %), median of {N} trials")
        emit()
        emit("| noise px | " + " | ".join(routes) + " | probe refusals |")
        emit("|---|" + "---|" * (len(routes) + 1))
        for noise in (0.5, 1.0, 2.0):
            res = [run_routes(t, tracks, noise, s) for s in range(N)]
            emit(f"| {noise:g} | " + " | ".join(cell([r[k] for r in res]) for k in routes)
                 + f" | {reasons([r['probe refusal'] for r in res if r['probe refusal']])} |")
        emit()
    emit("Probe refusals: `rotation` the probe check, `coplanar` fewer than "
         f"{probe_mod.MIN_OFF_PLANE} tracks off the dominant plane, `uncertain` G's relative standard deviation "
         f"(the larger of first order and jackknife) above {100 * probe_mod.MAX_G_REL_STD:.0f} %.")
    emit()

    # ------------------------------------------------------------------ 2. what the probe's refusals prevent
    emit("## The probe route: what its refusal rules prevent")
    emit()
    emit("The probe route with every refusal rule off (`check_translation=False, check_uncertainty=False`) on the "
         "trials of the first table: the error of the estimates a rule would have refused, and of those no rule "
         "refuses.  A robot must never get a confident wrong G: the last column is the worst accepted one.")
    emit()
    emit("| scene | noise px | refused by a rule: median (max) rotation error deg, G error % | accepted: median (max) rotation error deg, G error % |")
    emit("|---|---|---|---|")
    for scene in ("far_background", "poster_box"):
        t, tracks = triplet_tracks(scene)
        for noise in (0.5, 1.0, 2.0):
            out = [probe_unchecked(t, tracks, noise, s) for s in range(N)]
            ref = [v for v, why in out if v is not None and why]
            acc = [v for v, why in out if v is not None and not why]

            def mm(vs):
                if not vs:
                    return "-"
                r, g = np.array([v[0] for v in vs]), 100 * np.array([v[1] for v in vs])
                return f"{len(vs)}/{N}: {np.median(r):.2f} ({r.max():.2f}) deg, {np.median(g):.1f} ({g.max():.1f}) %"
            emit(f"| {scene} | {noise:g} | {mm(ref)} | {mm(acc)} |")
    emit()

    # ------------------------------------------------------------------ 3. a rotated probe
    emit("## The probe when it is not a pure translation (scene `far_background`, 4.6 cm probe)")
    emit()
    emit(f"Each trial rotates the probe about one of {len(AXES)} axes (in the image plane, oblique, the optical axis) "
         "by the angle of the row.  Damage: the estimate with every refusal rule off; then how many trials the probe "
         "check refused, and how many any rule refused.")
    emit()
    emit("| probe rotation | noise px | rotation error deg (G error %), rules off | refused by the probe check | refused by any rule |")
    emit("|---|---|---|---|---|")
    for rot in (0.5, 1.0, 2.0):
        for noise in (0.5, 1.0, 2.0):
            dmg, check, anyrule = [], 0, 0
            for s in range(N):
                t, tracks = triplet_tracks("far_background", rot=rot, axis=AXES[s % len(AXES)])
                v, why = probe_unchecked(t, tracks, noise, s)
                dmg.append(v)
                check += why == "rotation"
                anyrule += why is not None
            emit(f"| {rot:g} deg | {noise:g} | {cell(dmg)} | {check}/{N} | {anyrule}/{N} |")
    emit()

    # ------------------------------------------------------------------ 4. a short probe
    emit("## A short probe (scene `far_background`, no rotation)")
    emit()
    emit("| probe length | noise px | rotation error deg (G error %) | refusals |")
    emit("|---|---|---|---|")
    for cm in (0.5, 1.0, 2.0, 4.6, 10.0):
        t, tracks = triplet_tracks("far_background", probe=probe_of_length(cm))
        for noise in (0.25, 0.5, 1.0):
            out = [probe_once(t, tracks, noise, s) for s in range(N)]
            emit(f"| {cm:g} cm | {noise:g} | {cell([v for v, _ in out])} | {reasons([w for _, w in out if w])} |")
    emit()

    # ------------------------------------------------------------------ 5. what the probe check can see
    emit("## What the probe check can see, and what it costs when it cannot (scene `poster_box`, 300 tracks)")
    emit()
    emit(f"Smallest probe rotation (deg) the check flags in every trial ({len(AXES)} axes x 2 noise draws), by noise "
         "and probe length; `>5` when even 5 deg is missed once.  The statistic sees a rotation through the excess "
         "epipolar error it leaves, about kappa f omega (f = 704 px; kappa ~ 0.02-0.03 for axes in the image plane, "
         "~0.15 about the optical axis), whatever the probe length; it flags it when n (excess / sigma)^2 > "
         f"{probe_mod.PROBE_TEST_STAT:g} and the excess exceeds {probe_mod.PROBE_EXCESS_RATIO:g} x the median probe "
         "flow.  So the limit is about sigma sqrt(40 / n) / (0.02 f) rad, and it does not shrink with a longer probe.")
    emit()
    lengths = (1.0, 2.0, 4.6, 10.0)
    grid = (0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0)
    emit("| noise px | " + " | ".join(f"{cm:g} cm" for cm in lengths) + " |")
    emit("|---|" + "---|" * len(lengths))
    for noise in (0.1, 0.3, 0.5, 1.0, 2.0):
        row = []
        for cm in lengths:
            found = ">5"
            for rot in grid:
                ok = True
                for ax in AXES:
                    t, (p0, p2, _) = triplet_tracks("poster_box", probe=probe_of_length(cm), rot=rot, axis=ax)
                    for s in range(2):
                        q0, q2 = noisy([p0, p2], noise, 10 + s)
                        if probe_translation_test(q0, q2, ransac_px=max(1.5, 3 * noise)).is_translation:
                            ok = False
                            break
                    if not ok:
                        break
                if ok:
                    found = f"{rot:g}"
                    break
            row.append(found)
        emit(f"| {noise:g} | " + " | ".join(row) + " |")
    emit()
    emit("The cost of a rotation that passes: rotation error of G (deg) and G error (%) per degree of probe rotation, "
         f"the check off (0.25 deg, 0.05 px noise, median and max over the {len(AXES)} axes).  It grows as the probe "
         "gets shorter: the rotation's flow is read as depth, and depth comes from the probe.")
    emit()
    emit("| probe length | G rotation error per deg of probe rotation | G error % per deg |")
    emit("|---|---|---|")
    for cm in lengths:
        r_, g_ = [], []
        for ax in AXES:
            t, tracks = triplet_tracks("poster_box", probe=probe_of_length(cm), rot=0.25, axis=ax)
            v, _ = probe_unchecked(t, tracks, 0.05, 3)
            if v is not None:
                r_.append(v[0] / 0.25)
                g_.append(100 * v[1] / 0.25)
        emit(f"| {cm:g} cm | {np.median(r_):.1f} ({max(r_):.1f}) | {np.median(g_):.0f} ({max(g_):.0f}) |" if r_ else
             f"| {cm:g} cm | - | - |")
    emit()
    emit("## Reading")
    emit()
    emit("- Routes: a focal 10-30 % off costs 1-7 deg of rotation; self-calibration fails on `poster_box` (mostly "
         "planar).  The infinity route needs far points (none in `poster_box`: refused).  The probe needs relief "
         "*and* low noise: on `poster_box` (a 12 x 9 cm box 5 cm above the poster) G's uncertainty exceeds the "
         "limit from 0.5 px on, and the second table shows what the refusals prevent (G errors of 5-50 %).")
    emit("- No confident wrong G: the accepted probe estimates stay within about 2 standard deviations of the "
         "truth (their warnings say when that is above 1 %).")
    emit("- A rotated probe: 0.5-2 deg rotations are refused in nearly every trial (they would cost 1-5 deg of G "
         "rotation).  What the check can see does not improve with a longer probe (the excess it sees is the "
         "rotation's, the same for any probe length), but the harm of a rotation that passes falls as 1 / length: "
         "make the probe as long as the view allows (a few cm at 0.5 m), and a robot translation rather than a "
         "hand-held one.  With SIFT on rendered views (noise ~0.03 px, 300-1800 tracks) 0.5 deg is always caught "
         "(tests/test_probe.py).")
    emit("- A short probe: below ~1 cm at 0.55 m the probe parallax of the off-plane tracks drowns in the noise and "
         "the route refuses (coplanar within noise); from 2 cm it works to 1 px noise.")
    emit()
    emit(f"Benchmark time: {time.perf_counter() - t_start:.0f} s (shared 2-core machine).")
    text = "\n".join(lines) + "\n"
    if a.write:
        Path(a.write).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
