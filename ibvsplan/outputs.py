"""The one plan -> files flow: a geometry and a :class:`~ibvsplan.options.PlanRequest` -> the plan and its files.

``ibvsplan plan`` and ``ibvsplan batch`` (per bag) both call :func:`plan_outputs`; the rules of the flow are
written here once:

0. **Every output checked before the work** (:func:`output_set`): its folder exists and is writable, no two
   outputs name one file, a plan file has a known suffix, a file output is not a folder, and an existing bag
   at ``write_bag`` is refused unless ``request.force`` -- and even then unless it is a bag that ibvsplan
   wrote (``ibvsplan.io.bag_writer.not_written_by_ibvsplan``: a folder holding anything else is never removed).
1. **K first.**  ``--normalized`` and ``--camera-path`` need the camera intrinsics
   (:func:`ibvsplan.core.kinematics.known_K`): a geometry without them (or with the coarse guess only) fails
   before the planning.
2. **The plan.**  :func:`ibvsplan.core.planner.plan` with the request's planning options, accelerations too
   when a bag is written (its JointTrajectory carries them).
3. **Normalised coordinates** ``x, y = K^-1 [u, v, 1]`` of the *undistorted* pixels the plan was made in,
   before any re-distortion.
4. **The record** (batch): the report's warnings and the batch's info entries join the plan (its files
   carry them).
5. **Output pixels** (:func:`ibvsplan.core.pixels.plan_to_output_pixels`): raw pixels unless the geometry
   asks for undistorted ones; the plan files and the bag hold these, and the clearance reported is theirs.
   The camera path comes from the planned (undistorted) plan: the poses do not depend on the lens.
6. **All new or all old** (:class:`ibvsplan.io.atomic.OutputSet`): every file is written to a temporary
   beside its target first -- the plan file (``request.output``), the TUM camera path, the bag (stamped with
   the goal frame's bag time: the report's ``bag`` record, or the one a geometry file was estimated from),
   the ``also`` plan files -- and only when all of them are complete are they renamed over their targets,
   in that order, SIGTERM and Ctrl-C held meanwhile: a failure anywhere changes none of them.  The batch
   puts its YAML plan, the file holding its options fingerprint, in ``also``: renamed last, so that even a
   crash inside the renames leaves it stale and the next batch redoes the bag instead of skipping it.

Imports nothing heavy at import time (``plan --geometry`` must not load cv2, pycolmap, scipy.optimize or
rosbags; the bag writer is imported only when a bag is written).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from .errors import InputError
from .io.atomic import OutputSet
from .options import PlanRequest
from .types import Geometry, Plan

if TYPE_CHECKING:  # pragma: no cover
    from .estimation.report import EstimationReport

__all__ = ["PlanRecord", "PlanOutputs", "plan_outputs", "output_set", "needs_K"]


@dataclass(frozen=True)
class PlanRecord:
    """What a plan's files record beyond the plan itself (``batch``): ``info`` entries added to the plan's
    ``info`` (the options fingerprint, the inliers), and ``warnings`` put before the planner's own (the
    estimation's, which ``plan`` prints instead; those the plan has already are not repeated)."""

    info: Mapping[str, Any] = field(default_factory=dict)
    warnings: Sequence[str] = ()


@dataclass(frozen=True)
class PlanOutputs:
    """The result of :func:`plan_outputs`.

    ``plan``: the plan as written (output pixels, rule 5; its ``warnings`` and clearance are what to report);
    ``planned``: the plan in the planner's pixels (undistorted with a lens), with ``xy_n`` when normalised;
    ``K``: the intrinsics (3, 3) used for ``--normalized`` / ``--camera-path``, else None; ``written``: the
    paths written, in the order they were renamed into place."""

    plan: Plan
    planned: Plan
    K: "np.ndarray | None"
    written: tuple[str, ...]


def needs_K(request: PlanRequest) -> str | None:
    """The option of ``request`` that needs K (``--normalized`` before ``--camera-path``), or None."""
    return "--normalized" if request.normalized else "--camera-path" if request.camera_path else None


def output_set(request: PlanRequest, also: Sequence[str] = ()) -> OutputSet:
    """The outputs of ``request`` (and the ``also`` plan files) as an :class:`~ibvsplan.io.atomic.OutputSet`, every
    path checked (rule 0; nothing is touched): call it before the work to fail before it.  InputError (exit 3)."""
    from .io.plan_file import plan_format

    outs = OutputSet()
    if request.output is not None:
        plan_format(request.output)
        outs.add(request.output, "-o")
    if request.camera_path:
        outs.add(request.camera_path, "--camera-path")
    if request.write_bag:
        outs.add(request.write_bag, "--write-bag", tree=True, guard=_bag_guard(request.force))
    for path in also:
        plan_format(path)
        outs.add(path, "-o")
    return outs


def _bag_guard(force: bool) -> Callable[[Path], None]:
    """The check of an existing ``--write-bag`` path (rule 0): refused without ``force``, and with it unless
    ibvsplan wrote it."""

    def guard(path: Path) -> None:
        if not force:
            raise InputError("--write-bag: the bag exists already (a new bag is written)", where=str(path),
                             hint="give --force to replace a bag that ibvsplan wrote, or choose another name")
        from .io.bag_writer import not_written_by_ibvsplan

        why = not_written_by_ibvsplan(path)
        if why is not None:
            raise InputError(f"--write-bag: not replaced, not a bag that ibvsplan wrote ({why})", where=str(path),
                             hint="remove or rename it yourself, or choose another name")

    return guard


def plan_outputs(geometry: Geometry, request: PlanRequest, *, report: "EstimationReport | None" = None,
                 also: Sequence[str] = (), bag_copy_of: str | None = None,
                 record: PlanRecord | None = None) -> PlanOutputs:
    """Plan ``geometry`` as ``request`` asks and write its files (module doc: the rules and their order).

    ``report``: the estimation's report when the geometry was just estimated (its ``bag`` record stamps the
    bag; else the geometry file's ``estimation.bag``).  ``also``: more plan files (``*.csv`` / ``*.yaml``),
    renamed last.  ``bag_copy_of``: the bag ``request.write_bag`` is a copy of this input bag with the plan
    added (``batch``), not a bag of the plan alone (``plan``).  ``record``: what the files record beyond the
    plan (:class:`PlanRecord`).  Raises the ``ibvsplan.errors`` of the checks, the planner and the writers;
    the outputs are then as they were.
    """
    from .core.planner import plan as make_plan

    outs = output_set(request, also)
    need = needs_K(request)
    K = _known_K(geometry, need) if need else None
    planned = make_plan(geometry, **request.planner_kwargs(), derivatives=2 if request.write_bag else 1)
    if request.normalized:
        from .core.kinematics import with_normalized

        planned = with_normalized(planned, K)  # of the undistorted pixels, before any re-distortion below
    if record is not None:
        planned = _recorded(planned, record)
    from .core.pixels import plan_to_output_pixels

    out = plan_to_output_pixels(planned, geometry)
    with outs:
        written = _stage_files(outs, out, planned, K, request, also, _goal_stamp_ns(geometry, report), bag_copy_of)
        outs.commit()
    return PlanOutputs(plan=out, planned=planned, K=K, written=written)


def _known_K(geometry: Geometry, need: str) -> np.ndarray:
    from .core.kinematics import known_K

    return known_K(geometry, need)


def _recorded(plan: Plan, record: PlanRecord) -> Plan:
    """``plan`` with ``record``'s warnings first (those not already in it) and its info entries added."""
    extra = tuple(w for w in record.warnings if w not in plan.warnings)
    return dataclasses.replace(plan, warnings=extra + tuple(plan.warnings), info={**plan.info, **record.info})


def _goal_stamp_ns(geometry: Geometry, report: "EstimationReport | None") -> int | None:
    """The goal frame's bag time (ns): the bag just estimated, or the one a geometry file was estimated from."""
    from .estimation.report import BagFrames

    frames = report.bag if report is not None else BagFrames.from_meta(geometry.meta)
    return frames.goal_stamp_ns if frames else None


def _stage_files(outs: OutputSet, out: Plan, planned: Plan, K: "np.ndarray | None", request: PlanRequest,
                 also: Sequence[str], stamp_ns: int | None, bag_copy_of: str | None) -> tuple[str, ...]:
    """Write the files of rule 6 to their temporaries; returns their paths in the order of the renames."""
    from .io.plan_file import plan_text

    written: list[str] = []
    if request.output is not None:
        outs.put_text(request.output, plan_text(out, request.output))
        written.append(str(request.output))
    if request.camera_path:
        from .io.camera_path_file import camera_path_text

        outs.put_text(request.camera_path, camera_path_text(planned, K))
        written.append(str(request.camera_path))
    if request.write_bag:
        _stage_bag(outs, out, request.write_bag, stamp_ns, bag_copy_of)
        written.append(str(request.write_bag))
    for path in also:
        outs.put_text(path, plan_text(out, path))
        written.append(str(path))
    return tuple(written)


def _stage_bag(outs: OutputSet, out: Plan, target: str, stamp_ns: int | None, bag_copy_of: str | None) -> None:
    """The bag of ``out`` at ``target``'s temporary: a bag of the plan alone, or a copy of ``bag_copy_of`` with it."""
    from .io import bag_writer

    if bag_copy_of is not None:
        outs.put_written(target, lambda tmp: bag_writer.copy_bag_with_plan(bag_copy_of, tmp, out, stamp_ns=stamp_ns))
    else:
        kind = bag_writer.bag_kind(target)  # of the target (an existing mcap folder stays mcap), not of the temporary
        outs.put_written(target, lambda tmp: bag_writer.write_plan_bag(out, tmp, kind=kind, stamp_ns=stamp_ns))
