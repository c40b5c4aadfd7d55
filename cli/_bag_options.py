"""Options shared by `estimate`, `plan` and `batch` for bag inputs (owned by the bag stage).

Only click and ``ibvsplan.options`` (standard library only) may be imported at module level (CLI start-up
time).  The keyword arguments (``topic``, ``initial_index``, ``goal_index``, ``initial_time``,
``goal_time``, ``frames``, ``probe_index``, ``probe_time``; all default None) make the
:class:`ibvsplan.options.FrameSelection` of :func:`frame_bundle`, which ``ibvsplan.pipeline.geometry_from_inputs``
passes to ``ibvsplan.io.bags.read_image_pair`` when the input is a bag.
"""

from __future__ import annotations

import click

from ibvsplan.options import BAG_OPTION_NAMES, FrameSelection

from ._common import given_options, parse_with
from ._help import BAG, in_group

__all__ = ["bag_options", "frame_bundle", "BAG_OPTION_NAMES"]


def bag_options(f):
    """Decorator adding --topic, --initial-index, --goal-index, --initial-time, --goal-time, --frames,
    --probe-index, --probe-time."""
    opts = [
        click.option(
            "--topic",
            metavar="TOPIC",
            default=None,
            help="Bag image topic (sensor_msgs/Image or CompressedImage). Default: the bag's only image "
            "stream (X and X/compressed count as one; X is used).",
        ),
        click.option(
            "--initial-index",
            type=int,
            default=None,
            metavar="I",
            help="Bag: index of the initial frame on the topic, 0-based, negative from the end. [default: 0]",
        ),
        click.option(
            "--goal-index",
            type=int,
            default=None,
            metavar="J",
            help="Bag: index of the goal frame, 0-based, negative from the end. [default: -1, the last]",
        ),
        click.option(
            "--initial-time",
            type=float,
            default=None,
            metavar="S",
            help="Bag: initial frame = the message nearest S seconds after the topic's first message "
            "(bag receive time; S >= 1e9 is an absolute stamp). Overrides --initial-index.",
        ),
        click.option(
            "--goal-time",
            type=float,
            default=None,
            metavar="S",
            help="Bag: goal frame by time, like --initial-time. Overrides --goal-index.",
        ),
        click.option(
            "--frames",
            default=None,
            metavar="START:STOP",
            callback=parse_with("ibvsplan.options:parse_frames"),
            help="Bag: use only this range of frames (slice semantics, negative from the end); the indices "
            "count inside it, e.g. --frames 100:400 plans from frame 100 to frame 399.",
        ),
        click.option(
            "--probe-index",
            type=int,
            default=None,
            metavar="I",
            help="Bag: index of the translation-probe frame (the initial camera translated without rotating), "
            "like --initial-index; selects the probe route (G without K).",
        ),
        click.option(
            "--probe-time",
            type=float,
            default=None,
            metavar="S",
            help="Bag: the probe frame by time, like --initial-time. Overrides --probe-index.",
        ),
    ]
    return in_group(BAG, *opts)(f)  # --help heading (cli/_help.py)


def frame_bundle(ctx: click.Context, kwargs: dict) -> FrameSelection:
    """The FrameSelection of a command's keywords, with the names of the bag options the command line gave."""
    return FrameSelection(**{n: kwargs[n] for n in BAG_OPTION_NAMES}, given=given_options(ctx, BAG_OPTION_NAMES))
