"""What a run was asked to do, parsed and validated once: three frozen option bundles.

=================== =====================================================================================
``EstimationOptions`` the image front end (``cli/_estimation_options.py``; :mod:`ibvsplan.pipeline`)
``FrameSelection``    which frames of a bag (``cli/_bag_options.py``; ``ibvsplan.io.bags.read_image_pair``)
``PlanRequest``       the planning and its outputs (``plan``, ``batch``; :func:`ibvsplan.core.planner.plan`)
=================== =====================================================================================

The defaults live here only: the click options read their defaults (and ``[default: ...]`` of ``--help``)
from the constants and dataclass defaults below.  One parser per option spelling (:func:`parse_roi`,
:func:`parse_points`, ...) turns the text into the typed value: the CLI callbacks call it (a bad value is a
usage error naming the option, exit 2) and pass the parsed value on; a bundle's constructor calls it again on
what it is given (idempotent on typed values), so the library API may give spellings too (InputError, exit 3).
Each bundle records which options were ``given`` (not left at their default), so that the command can refuse
options that do not apply (an estimation option with ``plan --geometry``).

The cross-option usage checks of the estimation (probe vs far region vs bag, ...) are :func:`check_usage`.

Cheap to import: the standard library and :mod:`ibvsplan.errors` only (``ibvsplan --help`` and ``plan --geometry``
import this module: no numpy, cv2, pycolmap, scipy).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from dataclasses import dataclass
from typing import Any, Mapping

from .errors import InputError, UsageError

__all__ = ["EstimationOptions", "FrameSelection", "PlanRequest", "check_usage", "options_from_kwargs",
           "parse_roi", "parse_infinity_roi", "parse_points", "parse_principal_point", "parse_features",
           "parse_frames", "parse_margin", "ALGORITHM_NAMES", "BAG_OPTION_NAMES", "ESTIMATION_OPTION_NAMES",
           "PLAN_OPTION_NAMES", "DEFAULT_ALGORITHM", "DEFAULT_SAMPLES", "DEFAULT_MARGIN_PX", "DEFAULT_FEATURES",
           "DEFAULT_POINTS", "DEFAULT_RANSAC_PX", "DEFAULT_MAX_PIXELS", "MOTION_MODES", "HOMOGRAPHY_SOLUTIONS",
           "FEATURE_KINDS", "AUTO_FEATURES", "DEFAULT_MAX_VIEWS"]

# ------------------------------------------------------------------------------------------ names and defaults
#: the planner's algorithms (light copy of ``ibvsplan.core.algorithms.ALGORITHMS``, the registry; a test keeps
#: them equal: the CLI must not import numpy to build its --help)
ALGORITHM_NAMES = ("a", "b", "c", "cmin")
#: ``ibvsplan.core.algorithms.DEFAULT_ALGORITHM``, ``core.planner.DEFAULT_SAMPLES`` / ``DEFAULT_MARGIN_PX`` (tested)
DEFAULT_ALGORITHM = "cmin"
DEFAULT_SAMPLES = 101
DEFAULT_MARGIN_PX = 20.0
#: ``--features``: ``auto`` (a calibration target seen in both views, else SIFT: ``ibvsplan.estimation.target_search``;
#: ``target_search.AUTO``), natural features (``ibvsplan.estimation.features.FEATURE_KINDS``) or a target spelling
AUTO_FEATURES = "auto"
DEFAULT_FEATURES = AUTO_FEATURES
FEATURE_KINDS = ("sift", "orb")
#: ``--points`` (``ibvsplan.estimation.selection.DEFAULT_POINTS``)
DEFAULT_POINTS = 12
#: ``--ransac-px`` when not given (``ibvsplan.estimation.registry.RANSAC_PX``; 3 px for target corners)
DEFAULT_RANSAC_PX = 1.5
#: ``--max-pixels`` when not given (``ibvsplan.io.images.DEFAULT_MAX_PIXELS``)
DEFAULT_MAX_PIXELS = 100_000_000
#: ``calibrate --max-views``: frames taken from a bag, evenly spread (``ibvsplan.io.views``): enough views for a
#: calibration, few enough to detect in seconds
DEFAULT_MAX_VIEWS = 30
MOTION_MODES = ("auto", "all", "moving")            # ibvsplan.estimation.motion.MOTION_MODES
HOMOGRAPHY_SOLUTIONS = ("auto", "1", "2")

#: the keyword names of the three bundles, as the CLI spells them (``--initial-index`` -> ``initial_index``)
BAG_OPTION_NAMES = ("topic", "initial_index", "goal_index", "initial_time", "goal_time", "frames", "probe_index",
                    "probe_time")
ESTIMATION_OPTION_NAMES = ("camera", "focal", "principal_point", "features", "matches", "roi", "mask", "points",
                           "homography_solution", "undistorted_output", "ransac_px", "motion", "probe",
                           "infinity_roi", "infinity_mask", "strict")
PLAN_OPTION_NAMES = ("algorithm", "samples", "margin", "duration", "select_point")


# ------------------------------------------------------------------------------------------ parsers (one each)
def parse_roi(spec) -> "tuple[float, float, float, float] | None":
    """``"X,Y,W,H"`` (pixels, top-left corner + size) or 4 numbers -> tuple of floats; None (or "") -> None."""
    if spec is None or spec == "":
        return None
    if isinstance(spec, str):
        try:
            vals = [float(s) for s in spec.replace(" ", "").split(",")]
        except ValueError:
            vals = []
    else:
        vals = [float(s) for s in spec]
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals) or vals[2] <= 0 or vals[3] <= 0:
        raise InputError(f"bad ROI {spec!r}", hint="give --roi X,Y,W,H in pixels (top-left corner, width, height)")
    return tuple(vals)  # type: ignore[return-value]


def parse_infinity_roi(spec) -> "tuple[float, float, float, float] | None":
    """``--infinity-roi X,Y,W,H`` (pixels of the initial image) -> tuple; None passes through."""
    try:
        return parse_roi(spec)
    except InputError:
        raise InputError(f"bad --infinity-roi {spec!r}",
                         hint="give X,Y,W,H in pixels of the initial image (top-left corner, width, height)") from None


def parse_points(spec) -> int | None:
    """``--points N|all`` -> N (>= 3) or None (all)."""
    if spec is None:
        return None
    if isinstance(spec, numbers.Integral):
        n = int(spec)
    else:
        s = str(spec).strip().lower()
        if s == "all":
            return None
        try:
            n = int(s)
        except ValueError:
            raise InputError(f"bad --points {spec!r}", hint="give a number >= 3 or 'all'") from None
    if n < 3:
        raise InputError(f"--points {n} is too few", hint="give at least 3 points (8-16 recommended) or 'all'")
    return n


def parse_principal_point(spec) -> tuple[float, float] | None:
    """``--principal-point U,V`` (pixels, OpenCV origin) -> (u, v); None (or "") -> None."""
    if spec is None or spec == "":
        return None
    try:
        vals = [float(s) for s in spec.split(",")] if isinstance(spec, str) else [float(s) for s in spec]
    except ValueError:
        vals = []
    if len(vals) != 2:
        raise InputError(f"bad --principal-point {spec!r}", hint="give U,V in pixels, e.g. 319.5,239.5")
    return vals[0], vals[1]


def parse_features(spec) -> str:
    """Validate a ``--features`` spelling (auto, sift, orb, chessboard:CxR, aruco:DICT, apriltag:FAMILY,
    charuco:CxR:DICT) -> the spelling without surrounding blanks.  A target spelling is checked by
    ``ibvsplan.estimation.targets`` (imported then)."""
    s = str(spec).strip()
    if s.lower() in FEATURE_KINDS or s.lower() == AUTO_FEATURES:
        return s
    from .estimation.targets import is_target_spec, parse_target

    if is_target_spec(s):
        parse_target(s)
    else:
        raise InputError(f"unknown feature detector {s!r}",
                         hint="use auto, sift, orb, chessboard:COLSxROWS, aruco:DICT_4X4_50, apriltag:36h11 or "
                              "charuco:COLSxROWS:DICT")
    return s


def parse_frames(spec) -> "tuple[int | None, int | None] | None":
    """``--frames START:STOP`` -> (start, stop) (``ibvsplan.io.bags.parse_frame_range``; BagError when malformed)."""
    if spec is None:
        return None
    if isinstance(spec, tuple):
        return spec
    from .io.bags import parse_frame_range

    return parse_frame_range(spec)


def parse_margin(spec):
    """``--margin PX|L,R,T,B`` -> ``ibvsplan.types.Margins`` (GeometryError when malformed); None -> None."""
    if spec is None:
        return None
    from .types import Margins

    return Margins.parse(spec)


def _homography_solution(v) -> str:
    """``auto`` or a solution number >= 1 (the CLI offers :data:`HOMOGRAPHY_SOLUTIONS`; a number beyond the
    valid decompositions is the route's error, when it knows how many there are)."""
    s = str(v).strip().lower()
    if s != "auto" and not (s.isdigit() and int(s) >= 1):
        raise InputError(f"bad homography solution {v!r}", hint="use auto, 1 or 2")
    return s


def _motion(v) -> str:
    m = str(v).strip().lower()
    if m not in MOTION_MODES:
        raise InputError(f"unknown --motion {v!r}", hint="use auto, all or moving")
    return m


def _positive(name: str, v, integer: bool = False):
    """None, or a finite number > 0 (``--focal``, ``--ransac-px``, ``--max-pixels``)."""
    if v is None:
        return None
    try:
        x = int(v) if integer else float(v)
    except (TypeError, ValueError):
        x = float("nan")
    if not (math.isfinite(x) and x > 0) or isinstance(v, bool):
        raise InputError(f"bad {name} {v!r}", hint=f"give {name} as a finite number > 0")
    return x


def _is_one_value(values) -> bool:
    """A per-image option given as one value (both images), not as a sequence of one or two values."""
    if isinstance(values, (str, bytes, os.PathLike)) or hasattr(values, "shape"):
        return True
    return isinstance(values, tuple) and len(values) == 4 and not isinstance(values[0], (str, tuple, list))


def _per_image(values) -> tuple[Any, Any]:
    """One value = both images; a sequence of one = both; of two = (initial, goal)."""
    if values is None:
        return None, None
    if _is_one_value(values):
        return values, values
    vals = list(values)
    if not vals:
        return None, None
    if len(vals) == 1:
        return vals[0], vals[0]
    if len(vals) == 2:
        return vals[0], vals[1]
    raise InputError(f"{len(vals)} values given for a per-image option",
                     hint="give it once (both images) or twice (initial, goal)")


def _num(v: float) -> str:
    """The short spelling of a number (``20.0`` -> ``20``), exact: it parses back to the same float."""
    s = f"{float(v):g}"
    return s if float(s) == float(v) else repr(float(v))


def _spelled_pair(pair: tuple, spell) -> tuple:
    """A per-image pair as the CLI gives it: () none, (x,) both the same, (x0, x1)."""
    if pair[0] is None and pair[1] is None:
        return ()
    a, b = (None if v is None else spell(v) for v in pair)
    return (a,) if pair[0] is pair[1] or (isinstance(a, str) and a == b) else (a, b)


def _is_path(v) -> bool:
    return isinstance(v, (str, os.PathLike))


# ------------------------------------------------------------------------------------------ the bundles
@dataclass(frozen=True, eq=False)
class EstimationOptions:
    """The estimation options (``ibvsplan estimate``, ``plan`` and ``batch`` on images or bags), typed.

    ``camera``: a calibration file (path) or a ``CameraModel``; None = a bag's CameraInfo, else self-calibrate.
    ``focal`` (px) / ``principal_point`` (u, v px) override its K.  ``features``: ``auto`` (a target seen in both
    views, else SIFT) ``| sift | orb | chessboard:CxR | aruco:DICT | apriltag:FAMILY | charuco:CxR:DICT``.
    ``matches``: a CSV path or ``Matches`` / (p0_px, p1_px[, ids]) raw pixels (skips detection).  ``roi``:
    (initial, goal), each (x, y, w, h) px or None; ``mask``: (initial, goal), each a path or a uint8 array
    (non-zero = use) or None.  ``points``: how many to plan for (None = all).
    ``homography_solution``: ``auto | 1 | 2``.  ``undistorted_output``: write plans in undistorted pixels.
    ``ransac_px``: inlier threshold (None = ``DEFAULT_RANSAC_PX``).  ``motion``: ``auto | all | moving``.
    ``probe``: a probe image (path or gray array): the probe route.  ``infinity_roi`` (x, y, w, h) px or
    ``infinity_mask`` (path or array) of the initial image: the infinity route.  ``strict``: refuse an estimate
    with warnings.  ``max_pixels``: images above it are refused before decoding (None = 100 megapixels).
    ``given``: the names of the options given explicitly (the CLI: not from their default).

    The constructor parses spellings (``roi="10,10,200,100"``, ``points="all"``) with the module's parsers and
    raises InputError (exit 3) on a bad value.
    """

    camera: Any = None
    focal: float | None = None
    principal_point: tuple[float, float] | None = None
    features: str = DEFAULT_FEATURES
    matches: Any = None
    roi: tuple[Any, Any] = (None, None)
    mask: tuple[Any, Any] = (None, None)
    points: int | None = DEFAULT_POINTS
    homography_solution: str = "auto"
    undistorted_output: bool = False
    ransac_px: float | None = None
    motion: str = "auto"
    probe: Any = None
    infinity_roi: tuple[float, float, float, float] | None = None
    infinity_mask: Any = None
    strict: bool = False
    max_pixels: int | None = None
    given: frozenset = frozenset()

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen)
        set_("focal", _positive("--focal", self.focal))
        set_("principal_point", parse_principal_point(self.principal_point))
        set_("features", self.features if self.features == DEFAULT_FEATURES else parse_features(self.features))
        set_("roi", tuple(parse_roi(r) for r in _per_image(self.roi)))
        set_("mask", _per_image(self.mask))
        set_("points", parse_points(self.points))
        set_("homography_solution", _homography_solution(self.homography_solution))
        set_("undistorted_output", bool(self.undistorted_output))
        set_("ransac_px", _positive("--ransac-px", self.ransac_px))
        set_("motion", _motion(self.motion))
        set_("infinity_roi", parse_infinity_roi(self.infinity_roi))
        set_("strict", bool(self.strict))
        set_("max_pixels", _positive("--max-pixels", self.max_pixels, integer=True))
        set_("given", frozenset(self.given))
        unknown = self.given - set(ESTIMATION_OPTION_NAMES) - {"max_pixels"}
        if unknown:
            raise ValueError(f"EstimationOptions.given names unknown options {sorted(unknown)}")

    @property
    def far_given(self) -> bool:
        """A far region (``infinity_roi`` or ``infinity_mask``): the infinity route."""
        return self.infinity_roi is not None or self.infinity_mask is not None

    @property
    def estimation_given(self) -> tuple[str, ...]:
        """The estimation options given explicitly (not ``max_pixels``, an input limit), in CLI order."""
        return tuple(n for n in ESTIMATION_OPTION_NAMES if n in self.given)

    def replace(self, **changes: Any) -> "EstimationOptions":
        """A copy with ``changes`` (e.g. the files read: ``camera`` a CameraModel, ``mask`` arrays)."""
        return dataclasses.replace(self, **changes)

    def as_kwargs(self) -> dict[str, Any]:
        """The options as the CLI passed them before the bundle (``points`` ``"12"``, ``roi`` ``("X,Y,W,H",)``):
        the keywords of the old ``geometry_from_inputs(inputs, **options)`` (the batch's options fingerprint is
        over them).  Numbers are spelled shortest-exact (``10`` for 10.0)."""
        box = lambda r: ",".join(_num(v) for v in r)  # noqa: E731
        return {
            "camera": self.camera, "focal": self.focal,
            "principal_point": None if self.principal_point is None else box(self.principal_point),
            "features": self.features, "matches": self.matches, "roi": _spelled_pair(self.roi, box),
            "mask": _spelled_pair(self.mask, lambda m: m), "points": "all" if self.points is None else str(self.points),
            "homography_solution": self.homography_solution, "undistorted_output": self.undistorted_output,
            "ransac_px": self.ransac_px, "motion": self.motion, "probe": self.probe,
            "infinity_roi": None if self.infinity_roi is None else box(self.infinity_roi),
            "infinity_mask": self.infinity_mask, "strict": self.strict, "max_pixels": self.max_pixels,
        }


@dataclass(frozen=True)
class FrameSelection:
    """Which frames of a bag (``--topic``, ``--initial-index``, ...; ``ibvsplan.io.bags.read_image_pair``).

    Indices count on the topic (inside ``frames``), 0-based, negative from the end (None: the initial frame 0,
    the goal frame -1); times are seconds after the topic's first message (or absolute stamps >= 1e9 s) and win
    over the indices; ``frames`` (start, stop) restricts the topic (slice semantics); ``probe_index`` /
    ``probe_time`` pick a translation-probe frame (the probe route).  ``given``: the options given explicitly."""

    topic: str | None = None
    initial_index: int | None = None
    goal_index: int | None = None
    initial_time: float | None = None
    goal_time: float | None = None
    frames: tuple[int | None, int | None] | None = None
    probe_index: int | None = None
    probe_time: float | None = None
    given: frozenset = frozenset()

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen)
        for name in ("initial_index", "goal_index", "probe_index", "initial_time", "goal_time", "probe_time"):
            v = getattr(self, name)
            if v is None:
                continue
            try:  # (a time that is not finite is the bag reader's error, with the bag named)
                x = int(v) if name.endswith("index") else float(v)
            except (TypeError, ValueError):
                x = None
            if x is None or isinstance(v, bool) or (name.endswith("index") and x != v):
                raise InputError(f"bad --{name.replace('_', '-')} {v!r}",
                                 hint="give an integer frame index" if name.endswith("index") else "give seconds")
            set_(name, x)
        set_("frames", parse_frames(self.frames))
        set_("given", frozenset(self.given))

    @property
    def probe_given(self) -> bool:
        return self.probe_index is not None or self.probe_time is not None

    def bag_kwargs(self) -> dict[str, Any]:
        """The keywords of ``ibvsplan.io.bags.read_image_pair`` that are set (None ones are left to its defaults)."""
        return {k: getattr(self, k) for k in BAG_OPTION_NAMES if getattr(self, k) is not None}

    def as_kwargs(self) -> dict[str, Any]:
        """Every bag option as the CLI passed it before the bundle (``frames`` ``"START:STOP"``)."""
        d = {k: getattr(self, k) for k in BAG_OPTION_NAMES}
        if self.frames is not None:
            d["frames"] = ":".join("" if v is None else str(v) for v in self.frames)
        return d


@dataclass(frozen=True)
class PlanRequest:
    """The planning options and outputs of one plan (``ibvsplan plan``; ``batch`` per bag).

    ``algorithm``: one of :data:`ALGORITHM_NAMES`; ``samples``: tau samples (>= 2); ``margin``: a
    ``ibvsplan.types.Margins`` or None (:data:`DEFAULT_MARGIN_PX` per side); ``duration``: seconds (a timed plan)
    or None; ``select_point``: algorithm b's point (index or id) or None.  Outputs: ``output`` (``*.csv``,
    ``*.yaml`` or ``-``), ``normalized`` (x, y columns), ``camera_path`` (TUM file), ``write_bag`` (bag path);
    None = not written (``batch`` derives them per bag).  ``force``: an existing ``write_bag`` that ibvsplan wrote
    is replaced (``ibvsplan.outputs``; without it an existing bag is refused).  ``given``: the options given
    explicitly."""

    algorithm: str = DEFAULT_ALGORITHM
    samples: int = DEFAULT_SAMPLES
    margin: Any = None
    duration: float | None = None
    select_point: str | None = None
    normalized: bool = False
    camera_path: str | None = None
    write_bag: str | None = None
    output: str | None = None
    force: bool = False
    given: frozenset = frozenset()

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen)
        if self.algorithm not in ALGORITHM_NAMES:
            raise UsageError(f"unknown algorithm {self.algorithm!r}", hint="choose one of " + ", ".join(ALGORITHM_NAMES))
        if isinstance(self.samples, bool) or not isinstance(self.samples, numbers.Integral) or self.samples < 2:
            raise UsageError(f"bad --samples {self.samples!r}", hint="give an integer >= 2")
        set_("samples", int(self.samples))
        set_("margin", parse_margin(self.margin))
        set_("duration", _positive("--duration", self.duration))
        set_("select_point", None if self.select_point is None else str(self.select_point))
        set_("normalized", bool(self.normalized))
        set_("force", bool(self.force))
        set_("given", frozenset(self.given))

    def planner_kwargs(self) -> dict[str, Any]:
        """The keywords of ``ibvsplan.core.planner.plan`` (typed)."""
        return {"algorithm": self.algorithm, "samples": self.samples, "margin": self.margin,
                "duration": self.duration, "select_point": self.select_point}

    def as_kwargs(self, given_only: bool = False) -> dict[str, Any]:
        """The planning options as the CLI passed them before the bundle (``margin`` ``"100,100,100,50"``), all of
        them or only the ``given`` ones (``batch``: its options fingerprint is over those)."""
        m = self.margin
        margin = None if m is None else (_num(m.left) if len(set(m.as_tuple())) == 1
                                         else ",".join(_num(v) for v in m.as_tuple()))
        d = {**self.planner_kwargs(), "margin": margin}
        return {k: v for k, v in d.items() if k in self.given} if given_only else d


# ------------------------------------------------------------------------------------------ usage checks
def check_usage(opts: EstimationOptions, frames: FrameSelection, *, bag: bool) -> None:
    """Usage errors (exit 2) between the estimation and bag options, before any file is read.

    ``bag``: the input is a bag; the bag options (``--topic``, ``--initial-index``, ...) need one.  ``--probe``
    is an image (bags take ``--probe-index`` / ``--probe-time``, images do not); the probe and the points at
    infinity are two routes (give one); one far region (``--infinity-roi`` or ``--infinity-mask``); with far
    points the camera moves in a static world (``--motion moving`` does not apply); ``--homography-solution``
    belongs to the calibrated route."""
    if opts.probe is not None and bag:
        raise UsageError("--probe names a probe image, and the input is a bag",
                         hint="take the bag's probe frame with --probe-index I or --probe-time S")
    if frames.probe_given and not bag:
        raise UsageError("--probe-index / --probe-time pick a bag's probe frame, and the inputs are images",
                         hint="give the probe image with --probe PROBE")
    given = [n for n in BAG_OPTION_NAMES if n not in ("probe_index", "probe_time") and getattr(frames, n) is not None]
    if given and not bag:  # silently ignored, they would plan for other frames than the user asked for
        names = ", ".join("--" + n.replace("_", "-") for n in given)
        raise UsageError(f"{names}: bag option(s) (they pick frames of a bag), and the inputs are two images",
                         hint="drop the bag option(s), or give one bag as INPUT")
    probe = opts.probe is not None or frames.probe_given
    if opts.infinity_roi is not None and opts.infinity_mask is not None:
        raise UsageError("both --infinity-roi and --infinity-mask given", hint="give one far region")
    if probe and opts.far_given:
        raise UsageError("the translation probe and the points at infinity are two routes to G: give one",
                         hint="drop --infinity-roi/--infinity-mask, or the probe option")
    if opts.far_given and opts.motion == "moving":
        raise UsageError("--motion moving does not apply with points at infinity (the far structure is the static "
                         "world the camera moves in)", hint="drop --motion moving (auto and all fit one motion)")
    if (probe or opts.far_given) and opts.homography_solution != "auto":
        raise UsageError("--homography-solution applies to the calibrated two-view route, not to the probe or "
                         "the points at infinity", hint="drop --homography-solution")


def options_from_kwargs(options: Mapping[str, Any]) -> tuple[EstimationOptions, FrameSelection]:
    """The bundles from the keywords of the old ``geometry_from_inputs(inputs, **options)`` (the CLI's option names;
    a None value means the default).  TypeError for an unknown keyword with a value."""
    est_names = set(ESTIMATION_OPTION_NAMES) | {"max_pixels"}
    unknown = [k for k, v in options.items() if k not in est_names and k not in BAG_OPTION_NAMES and v is not None]
    if unknown:
        raise TypeError(f"geometry_from_inputs got unexpected option(s) {unknown}")
    est = EstimationOptions(**{k: v for k, v in options.items() if k in est_names and v is not None})
    bag = {k: v for k, v in options.items() if k in BAG_OPTION_NAMES and v is not None}
    default = EstimationOptions()
    given = {k for k in est_names if not _same(getattr(est, k), getattr(default, k))}
    return est.replace(given=frozenset(given)), FrameSelection(**bag, given=frozenset(bag))


def _same(v, default) -> bool:
    """``v`` equals the default (arrays never do: an array was given)."""
    if isinstance(v, tuple):
        return isinstance(default, tuple) and len(v) == len(default) and all(_same(a, b) for a, b in zip(v, default))
    if hasattr(v, "shape") or hasattr(default, "shape"):
        return False
    try:
        return bool(v == default)
    except Exception:  # noqa: BLE001 - an object that does not compare: given
        return False
