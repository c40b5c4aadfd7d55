"""``ibvsplan info``: what a bag, an image, a camera, plan or geometry file holds (as ``rosbag info``)."""

from __future__ import annotations

import sys

import click

from ._common import check_output_not_input, info, input_label, max_pixels_option, run
from ._help import OUTPUT, GroupedCommand

FORMATS = ("text", "yaml", "json")


@click.command("info", cls=GroupedCommand, help_groups={OUTPUT: ("output", "fmt")},
               context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...", type=click.Path(allow_dash=True))
@click.option("--format", "-f", "fmt", type=click.Choice(FORMATS), default="text", show_default=True,
              help="text for people; yaml or json for scripts (stable keys, see docs/bags-and-batch.md).")
@click.option("--output", "-o", default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="File to write ('-' = stdout); written atomically.")
@max_pixels_option
def info_cmd(inputs, fmt, output, max_pixels):
    """Show what each INPUT holds: a ROS bag, an image file, a camera calibration
    file, or a plan or geometry file written by ibvsplan.

    A bag is a ROS1 .bag, a ROS2 bag folder or a lone .db3/.mcap; a folder that
    is not a bag stands for the bags inside it (as in `batch`); '-' reads input
    paths from stdin, one per line.  For a bag: storage, duration, start and end
    stamps, message count; per image topic its type, count, rate, encoding, size,
    whether ibvsplan decodes it, the CameraInfo it pairs with, the ranges valid
    for --initial-index/--goal-index and --initial-time/--goal-time, and the
    topic `plan` picks by default (or "ambiguous: give --topic"); CameraInfo
    topics (calibrated or K[0] = 0, distortion model, size); other topics.  For
    an image: size, channels, bit depth.  For a camera file (--camera formats):
    K, distortion model, image size.  For a YAML plan: algorithm, samples,
    points, visibility and clearance, timing, rotation.  For a geometry file:
    points, rotation theta, the estimation's route and calibration.

    \b
    Example:
      ibvsplan info datasets/bags                      # every bag in a folder
      ibvsplan info run.bag --format yaml -o run.info.yaml
      ibvsplan info run_db3/ -f json | jq -r '.inputs[0].default_topic'
      find runs -name '*.bag' | ibvsplan info -
      ibvsplan info initial.png calib.yaml
      ibvsplan info geometry.yaml plan.yaml

    Data goes to stdout (or -o FILE), errors to stderr, one line per bad input
    (error: info[INPUT]: ...); the other inputs are still listed.  Exit code 0 when
    every input was read; with one input, its error's code (3: missing or
    unreadable file, not a bag/image/camera file; 6: corrupt or truncated bag);
    with several, 1 when any failed; 2 for a usage error.
    """
    label = input_label("info", inputs)
    run(lambda: _info(list(inputs), fmt, output, max_pixels), label)


def _read_stdin_paths() -> list[str]:
    return [ln.strip() for ln in sys.stdin.read().splitlines() if ln.strip()]


def _info(inputs: list[str], fmt: str, output: str, max_pixels) -> None:  # noqa: ANN001
    from ibvsplan.errors import IbvsplanError
    from ibvsplan.io.atomic import write_text_atomic
    from ibvsplan.io.info import INFO_FORMAT_VERSION, describe, expand, format_text

    if "-" in inputs:
        i = inputs.index("-")
        inputs = inputs[:i] + _read_stdin_paths() + [x for x in inputs[i + 1:] if x != "-"]
        if not inputs:
            raise click.UsageError("no input paths on stdin")
    check_output_not_input(output, *inputs)
    if output != "-":  # before any work, not after the listing
        from pathlib import Path

        from ibvsplan.errors import InputError

        parent = Path(output).parent
        if not (parent if str(parent) else Path(".")).is_dir():
            raise InputError(f"output directory {str(parent)!r} does not exist", where=output, hint="create it first")
    paths = expand(inputs)
    entries, failed = [], []
    for p in paths:
        try:
            entries.append(describe(p, max_pixels))
        except IbvsplanError as exc:
            info(f"error: {input_label('info', [p])}: {exc.one_line()}")
            failed.append(exc)
            entries.append({"path": p, "kind": "error", "error": exc.one_line(), "exit_code": exc.exit_code})
    if len(failed) < len(paths):
        if fmt == "text":
            text = "\n".join(format_text(e) for e in entries if e["kind"] != "error")
        else:
            doc = {"ibvsplan_info": INFO_FORMAT_VERSION, "inputs": entries}
            if fmt == "yaml":
                from ibvsplan.io.yamlio import dump_yaml

                text = dump_yaml(doc)
            else:
                import json

                text = json.dumps(doc, indent=2, ensure_ascii=False) + "\n"
        write_text_atomic(output, text)
    if failed:
        sys.exit(failed[0].exit_code if len(paths) == 1 else 1)
