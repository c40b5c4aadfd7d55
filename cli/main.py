"""``ibvsplan`` entry point: a click group whose sub-commands load on demand."""

from __future__ import annotations

import importlib

import click

# name -> "module:attribute"; modules are imported only when the command runs
# (or when its own --help is shown), which keeps `ibvsplan --help` fast.
COMMANDS = {
    "plan": ("ibvsplan.cli.plan", "plan", "Plan image-point paths (from a geometry file, an image pair or a bag)."),
    "estimate": ("ibvsplan.cli.estimate", "estimate", "Estimate G, g and depths from two images or a bag."),
    "batch": ("ibvsplan.cli.batch", "batch", "Plan for many ROS bags, one plan per bag, make-like skipping."),
    "simulate": ("ibvsplan.cli.simulate", "simulate", "Closed-loop IBVS simulation of plans (paper replica by default)."),
    "render": ("ibvsplan.cli.render", "render", "Draw a plan: image paths over the goal image, camera path."),
    "demo": ("ibvsplan.cli.demo", "demo", "Run the paper-replica scene through every algorithm."),
    "info": ("ibvsplan.cli.info", "info_cmd", "Show what a bag, image, camera, plan or geometry file holds."),
    "calibrate": ("ibvsplan.cli.calibrate", "calibrate", "Calibrate the camera from views of a chessboard or ChArUco board (-> --camera file)."),
}


class _Interrupted(Exception):
    """Ctrl-C outside a command's run(): carried past click, which would print a blank line and Abort."""


class LazyGroup(click.Group):
    def invoke(self, ctx: click.Context):  # noqa: ANN201
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            raise _Interrupted() from None

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attr, _ = COMMANDS[name]
        from ._common import harden_params

        return harden_params(getattr(importlib.import_module(module), attr))

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):  # noqa: ANN001, ANN201
        """Click's main, but usage errors are one ``error: ...`` line (exit 2), not click's 4-line block."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        import sys

        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.NoArgsIsHelpError as exc:
            # bare `ibvsplan`: its help on stdout, as `ibvsplan --help` (not the help flattened into an error)
            click.echo(exc.ctx.get_help() if exc.ctx is not None else self.get_help(click.Context(self)))
            sys.exit(0)
        except click.exceptions.UsageError as exc:
            where = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else " (see 'ibvsplan --help')"
            click.echo("error: " + " ".join(exc.format_message().split()) + where, err=True)
            sys.exit(exc.exit_code)
        except (_Interrupted, click.exceptions.Abort):
            click.echo("error: interrupted", err=True)
            sys.exit(130)
        except click.ClickException as exc:
            click.echo("error: " + " ".join(exc.format_message().split()), err=True)
            sys.exit(exc.exit_code)
        sys.exit(rv if isinstance(rv, int) else 0)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # Short help from the table: listing commands must not import them.
        with formatter.section("Commands"):
            formatter.write_dl([(n, h) for n, (_, _, h) in COMMANDS.items()])


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ibvsplan")
def cli() -> None:
    """Calibration-free image-point path planning for image-based visual servoing.

    Pipeline: images or ROS bags -> matched points -> G, g, depths (up to
    scale) -> planned image paths (CSV/YAML) that a real-time IBVS controller
    tracks.  Data goes to stdout or -o files; logs and warnings go to stderr.

    \b
    Example:
      ibvsplan demo --out demo_out
      ibvsplan plan --geometry geometry.yaml -o plan.csv
      ibvsplan plan initial.png goal.png -o plan.csv
      ibvsplan calibrate calib_views/ -o camera.yaml
      ibvsplan plan initial.png goal.png --camera camera.yaml -o plan.csv   # --features auto finds a target
    """


def main() -> None:
    """Console script entry point (also ``python -m ibvsplan``).

    Ctrl-C and SIGTERM at any moment, even while a command module or pycolmap is being imported,
    end with one line and 130 / 143 (cli._common.run handles them inside a command).
    """
    import os
    import sys

    from ibvsplan import _signals

    # OpenCV's own log lines ("[ WARN:0@0.1] global ...") never reach stderr: errors come back as
    # exceptions and become our one error line (decoders' stderr is captured, see io.images).  Read by
    # cv2 when it is first imported; OPENCV_LOG_LEVEL=INFO set by the user still wins.
    os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")
    _signals.install()
    try:
        cli.main(prog_name="ibvsplan")
    except KeyboardInterrupt:
        click.echo("error: interrupted", err=True)
        sys.exit(130)
    except _signals.Terminated:
        click.echo("error: terminated (SIGTERM)", err=True)
        sys.exit(143)


if __name__ == "__main__":  # pragma: no cover
    main()
