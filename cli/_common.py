"""Shared CLI plumbing: error mapping, stderr messages.

Layering (as in rosbags): library functions raise ``IbvsplanError``; a command
function wraps its work in :func:`run`, which prints one line on stderr and
exits with the error's documented code.  No traceback reaches the user
unless IBVSPLAN_DEBUG=1 is set.
"""

from __future__ import annotations

import os
import sys
from typing import Callable, NoReturn, Sequence, TypeVar

import click

from ibvsplan._signals import Terminated
from ibvsplan.errors import EXIT_INTERNAL, IbvsplanError

T = TypeVar("T")


def info(msg: str) -> None:
    """A log line on stderr (never stdout: stdout is for data)."""
    click.echo(msg, err=True)


def input_label(command: str, inputs: Sequence[str]) -> str:
    """``plan[geometry.yaml]``, ``estimate[initial.png goal.png]``: the prefix naming a command's input on
    each of its stderr lines, so lines of jobs run in parallel (``make -j``) can be told apart."""
    return f"{command}[{' '.join('stdin' if str(s) == '-' else str(s) for s in inputs)}]"


def _labelled(level: str, msg: str, label: str | None) -> str:
    return f"{level}: {label}: {msg}" if label else f"{level}: {msg}"


def warn(msg: str, label: str | None = None) -> None:
    """``warning: [LABEL: ]msg`` on stderr (``label`` from :func:`input_label`)."""
    click.echo(_labelled("warning", msg, label), err=True)


def fail(exc: IbvsplanError, label: str | None = None) -> NoReturn:
    click.echo(_labelled("error", exc.one_line(), label), err=True)
    sys.exit(exc.exit_code)


def run(fn: Callable[[], T], label: str | None = None) -> T:
    """Run ``fn``; map IbvsplanError (and unexpected errors) to one stderr line + exit code.

    ``label`` (:func:`input_label`) is put after ``error: `` on that line.  Python warnings (numpy's
    RuntimeWarning, ...) never reach stderr: results are checked for finiteness where it matters and
    reported as ``warning:``/``error:`` lines (IBVSPLAN_DEBUG=1 shows them).
    """
    import warnings

    from ibvsplan import _signals

    debug = bool(os.environ.get("IBVSPLAN_DEBUG"))
    before = _signals.delivered()
    try:
        with warnings.catch_warnings():
            if not debug:
                warnings.simplefilter("ignore")
            result = fn()
    except IbvsplanError as exc:
        _exit_if_signalled(before, label)  # an interrupt a library turned into a failure of its own (exit 5)
        if os.environ.get("IBVSPLAN_DEBUG"):
            raise
        fail(exc, label)
    except KeyboardInterrupt:
        _interrupted(signal_name="SIGINT", label=label)
    except Terminated:
        _interrupted(signal_name="SIGTERM", label=label)
    except (click.exceptions.Exit, click.ClickException, SystemExit):
        raise
    except BrokenPipeError:
        # `ibvsplan plan ... -o - | head`: the reader went away; not an error of ours.
        try:
            sys.stdout = None  # type: ignore[assignment]
        finally:
            os._exit(0)
    except OSError as exc:
        if debug:
            raise
        # a file access no loader anticipated (a folder on the way that cannot be entered, ...): an input error
        where = f" [{exc.filename}]" if getattr(exc, "filename", None) else ""
        click.echo(_labelled("error", f"cannot access a file ({exc.strerror or exc}){where}; check the path and permissions", label), err=True)
        sys.exit(3)
    except Exception as exc:  # noqa: BLE001 - last line of defence: one line, documented code
        if debug:
            raise
        # Ctrl-C / SIGTERM that a library turned into its own error (pycolmap's import does), even one delivered
        # before the work started (a command module's import)
        _exit_if_signalled(before, label, any_time=True)
        from ibvsplan.errors import is_out_of_memory, out_of_memory

        if is_out_of_memory(exc):  # a failed allocation past the readers (feature detection, ...): not a bug
            fail(out_of_memory("working on the input"), label)
        click.echo(_labelled("error", f"internal error {exc.__class__.__name__}: {exc}; please report it "
                                      "(IBVSPLAN_DEBUG=1 shows the traceback)", label), err=True)
        sys.exit(EXIT_INTERNAL)
    _exit_if_signalled(before, label)  # one swallowed on the way: the work ended, but it was interrupted
    return result


def _interrupted(signal_name: str, label: str | None) -> NoReturn:
    if signal_name == "SIGTERM":
        click.echo(_labelled("error", "terminated (SIGTERM); outputs written so far are complete, nothing is "
                                      "half-written", label), err=True)
        sys.exit(143)
    click.echo(_labelled("error", "interrupted", label), err=True)
    sys.exit(130)


def _exit_if_signalled(before: int, label: str | None, any_time: bool = False) -> None:
    """Exit 130 / 143 when a SIGINT / SIGTERM was delivered since ``_signals.delivered()`` was ``before`` (with
    ``any_time``: at all): an interrupt is always 130, whatever a library made of the KeyboardInterrupt our
    handler raised (its own error, a fallback path, nothing)."""
    import signal

    from ibvsplan import _signals

    if _signals.delivered() != before or (any_time and _signals.received() is not None):
        _interrupted("SIGTERM" if _signals.received() == signal.SIGTERM else "SIGINT", label)


def check_with(target: str) -> Callable:
    """A click callback validating an option with the library's parser ``"module:function"``.

    The parser is imported only when the option is given.  Its IbvsplanError becomes a click
    BadParameter, i.e. a usage error (exit 2) naming the option; the value itself is passed on unchanged.
    """

    def callback(ctx: click.Context, param: click.Parameter, value):  # noqa: ANN001, ANN202
        if value is None or value == ():
            return value  # (an empty string is checked: `--margin ''` is a usage error)
        if ctx.get_parameter_source(param.name) == click.core.ParameterSource.DEFAULT:
            return value  # defaults are valid; and `plan --geometry` must not import the estimation stack
        import importlib

        module, _, fn = target.partition(":")
        parse = importlib.import_module(module)
        for name in fn.split("."):
            parse = getattr(parse, name)
        for v in value if isinstance(value, tuple) else (value,):
            try:
                parse(v)
            except IbvsplanError as exc:
                msg = exc.what + (f"; {exc.hint}" if exc.hint else "")
                raise click.BadParameter(msg, ctx=ctx, param=param) from None
        return value

    return callback


def parse_with(target: str) -> Callable:
    """A click callback parsing an option with the library's parser ``"module:function"`` (``ibvsplan.options``).

    The parser is imported only when the option is given, and its result (a tuple of them for a ``multiple``
    option) is what the command receives: the typed value its option bundle holds.  Its IbvsplanError becomes a
    click BadParameter, i.e. a usage error (exit 2) naming the option.  Defaults pass unchanged (the bundle's
    constructor reads them; and ``plan --geometry`` must not import the estimation stack)."""

    def callback(ctx: click.Context, param: click.Parameter, value):  # noqa: ANN001, ANN202
        if value is None or value == ():
            return value  # (an empty string is parsed: `--margin ''` is a usage error)
        if ctx.get_parameter_source(param.name) == click.core.ParameterSource.DEFAULT:
            return value
        import importlib

        module, _, fn = target.partition(":")
        parse = importlib.import_module(module)
        for name in fn.split("."):
            parse = getattr(parse, name)
        try:
            return tuple(parse(v) for v in value) if isinstance(value, tuple) else parse(value)
        except IbvsplanError as exc:
            msg = exc.what + (f"; {exc.hint}" if exc.hint else "")
            raise click.BadParameter(msg, ctx=ctx, param=param) from None

    return callback


def given_options(ctx: click.Context, names: Sequence[str]) -> frozenset:
    """The parameters among ``names`` that the command line gave (not left at their default)."""
    src = click.core.ParameterSource
    return frozenset(n for n in names if ctx.get_parameter_source(n) not in (None, src.DEFAULT, src.DEFAULT_MAP))


def _finite(value, rv, typ: click.ParamType, param, ctx):  # noqa: ANN001, ANN202
    import math

    if rv is not None and not math.isfinite(rv):
        typ.fail(f"{value!r} is not a finite number", param, ctx)
    return rv


class FiniteFloat(click.types.FloatParamType):
    """A float option that refuses NaN and infinity (usage error)."""

    def convert(self, value, param, ctx):  # noqa: ANN001, ANN201
        return _finite(value, super().convert(value, param, ctx), self, param, ctx)


class FiniteFloatRange(click.FloatRange):
    """click.FloatRange that also refuses NaN (which passes every comparison) and infinity."""

    def convert(self, value, param, ctx):  # noqa: ANN001, ANN201
        return _finite(value, super().convert(value, param, ctx), self, param, ctx)


def _finite_type(t: click.ParamType) -> click.ParamType:
    if isinstance(t, (FiniteFloat, FiniteFloatRange)):
        return t
    if isinstance(t, click.FloatRange):
        return FiniteFloatRange(min=t.min, max=t.max, min_open=t.min_open, max_open=t.max_open, clamp=t.clamp)
    return FiniteFloat()


def _non_empty(t: click.ParamType) -> click.ParamType:
    """A copy of the option type ``t`` (a type can be shared: click.STRING) whose conversion refuses an empty
    value: ``--infinity-roi ''`` is a usage error, never "not given" (it would be dropped silently) nor a path
    (``''`` is the current folder)."""
    import copy

    if getattr(t, "_refuses_empty", False):
        return t
    t = copy.copy(t)
    convert = t.convert

    def refuse_empty(value, param, ctx):  # noqa: ANN001, ANN202
        if isinstance(value, str) and not value.strip():
            t.fail("the value is empty; give one, or leave the option out", param, ctx)
        return convert(value, param, ctx)

    t.convert = refuse_empty  # (the instance's attribute: isinstance checks and the help see the same type)
    t._refuses_empty = True
    return t


_HARDENED: set[int] = set()


def harden_params(cmd: click.Command) -> click.Command:
    """Make a command's option types agree with the exit-code table (called once per command by the group).

    * every float option refuses NaN and infinity (usage error, exit 2; `--focal nan`, `--duration inf`);
    * click.Path options do no checks of their own: a missing, unreadable file or a directory given as a
      file is an input error (exit 3) reported by the loader with what, where and how to fix it, not a
      usage error (exit 2);
    * every option that takes a value refuses an empty one (usage error, exit 2): ``--infinity-roi ''`` is not
      "no far region", ``--camera ''`` not the current folder, ``--out-dir ''`` not here.
    """
    if id(cmd) in _HARDENED:
        return cmd
    for p in getattr(cmd, "params", ()):
        if isinstance(p.type, click.types.FloatParamType):
            p.type = _finite_type(p.type)
        elif isinstance(p.type, click.Path):
            p.type.exists = False
            p.type.file_okay = p.type.dir_okay = True
            p.type.readable = p.type.writable = p.type.executable = False
        if isinstance(p, click.Option) and not p.is_flag and not p.count:
            p.type = _non_empty(p.type)
    _HARDENED.add(id(cmd))
    return cmd


def check_output_not_input(output: "str | None", *inputs: "str | None") -> None:
    """UsageError (exit 2) when ``output`` is the same file as one of ``inputs`` (it would replace it)."""
    from ibvsplan.errors import UsageError

    if output is None or str(output) == "-" or not os.path.exists(str(output)):
        return
    for i in inputs:
        if i is None or str(i) == "-":
            continue
        try:
            same = os.path.samefile(str(output), str(i))
        except OSError:
            same = False
        if same:
            raise UsageError(f"the output {output} is also an input", where=str(output),
                             hint="write to another file (the input would be replaced)")


def max_pixels_option(f):
    """``--max-pixels N``: images (files and bag messages) above N pixels are refused before decoding."""
    from ibvsplan.options import DEFAULT_MAX_PIXELS

    from ._help import INPUT, option

    return option(
        "--max-pixels", group=INPUT, type=click.IntRange(min=1), default=None, metavar="N",
        help="Refuse images with more than N pixels (checked from the file or message header, before any "
             f"decoding: a decompression bomb is not decoded). [default: {DEFAULT_MAX_PIXELS}]")(f)
