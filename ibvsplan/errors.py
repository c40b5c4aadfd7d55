"""Exception hierarchy of ibvsplan and the exit codes the CLI maps them to.

Library code raises these; the command layer (``ibvsplan.cli``) turns them
into one line on stderr and the documented exit code.  Every error carries
*what* went wrong, optionally *where* (a file, a field, a bag topic) and a
*hint* on how to fix it, so the one-line message is actionable.

Exit codes (documented in README.md, a contract for scripts and Makefiles):

====  ==========================================================
code  meaning
====  ==========================================================
0     success
1     batch: at least one item failed (others were processed)
2     usage error (bad option, argument or option value; click),
      or a request found unworkable once the input is known
      (UsageError: --samples beyond the memory, output = input,
      out of memory: :func:`out_of_memory`)
3     input error: missing, unreadable or malformed file
4     geometry error: invalid values (NaN, Z <= 0, bad shapes,
      G not similar to a rotation, rotation too close to 180 deg,
      endpoints outside the field of view)
5     estimation error: too few matches/inliers, degenerate views
6     bag error: corrupt bag, missing/non-image topic, bad encoding
7     planning error: no plan satisfies the constraints
70    internal error (a bug: please report it)
130   interrupted (Ctrl-C)
143   terminated (SIGTERM)
====  ==========================================================
"""

from __future__ import annotations

import contextlib
from typing import Iterator

__all__ = [
    "EXIT_OK",
    "EXIT_BATCH_FAILED",
    "EXIT_USAGE",
    "EXIT_INTERNAL",
    "IbvsplanError",
    "UsageError",
    "InputError",
    "GeometryError",
    "EstimationError",
    "BagError",
    "PlanningError",
    "is_out_of_memory",
    "out_of_memory",
    "on_out_of_memory",
]

EXIT_OK = 0
EXIT_BATCH_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 70


class IbvsplanError(Exception):
    """Base class: an error the user can act on (not a bug).

    Parameters
    ----------
    what:
        What went wrong, e.g. ``"Z0 has 7 values, expected 8"``.
    where:
        Optional location: a path, ``path:field``, a topic.
    hint:
        Optional fix, e.g. ``"give one depth per point"``.
    """

    exit_code: int = 1

    def __init__(self, what: str, *, where: str | None = None, hint: str | None = None):
        self.what = what
        self.where = where
        self.hint = hint
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The single stderr line: ``what [where]; hint``, without newlines."""
        s = self.what
        if self.where:
            s += f" [{self.where}]"
        if self.hint:
            s += f"; {self.hint}"
        return " ".join(s.split())


class UsageError(IbvsplanError):
    """A request the command line should not have made, found only once the input is known (exit code 2),
    e.g. ``--samples`` too large for the memory, or an output file that is also an input."""

    exit_code = 2


class InputError(IbvsplanError):
    """A file is missing, unreadable or malformed (exit code 3)."""

    exit_code = 3


class GeometryError(IbvsplanError):
    """The two-view geometry is invalid or unusable for planning (exit code 4)."""

    exit_code = 4


class EstimationError(IbvsplanError):
    """G, g or depths could not be estimated from the images (exit code 5)."""

    exit_code = 5


class BagError(InputError):
    """A ROS bag cannot be read, or holds no usable image stream (exit code 6)."""

    exit_code = 6


class PlanningError(IbvsplanError):
    """No plan satisfies the constraints (exit code 7)."""

    exit_code = 7


# ---------------------------------------------------------------------------------------------
# out of memory: exit 2 (the request does not fit this machine's memory; the file is not at fault)


def is_out_of_memory(exc: BaseException) -> bool:
    """True for a failed allocation: MemoryError, or OpenCV's ``Insufficient memory`` (``cv2.error`` with code
    -4, also when the bindings wrap it in a SystemError)."""
    for e in (exc, exc.__cause__, exc.__context__):
        if isinstance(e, MemoryError):
            return True
        if e is not None and type(e).__module__ == "cv2" and getattr(e, "code", None) == -4:
            return True
    return False


def out_of_memory(what: str, where: str | None = None) -> UsageError:
    """The error for a failed allocation while doing ``what`` (e.g. ``"decoding the initial image (8000x6000
    pixels)"``): exit 2, as other requests too large for the memory (``--samples``)."""
    return UsageError(f"out of memory while {what}", where=where,
                      hint="use a smaller image (--max-pixels N refuses larger ones before decoding) or give the "
                           "process more memory (ulimit -v, the container's limit)")


@contextlib.contextmanager
def on_out_of_memory(what: str, where: str | None = None) -> Iterator[None]:
    """Turn a failed allocation inside the block into :func:`out_of_memory` (other errors pass unchanged)."""
    try:
        yield
    except IbvsplanError:
        raise
    except Exception as exc:  # noqa: BLE001 - only the out-of-memory ones are changed
        if is_out_of_memory(exc):
            raise out_of_memory(what, where) from None
        raise
