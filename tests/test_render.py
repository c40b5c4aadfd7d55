"""Pictures and animations: what the drawing promises (issues 5, 12), checked on the pixels.

No golden images: decodability, determinism, and properties that a broken drawing fails -- each point's
start disc and goal cross have that point's colour, the margin band is shaded and the reduced FOV is not,
ticks sit every 100 px, arrows point along the motion, the camera views put x right / z up (top) and
z right / -y up (side) at one scale, Fig. 8 markers of equal values stay visible, an animation reads back
with the right frame count and size, and its points move from p0 to p1.
"""

from __future__ import annotations

import importlib.util

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from ibvsplan.synthetic import paper_replica
from ibvsplan.viz import animate as an
from ibvsplan.viz import figures as fg


@pytest.fixture(scope="module")
def scene():
    return paper_replica()


@pytest.fixture(scope="module")
def plans(scene):
    from ibvsplan.core.planner import plan

    g = scene.geometry()
    return {a: plan(g, algorithm=a, samples=51, margin=scene.margins) for a in ("a", "b", "c", "cmin")}


def _decode(data: bytes) -> np.ndarray:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img


def _panel(p, **kw):
    panel = fg.ImagePanel(p.image_size, p_all=p.p_px, scale=kw.pop("scale", 1.0), legend_width=kw.pop("legend_width", 0),
                          **kw)
    img = panel.canvas()
    panel.draw_frame(img, fov_full=p.fov_full, fov=p.fov)
    panel.draw_paths(img, p.p_px, ids=list(p.ids))
    return panel, img


def _near(img, xy, colour, tol=12):
    x, y = int(round(xy[0])), int(round(xy[1]))
    return int(np.abs(img[y, x].astype(int) - np.array(colour)).max()) <= tol


def test_png_is_deterministic_and_decodes(plans, scene):
    p = plans["cmin"]
    a = fg.encode_png(fg.plan_figure(p, K=scene.K))
    b = fg.encode_png(fg.plan_figure(p, K=scene.K))
    assert a == b
    assert _decode(a).shape[2] == 3


def test_start_and_goal_markers_have_their_points_colour(plans):
    p = plans["cmin"]
    panel, img = _panel(p)
    starts, goals = panel.to_canvas(p.p_px[0]), panel.to_canvas(p.p_px[-1])
    colours = [fg.point_colour(i) for i in range(p.m)]
    assert len(set(colours)) == p.m  # 8 points, 8 different colours
    for i in range(p.m):
        assert _near(img, starts[i], colours[i]), i
        others = [j for j in range(p.m) if np.linalg.norm(starts[j] - goals[i]) < 8]
        if not others:  # a goal cross not under another point's start disc
            assert _near(img, goals[i], colours[i], tol=40), i


def test_margin_band_is_shaded_and_ticks_every_100_px(plans):
    p = plans["b"]  # b stays near the centre: the band is free of paths
    panel, img = _panel(p)
    band = panel.to_canvas(np.array([p.fov_full.u_min + 30, p.fov_full.v_min + 30]))
    inside = panel.to_canvas(np.array([p.fov.u_min + 15, p.fov.v_max - 15]))
    b, i = img[int(band[1]), int(band[0])].astype(int), img[int(inside[1]), int(inside[0])].astype(int)
    assert (i == 246).all()  # the blank image area
    assert b[2] > b[1] + 10 and b[0] > b[1]  # pink tint (BGR)
    ax = panel.axes
    y_tick = int(round(ax.y + ax.h + 3))
    for u in range(0, p.image_size[0], 100):
        x = int(round(panel.to_canvas(np.array([u, 0.0]))[0]))
        assert img[y_tick, x - 1:x + 2].min() < 120, u  # a dark tick mark below the plot
    between = int(round(panel.to_canvas(np.array([50.0, 0.0]))[0]))
    assert img[y_tick, between - 1:between + 2].min() > 200  # and none in between


def test_legend_is_outside_the_image(plans):
    p = plans["cmin"]
    img = fg.draw_image_paths(p.p_px, p.image_size, fov_full=p.fov_full, fov=p.fov, ids=list(p.ids))
    panel = fg.ImagePanel(p.image_size, p_all=p.p_px, scale=fg.auto_scale(p.image_size), legend_width=1)
    right_of_plot = img[:, int(panel.axes.x + panel.axes.w + 20):]
    assert (right_of_plot < 200).any(axis=2).sum() > 500  # legend drawn beside the plot, not over it
    assert img.shape[1] > panel.axes.x + panel.axes.w + 150


@pytest.mark.parametrize("direction", [1, -1])
def test_arrows_point_along_the_motion(direction):
    img = np.full((100, 300, 3), 255, np.uint8)
    xs = np.linspace(50, 250, 60)[::direction]
    fg._arrows_along(img, np.stack([xs, np.full_like(xs, 50.0)], axis=1), (0, 0, 0), every_px=1000, size=12)
    ys, xs_ = np.nonzero((img[:, :, 0] < 128) & (np.abs(np.arange(100) - 50)[:, None] >= 3))
    assert len(xs_) > 10
    # the wide back of the head is behind the tip: left of the middle for a rightward path
    assert (xs_.mean() - 150) * direction < 0


def test_id_labels_are_drawn_near_their_start(plans):
    p = plans["cmin"]
    panel = fg.ImagePanel(p.image_size, p_all=p.p_px)
    img = panel.canvas()
    panel.draw_frame(img, fov_full=p.fov_full, fov=p.fov)
    without = img.copy()
    panel.draw_paths(without, p.p_px, ids=list(p.ids), labels=False)
    with_ = img.copy()
    panel.draw_paths(with_, p.p_px, ids=list(p.ids))
    diff = np.abs(with_.astype(int) - without.astype(int)).max(axis=2) > 60
    ys, xs = np.nonzero(diff)
    starts = panel.to_canvas(p.p_px[0])
    d = np.min(np.hypot(xs[:, None] - starts[None, :, 0], ys[:, None] - starts[None, :, 1]), axis=1)
    assert len(xs) > 50 and np.percentile(d, 95) < 45  # label ink lies next to the start markers


def test_nice_ticks():
    for lo, hi in [(0, 0.001), (0, 0.19), (-23.0, 61.0), (0, 1), (0.0, 612.0)]:
        t, fmt = fg.nice_ticks(lo, hi, 5)
        step = t[1] - t[0]
        mant = step / 10 ** np.floor(np.log10(step))
        assert any(abs(mant - k) < 1e-9 for k in (1, 2, 2.5, 5)), (lo, hi, step)
        assert t[0] >= lo - 1e-12 and t[-1] <= hi + 1e-12 and 3 <= len(t) <= 11
        labels = [fmt.format(v) for v in t]
        assert len(set(labels)) == len(labels)  # enough decimals
    t, fmt = fg.nice_ticks(0, 0.001)
    assert [fmt.format(v) for v in t] == ["0.0000", "0.0002", "0.0004", "0.0006", "0.0008", "0.0010"]


def test_camera_views_orientation_and_equal_scale(plans, scene):
    C, R = fg.plan_camera_path(plans["cmin"], scene.K)
    cv = fg.CameraViews([fg.CameraPath("p", C, R)], size=(980, 420), K=scene.K, image_size=(640, 480))
    o, x, z, y = (np.array(v, float) for v in ([0, 0, 0], [0.1, 0, 0], [0, 0, 0.1], [0, 0.1, 0]))
    top = cv.project(0, np.stack([o, x, z]))
    side = cv.project(1, np.stack([o, z, y]))
    assert top[1, 0] > top[0, 0] and abs(top[1, 1] - top[0, 1]) < 1e-9  # x -> right
    assert top[2, 1] < top[0, 1] and abs(top[2, 0] - top[0, 0]) < 1e-9  # z -> up (forward)
    assert side[1, 0] > side[0, 0]  # z -> right
    assert side[2, 1] > side[0, 1]  # +y (down in the camera) is down on the page
    d = [np.linalg.norm(top[1] - top[0]), np.linalg.norm(top[2] - top[0]), np.linalg.norm(side[1] - side[0])]
    assert max(d) - min(d) < 1e-6  # one scale for every axis of both views


def test_plan_and_comparison_figures(plans, scene):
    one = fg.plan_figure(plans["c"], K=scene.K)
    no_k = fg.plan_figure(plans["c"])
    assert one.shape[0] > no_k.shape[0] + 300 and one.shape[1] >= no_k.shape[1]  # camera views below
    cmp_ = fg.comparison_figure(plans, K=scene.K, panel_width=300)
    assert cmp_.shape[1] > 2 * 300 and cmp_.shape[0] > 2 * 225  # a 2 x 2 grid + legend
    _decode(fg.encode_png(cmp_))


def test_fig8_equal_values_do_not_hide_each_other():
    tau = np.linspace(0, 1, 26)
    same = (np.full(26, 0.5), np.full(26, 1.0))
    img = fg.draw_fig8([("a", tau, *same), ("cmin", tau, *same)], size=(700, 360))
    assert img.shape == (360, 700, 3)
    for name in ("a", "cmin"):
        c = np.array(fg.COLOURS[name])
        assert (np.abs(img.astype(int) - c).max(axis=2) < 10).sum() > 26 * 8, name  # both series show


def test_demo_pictures(tmp_path, plans, scene):
    files = fg.demo_pictures({"scene": scene, "plans": plans}, tmp_path)
    assert sorted(f.name for f in files) == sorted([f"plan_{a}.png" for a in plans] + ["comparison.png", "camera_paths.png"])
    for f in files:
        assert cv2.imread(str(f)) is not None


def test_camera_path_from_plan_matches_ground_truth(plans, scene):
    C, R = fg.plan_camera_path(plans["a"], scene.K)
    assert np.allclose(C[-1], scene.t_0_from_1, atol=1e-9)
    assert np.allclose(R[-1], scene.R_0_from_1, atol=1e-9)


# --- animation ---------------------------------------------------------------------------------------


def test_animation_frames_move_points_from_start_to_goal(plans, scene):
    p = plans["cmin"]
    frames = list(an.animation_frames(p, K=scene.K, fps=10, seconds=1.0, hold_s=0.5))
    assert len(frames) == 11 + 5
    assert len({f.shape for f in frames}) == 1 and frames[0].shape[0] % 2 == 0 and frames[0].shape[1] % 2 == 0
    panel = fg.ImagePanel(p.image_size, p_all=p.p_px, scale=fg.auto_scale(p.image_size), title="x", subtitle=" ")
    for img, at in ((frames[0], p.p_px[0]), (frames[-1], p.p_px[-1])):
        q = panel.to_canvas(at)
        for i in range(p.m):
            assert _near(img, q[i], fg.point_colour(i)), i
    assert not np.array_equal(frames[3], frames[7]) and np.array_equal(frames[-1], frames[-2])  # moves, then holds


def test_animation_timing_follows_the_duration(plans, scene):
    import dataclasses

    p = dataclasses.replace(plans["cmin"], t_s=np.linspace(0, 10.0, plans["cmin"].T) ** 1.0)
    f = an.animation_times(p, fps=5)  # real time: 10 s at 5 fps + 1 s hold
    assert len(f) == 51 + 5 and f[0] == 0 and f[-1] == p.T - 1


@pytest.mark.parametrize("suffix", [".mp4", ".avi", ".webp", ".gif"])
def test_animation_file_reads_back(tmp_path, plans, scene, suffix):
    if suffix not in an.animation_suffixes():
        pytest.skip(f"this OpenCV cannot write {suffix}")
    p = plans["cmin"]
    frames = list(an.animation_frames(p, K=scene.K, fps=10, seconds=0.8, hold_s=0.2))
    out = tmp_path / f"plan{suffix}"
    assert an.write_animation(out, frames, fps=10) == len(frames) == 11
    h, w = frames[0].shape[:2]
    if suffix in an.VIDEO_SUFFIXES:
        cap = cv2.VideoCapture(str(out))
        assert cap.isOpened()
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(frames)
        n = 0
        while True:
            ok, fr = cap.read()
            if not ok:
                break
            assert fr.shape[:2] == (h, w)
            n += 1
        cap.release()
        assert n == len(frames)
    else:
        ok, anim = cv2.imreadanimation(str(out))
        distinct = 1 + sum(not np.array_equal(a, b) for a, b in zip(frames, frames[1:]))
        assert ok and len(anim.frames) == distinct and anim.frames[0].shape[:2] == (h, w)
        assert sum(anim.durations) == pytest.approx(100 * len(frames), abs=len(frames))  # the hold is kept
    again = tmp_path / f"again{suffix}"
    an.write_animation(again, frames, fps=10)
    assert again.read_bytes() == out.read_bytes()  # same input -> same bytes
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted([out.name, again.name])  # no temp files left


# --- CLI -------------------------------------------------------------------------------------------


def _cli(args):
    from ibvsplan.cli.main import cli

    return CliRunner().invoke(cli, args, catch_exceptions=False)


@pytest.fixture()
def plan_files(tmp_path, plans):
    from ibvsplan.io.plan_file import write_plan

    y, c = tmp_path / "plan.yaml", tmp_path / "plan.csv"
    write_plan(plans["cmin"], y)
    write_plan(plans["cmin"], c)
    return y, c


def test_cli_render_yaml_default_output(plan_files):
    y, _ = plan_files
    r = _cli(["render", str(y)])
    assert r.exit_code == 0, r.stderr
    assert r.stderr.startswith(f"render[{y}]: cmin plan")
    png = y.with_suffix(".png")
    img = cv2.imread(str(png))
    assert img is not None and img.shape[1] > 900 and img.shape[0] > 480 + 380  # image panel + camera views


def test_cli_render_csv_with_size_or_image(plan_files, tmp_path):
    _, c = plan_files
    out = tmp_path / "csv.png"
    r = _cli(["render", str(c), "--size", "640x480", "-o", str(out)])
    assert r.exit_code == 0, r.stderr
    a = cv2.imread(str(out))
    assert a is not None and 640 <= a.shape[1] and a.shape[0] < 800  # no K/G in a CSV: image panel only
    goal = tmp_path / "goal.png"
    cv2.imwrite(str(goal), np.full((480, 640), 90, np.uint8))
    out2 = tmp_path / "csv_bg.png"
    r = _cli(["render", str(c), "--image", str(goal), "-o", str(out2)])
    assert r.exit_code == 0, r.stderr
    b = cv2.imread(str(out2))
    assert b.shape == a.shape and b.mean() < a.mean()


def test_cli_render_animate(plan_files, tmp_path):
    y, _ = plan_files
    out = tmp_path / "plan.mp4"
    r = _cli(["render", str(y), "--animate", str(out), "--fps", "10", "--seconds", "1"])
    assert r.exit_code == 0, r.stderr
    assert not y.with_suffix(".png").exists()  # --animate alone: only the animation
    cap = cv2.VideoCapture(str(out))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 11 + 10
    cap.release()
    assert f"render[{y}]: animation, 21 frames at 10 fps" in r.stderr
    r = _cli(["render", str(y), "-o", str(tmp_path / "still.png"), "--animate", str(tmp_path / "a.avi"),
              "--seconds", "0.5"])
    assert r.exit_code == 0 and (tmp_path / "still.png").exists() and (tmp_path / "a.avi").exists()


def test_cli_render_csv_without_size_uses_the_yaml_beside_it_or_the_extent(plan_files, plans, tmp_path):
    """No --size: the YAML plan written beside the CSV gives the image size and the margins; without
    one, the extent of the points and the default margin are used, each with a warning (issue 11)."""
    y, c = plan_files
    p = plans["cmin"]
    m = p.margins
    explicit = tmp_path / "explicit.png"
    r = _cli(["render", str(c), "--size", f"{p.image_size[0]}x{p.image_size[1]}",
              "--margin", f"{m.left:g},{m.right:g},{m.top:g},{m.bottom:g}", "-o", str(explicit)])
    assert r.exit_code == 0, r.stderr
    beside = tmp_path / "beside.png"
    r = _cli(["render", str(c), "-o", str(beside)])
    assert r.exit_code == 0 and "warning" not in r.stderr, r.stderr
    assert beside.read_bytes() == explicit.read_bytes()
    alone_dir = tmp_path / "alone"
    alone_dir.mkdir()
    alone = alone_dir / "plan.csv"
    alone.write_bytes(c.read_bytes())
    r = _cli(["render", str(alone)])
    assert r.exit_code == 0, r.stderr
    warns = [ln for ln in r.stderr.splitlines() if ln.startswith("warning: ")]
    assert any("extent of its points" in w for w in warns) and any("does not record its margins" in w for w in warns)
    img = cv2.imread(str(alone.with_suffix(".png")))
    assert img is not None


@pytest.mark.parametrize("case", ["missing", "bad_size", "bad_suffix", "output_is_input", "bad_animation",
                                  "animation_stdout", "animation_no_dir"])
def test_cli_render_bad_input(plan_files, tmp_path, case):
    y, c = plan_files
    out = tmp_path / "fig.png"
    args = {
        "missing": ["render", str(tmp_path / "nope.yaml"), "-o", str(out)],
        "output_is_input": ["render", str(c), "--image", str(out), "-o", str(out)],
        "bad_size": ["render", str(c), "--size", "640by480", "-o", str(out)],
        "bad_suffix": ["render", str(y), "-o", str(tmp_path / "fig.jpg")],
        "bad_animation": ["render", str(y), "-o", str(out), "--animate", str(tmp_path / "a.mov")],
        "animation_stdout": ["render", str(y), "-o", str(out), "--animate", "-"],
        "animation_no_dir": ["render", str(y), "-o", str(out), "--animate", str(tmp_path / "no" / "a.mp4")],
    }[case]
    if case == "output_is_input":
        cv2.imwrite(str(out), np.zeros((480, 640), np.uint8))
        before = out.read_bytes()
    r = _cli(args)
    # a malformed option value, or an output that is an input, is a usage error
    assert r.exit_code == (2 if case in ("bad_size", "output_is_input") else 3), r.stderr
    if case == "output_is_input":
        assert out.read_bytes() == before and "also an input" in r.stderr
        out.unlink()
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert r.stdout == ""
    assert not out.exists() and not c.with_suffix(".png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.csv", "plan.yaml"]  # nothing else written


# --- animation: what the still picture has, and the video codec (issue 20) ----------------------------


def _longest_run(row: np.ndarray) -> int:
    """Length of the longest run of True in a boolean row."""
    best = cur = 0
    for v in row:
        cur = cur + 1 if v else 0
        best = max(best, cur)
    return best


def _legend_x(anim) -> int:
    """Canvas x where the legend column starts (after the image panel, the camera views and the gaps)."""
    cam_w = anim.cam.W + 6 if anim.cam is not None else 0
    return anim.panel.width + 6 + cam_w


def test_animation_has_the_legend_scale_bars_and_the_goal_image(plans, scene):
    p = plans["cmin"]
    anim = an.Animation(p, K=scene.K, fps=5, seconds=0.4, hold_s=0.0)
    frame = anim.frame(0.0)
    assert frame.shape == anim.shape and len(anim) == 3
    legend = frame[:, _legend_x(anim):]
    assert legend.shape[1] > 150
    for i in range(p.m):  # the points' colour key
        assert (np.abs(legend.astype(int) - np.array(fg.point_colour(i))).max(axis=2) <= 2).any(), i
    # scale bars: a black run of 100 image px (the image panel's scale), and the camera views' bar
    black = (legend.max(axis=2) < 40)
    runs = {_longest_run(r) for r in black}
    assert any(abs(n - round(100 * anim.panel.scale)) <= 3 for n in runs), sorted(runs)[-5:]
    assert len([n for n in runs if n >= 20]) >= 2
    # the goal image, faded, under the paths
    goal = np.zeros((p.image_size[1], p.image_size[0]), np.uint8)
    dark = an.Animation(p, K=scene.K, fps=5, seconds=0.4, hold_s=0.0, background=goal).frame(0.0)
    a = anim.panel.to_canvas(np.array([p.fov.u_min + 5.0, p.fov.v_min + 5.0])).astype(int)
    assert int(dark[a[1], a[0]].mean()) < int(frame[a[1], a[0]].mean()) - 50
    no_k = an.Animation(p, fps=5, seconds=0.4)  # without K: no camera views, the legend all the same
    assert no_k.cam is None and no_k.shape[1] < anim.shape[1]
    assert (no_k.frame(0.0)[:, _legend_x(no_k):].max(axis=2) < 40).any()


def test_animation_goal_crosses_stay_above_the_discs(plans, scene):
    """At the end every point sits on its goal: the cross (white halo) is drawn over the disc, not under it."""
    p = plans["cmin"]
    anim = an.Animation(p, K=scene.K, fps=5, seconds=0.4, hold_s=0.0)
    last = anim.frame(float(p.T - 1))
    goals = anim.q[-1]
    for i in range(p.m):
        if min(np.linalg.norm(goals[j] - goals[i]) for j in range(p.m) if j != i) < 14:
            continue  # another point's marks overlap this one
        x, y = (int(round(v)) for v in goals[i])
        win = last[y - 3:y + 4, x - 3:x + 4].astype(int)
        assert (win.min(axis=2) >= 235).any(), f"point {i}: no cross over the disc"
        assert _near(last, goals[i], fg.point_colour(i)), i


def _video_codec_name(path) -> str:
    av = pytest.importorskip("av")
    with av.open(str(path)) as box:
        return box.streams.video[0].codec_context.name


def _decoded_frames(path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.grab():
        n += 1
    cap.release()
    return n


def test_cli_render_mp4_is_h264_with_the_video_extra(plan_files, tmp_path):
    pytest.importorskip("av")
    if not an.h264_available():
        pytest.skip("this PyAV's FFmpeg has no libx264")
    y, _ = plan_files
    out = tmp_path / "plan.mp4"
    r = _cli(["render", str(y), "--animate", str(out), "--fps", "10", "--seconds", "1"])
    assert r.exit_code == 0, r.stderr
    assert "21 frames at 10 fps (2.1 s), H.264," in r.stderr
    assert _video_codec_name(out) == "h264"
    assert _decoded_frames(out) == 21  # every frame decodes


def test_cli_render_mp4_without_pyav_is_mpeg4_and_says_so(plan_files, tmp_path, monkeypatch):
    monkeypatch.setattr(an, "h264_available", lambda: False)
    y, _ = plan_files
    out = tmp_path / "plan.mp4"
    r = _cli(["render", str(y), "--animate", str(out), "--fps", "10", "--seconds", "1"])
    assert r.exit_code == 0, r.stderr
    assert "MPEG-4 part 2 (install the extra 'video' for H.264)" in r.stderr
    assert _decoded_frames(out) == 21
    if importlib.util.find_spec("av") is not None:
        assert _video_codec_name(out) == "mpeg4"


# --- simulate pictures (issue 20): which tracked path is which, and the planned camera path visible -------


def _colour_fraction(img, pts, colour, tol=30) -> float:
    """Fraction of the canvas points ``pts`` (n, 2) whose pixel is within ``tol`` of ``colour``."""
    hits = [_near(img, q, colour, tol) for q in pts if np.all(np.isfinite(q))]
    return float(np.mean(hits))


def test_simulated_paths_are_solid_in_the_points_colour_and_the_plan_dashed(plans):
    p = plans["b"]
    panel = fg.ImagePanel(p.image_size, p_all=p.p_px, scale=1.0)
    fine = np.linspace(0, p.T - 1, 400)

    def drawn(sim):  # noqa: ANN001, ANN202
        img = panel.canvas()
        panel.draw_frame(img, fov_full=p.fov_full, fov=p.fov)
        panel.draw_paths(img, p.p_px, ids=list(p.ids), sim_p_px=sim, arrows=False, markers=False, labels=False)
        return img

    def along(a, i):  # noqa: ANN001, ANN202 - canvas px along point i's path, ends cut (markers, crossings)
        xy = np.stack([np.interp(fine, np.arange(p.T), a[:, i, k]) for k in range(2)], axis=1)
        return panel.to_canvas(xy)[20:-20]

    tracked = drawn(p.p_px)  # tracked exactly on the plan: the solid line shows through the dashes
    plan_only = drawn(p.p_px + 1e4)  # a tracked path off the canvas: the plan alone, as the simulation draws it
    for i in range(p.m):
        assert _colour_fraction(tracked, along(p.p_px, i), fg.point_colour(i), tol=60) > 0.9, i  # was thin black
        planned = _colour_fraction(plan_only, along(p.p_px, i), fg.point_colour(i), tol=25)
        assert 0.2 < planned < 0.8, (i, planned)  # dashed (was solid)


def test_planned_camera_path_is_drawn_over_the_simulated_one(plans, scene):
    p = plans["cmin"]
    C, _ = fg.plan_camera_path(p, scene.K)
    colour = np.array(fg.COLOURS["cmin"])

    def planned_pixels(img) -> int:
        cam = img[img.shape[0] // 2:]  # the camera views under the image panel
        return int((np.abs(cam.astype(int) - colour).max(axis=2) <= 10).sum())

    alone = planned_pixels(fg.plan_figure(p, K=scene.K))
    tracked_on_it = planned_pixels(fg.plan_figure(p, K=scene.K, sim_p_px=p.p_px, sim_centre_0=C))
    assert tracked_on_it > 0.25 * alone, (tracked_on_it, alone)  # was hidden under the simulated path
