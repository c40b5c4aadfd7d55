"""``ibvsplan render``: draw a plan (image paths over the goal image; camera path when K is known).

Only click (and cli._common) at module level; cv2 and numpy are imported inside the command.
"""

from __future__ import annotations

import click

from ._common import check_output_not_input, check_with, info, input_label, run, warn
from ._help import INPUT, OUTPUT, GroupedCommand

ANIMATION = "Animation options"


def _sibling_plan_meta(csv_path: str):  # noqa: ANN202
    """(path, metadata) of the YAML plan written beside a CSV plan (``batch`` writes NAME.csv and NAME.yaml),
    or None."""
    from pathlib import Path

    from ibvsplan.io.plan_file import read_plan_metadata

    for suffix in (".yaml", ".yml"):
        y = Path(csv_path).with_suffix(suffix)
        meta = read_plan_metadata(y) if y.is_file() else None
        if meta is not None:
            return str(y), meta
    return None


def _parse_size(text: str):  # noqa: ANN202
    from ibvsplan.errors import InputError

    try:
        w, h = (int(s) for s in text.lower().replace(" ", "").split("x"))
    except ValueError:
        raise InputError(f"--size {text!r} is not WxH", hint="e.g. --size 640x480") from None
    if w < 2 or h < 2:
        raise InputError(f"--size {text!r} must be at least 2x2 pixels")
    return w, h


def _check_not_the_picture(animate: str, out: "str | None") -> None:
    """InputError (exit 3, as `plan` for two outputs of one name) when --animate names the -o picture."""
    import os

    from ibvsplan.errors import InputError

    if out is None or out == "-":
        return
    same = os.path.abspath(animate) == os.path.abspath(out)
    if not same and os.path.exists(animate) and os.path.exists(out):
        same = os.path.samefile(animate, out)
    if same:
        raise InputError("--animate names the same file as the picture (-o)", where=animate,
                         hint="give each output its own name, e.g. -o plan.png --animate plan.webp")


def _animation(plan, path: str, fps: float, seconds: "float | None", **kw):  # noqa: ANN001, ANN003, ANN202
    """The laid-out animation; UsageError (exit 2) when it has too many frames (checked before drawing any)."""
    from pathlib import Path

    from ibvsplan.viz.animate import Animation, check_frame_budget, frame_count

    suffix = Path(path).suffix.lower()
    check_frame_budget(frame_count(plan, fps, seconds), None, suffix, fps, where=path)
    anim = Animation(plan, fps=fps, seconds=seconds, **kw)
    check_frame_budget(len(anim), anim.shape, suffix, fps, where=path)
    return anim


def _output_set(out: "str | None", animate: "str | None", *inputs: "str | None"):  # noqa: ANN202
    """The picture (-o) and the animation as one ``ibvsplan.io.atomic.OutputSet``, checked before the drawing."""
    from ibvsplan.io.atomic import OutputSet

    check_output_not_input(out, *inputs)
    outs = OutputSet()
    if out is not None:
        outs.add(out, "-o")
    if animate is not None:
        outs.add(animate, "--animate")
    return outs


def _write_outputs(outs, label: str, plan, picture: tuple, animation: tuple, with_camera: bool) -> None:  # noqa: ANN001
    """Write the picture ``(path, image)`` and the animation ``(path, Animation, fps)`` (each path None = not asked
    for) through ``outs``: both new, or (when one fails) both as they were; then their summary lines."""
    from ibvsplan.viz import animate as va
    from ibvsplan.viz import figures as fg

    (out, img), (path, anim, fps) = picture, animation
    camera = "with" if with_camera else "without"
    with outs:
        if out is not None:
            outs.put_bytes(out, fg.encode_png(img))
        if anim is not None:
            w = outs.put_written(path, lambda tmp: va.write_animation_file(tmp, anim.frames(), fps))
        outs.commit()
    if out is not None and out != "-":
        info(f"{label}: {plan.algorithm} plan, {plan.T} samples x {plan.m} points, {camera} camera path -> {out} "
             f"({img.shape[1]}x{img.shape[0]})")
    if anim is not None:
        codec = w.codec if w.codec != "MPEG-4 part 2" else "MPEG-4 part 2 (install the extra 'video' for H.264)"
        info(f"{label}: animation, {w.frames} frames at {fps:g} fps ({w.frames / fps:.1f} s), {codec}, {camera} "
             f"camera -> {path}")


@click.command("render", cls=GroupedCommand, help_groups={
    INPUT: ("image_path", "geometry_path", "size_text", "margin", "zeta"), OUTPUT: ("output",),
    ANIMATION: ("animate", "fps", "seconds")})
@click.argument("plan_path", metavar="PLAN", type=click.Path(dir_okay=False))
@click.option("--output", "-o", type=click.Path(dir_okay=False, allow_dash=True), default=None,
              help="Output PNG ('-' = stdout).  Default: PLAN with the suffix .png (none with --animate alone).")
@click.option("--image", "image_path", type=click.Path(dir_okay=False), default=None,
              help="Goal image drawn (faded) under the paths; also gives the image size of a CSV plan.")
@click.option("--geometry", "geometry_path", type=click.Path(dir_okay=False), default=None,
              help="Geometry YAML whose K is used for the camera-path panel (a YAML plan may carry K itself).")
@click.option("--size", "size_text", default=None, metavar="WxH", callback=check_with("ibvsplan.cli.render:_parse_size"),
              help="Image size of a CSV plan (CSV files carry no image size), e.g. 640x480.  Default: the YAML "
                   "plan beside it, --image, --geometry, else the extent of the points.")
@click.option("--margin", default=None, callback=check_with("ibvsplan.types:Margins.parse"), metavar="PX|L,R,T,B",
              help="CSV plans: the margins they were planned with, to draw the reduced FOV and measure the "
                   "clearance (YAML plans record theirs).  [default: those of the YAML plan beside it, else 20, "
                   "the planner's default, with a warning]")
@click.option("--zeta", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="The true scale of the plan's depths/translation, if known: camera lengths are then drawn in cm "
                   "(default: zeta units).")
@click.option("--animate", default=None, metavar="OUT",
              help="Write an animation of the plan (with -o, the picture too): the image sequence with the points "
                   "moving along their paths and (with K) the camera frustum moving, with the legend and scale bars of the "
                   "picture (over the goal image with --image).  By suffix: .mp4 (H.264 with the extra 'video', "
                   "else MPEG-4 part 2), .avi (Motion-JPEG), .webp, .png (APNG) or .gif (animated images, for browsers "
                   "and slides; OpenCV >= 4.11).  At most 30,000 frames.")
@click.option("--fps", type=click.FloatRange(min=1.0, max=120.0), default=25.0, show_default=True, metavar="N",
              help="Frames per second of the animation.")
@click.option("--seconds", type=click.FloatRange(min=0.0, min_open=True), default=None, metavar="S",
              help="Length of the animation's motion (the last frame is then held 1 s).  "
                   "[default: the plan's --duration (real time), else 4]")
def render(plan_path, output, image_path, geometry_path, size_text, margin, zeta, animate, fps, seconds):
    """Draw PLAN (a YAML or CSV file written by `ibvsplan plan`): every point's
    image path over the goal image (or a blank canvas of the image size), one
    colour per point with its id at the start, arrows along the motion, start
    discs and goal crosses, the full FOV, the shaded margin band and the reduced
    FOV, pixel axes, and a legend (the paper's Fig. 6a/7a).  Below, when K is
    known (YAML plan with K, or --geometry) and the plan has G(tau), g(tau)
    (YAML), the camera-centre path in frame 0 as a top view and a side view with
    light camera frustums (Fig. 6b/7b).  With --animate, also a video or animated
    image of the plan.

    \b
    Example:
      ibvsplan render plan.yaml -o plan.png
      ibvsplan render plan.yaml --image goal.png --geometry geometry.yaml
      ibvsplan render plan.yaml --animate plan.mp4
      ibvsplan render plan.yaml --animate plan.webp --fps 15 --seconds 6
      ibvsplan render plan.csv --size 640x480 --margin 100,100,100,50
    """
    label = input_label("render", [plan_path])

    def work():
        import contextlib
        import dataclasses
        from pathlib import Path

        import numpy as np

        from ibvsplan.errors import IbvsplanError, InputError
        from ibvsplan.io.plan_file import plan_format, read_plan
        from ibvsplan.types import FOV

        if not Path(plan_path).is_file():
            raise InputError("plan file not found", where=plan_path, hint="check the path")
        fmt = plan_format(plan_path, role="input")
        out = output if output is not None or animate is not None else str(Path(plan_path).with_suffix(".png"))
        if out is not None and out != "-" and Path(out).suffix.lower() != ".png":
            raise InputError(f"output {out!r} must end in .png", hint="e.g. -o plan.png")
        if animate is not None:
            from ibvsplan.viz.animate import check_animation_path

            check_animation_path(animate)  # before any work
            _check_not_the_picture(animate, out)
            check_output_not_input(animate, plan_path, image_path, geometry_path)
        size = _parse_size(size_text) if size_text is not None else None
        geom = None
        if geometry_path is not None:
            from ibvsplan.io.geometry_file import load_geometry

            geom = load_geometry(geometry_path)
            if size is None and image_path is None:
                size = tuple(geom.image_size)
        outs = _output_set(out, animate, plan_path, image_path, geometry_path)
        sibling = _sibling_plan_meta(plan_path) if fmt == "csv" else None
        plan = read_plan(plan_path)
        if sibling is not None and (sibling[1].get("samples"), sibling[1].get("points")) != (plan.T, plan.m):
            sibling = None  # not the same plan
        if fmt == "csv" and size is None and image_path is None:
            if sibling is not None:
                size = tuple(int(v) for v in sibling[1]["image_size"])
            else:
                size = tuple(plan.image_size)  # the extent of the points
                warn(f"a CSV plan carries no image size: drawing on the extent of its points {size[0]}x{size[1]} "
                     "(give --size WxH, --image GOAL.png or --geometry FILE)", label)
        background = None
        if image_path is not None:
            from ibvsplan.io.images import read_gray

            background = read_gray(image_path, "goal image")
            img_size = (int(background.shape[1]), int(background.shape[0]))
            if size is None:
                size = img_size
            elif size != img_size:
                warn(f"--size {size[0]}x{size[1]} differs from the image {img_size[0]}x{img_size[1]}: image resized",
                     label)
        if fmt == "csv":
            from ibvsplan.core.planner import DEFAULT_MARGIN_PX
            from ibvsplan.types import Margins

            full = geom.full_fov if geom is not None and tuple(geom.image_size) == tuple(size) else FOV.from_image_size(*size)
            if sibling is not None and tuple(int(v) for v in sibling[1]["image_size"]) == tuple(size):
                with contextlib.suppress(TypeError, ValueError, KeyError, IbvsplanError):
                    full = FOV(**{k: float(v) for k, v in sibling[1]["fov_full"].items()})
            if margin is not None:
                margins = Margins.parse(margin)
            elif sibling is not None and isinstance(sibling[1].get("margins"), dict):
                margins = Margins(**{k: float(v) for k, v in sibling[1]["margins"].items()})
            else:
                margins = Margins.parse(DEFAULT_MARGIN_PX)
                warn(f"a CSV plan does not record its margins: drawing the planner's default {DEFAULT_MARGIN_PX:g} px "
                     "(give --margin L,R,T,B as planned)", label)
            plan = dataclasses.replace(plan, image_size=size, fov_full=full, fov=full.shrink(margins), margins=margins,
                                       algorithm=Path(plan_path).stem, warnings=())
            if (plan.p_px < -0.5).any() or (plan.p_px[..., 0] > size[0] + 0.5).any() or (plan.p_px[..., 1] > size[1] + 0.5).any():
                warn(f"the plan's pixels leave the {size[0]}x{size[1]} image: is --size right?", label)
        elif size is not None and tuple(size) != tuple(plan.image_size):
            warn(f"image size {size[0]}x{size[1]} differs from the plan's {plan.image_size[0]}x{plan.image_size[1]}; "
                 "drawing at the plan's size", label)
        K = plan.info.get("K")
        if geom is not None:
            gK = geom.K
            if gK is None:
                warn(f"{geometry_path} has no K: no camera-path panel", label)
            else:
                K = gK
        if K is not None and fmt == "csv":
            warn("a CSV plan has no G(tau), g(tau): no camera-path panel (render the YAML plan for it)", label)
            K = None
        from ibvsplan.viz import figures as fg

        X0 = None
        if K is not None:
            K = np.asarray(K, float)
            ph = np.column_stack([plan.p_px[0], np.ones(plan.m)])
            X0 = (np.linalg.inv(K) @ ph.T).T * plan.Z_rel[0][:, None]
            if zeta is not None:
                X0 = X0 / zeta
                plan = dataclasses.replace(plan, g_0_from_tau=plan.g_0_from_tau / zeta)
        units = "m" if zeta is not None else "zeta"
        anim = None
        if animate is not None:  # laid out and its size checked before anything is written
            anim = _animation(plan, animate, fps, seconds, K=K, X_obj_0=X0, units=units, background=background)
        picture = None if out is None else fg.plan_figure(plan, K=K, background=background, X_obj_0=X0, units=units)
        _write_outputs(outs, label, plan, (out, picture), (animate, anim, fps), K is not None)

    run(work, label)
