"""The one plan -> files flow: a geometry and a :class:`~ibvsplan.options.PlanRequest` -> the plan and its files.

``ibvsplan plan`` and ``ibvsplan batch`` (per bag) both call :func:`plan_outputs`; the rules of the flow are
written here once:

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
6. **The files**, in this order: the plan file (``request.output``), the TUM camera path, the bag (stamped with
   the goal frame's bag time: the report's ``bag`` record, or the one a geometry file was estimated from),
   then the ``also`` plan files -- the batch puts its YAML plan there, the file holding its options
   fingerprint: a failure part way leaves it stale, so the next batch redoes the bag instead of skipping it.

Imports nothing heavy at import time (``plan --geometry`` must not load cv2, pycolmap, scipy.optimize or
rosbags; the bag writer is imported only when a bag is written).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .options import PlanRequest
from .types import Geometry, Plan

if TYPE_CHECKING:  # pragma: no cover
    from .estimation.report import EstimationReport

__all__ = ["PlanRecord", "PlanOutputs", "plan_outputs", "needs_K"]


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
    paths written, in the order they were written."""

    plan: Plan
    planned: Plan
    K: "np.ndarray | None"
    written: tuple[str, ...]


def needs_K(request: PlanRequest) -> str | None:
    """The option of ``request`` that needs K (``--normalized`` before ``--camera-path``), or None."""
    return "--normalized" if request.normalized else "--camera-path" if request.camera_path else None


def plan_outputs(geometry: Geometry, request: PlanRequest, *, report: "EstimationReport | None" = None,
                 also: Sequence[str] = (), bag_copy_of: str | None = None,
                 record: PlanRecord | None = None) -> PlanOutputs:
    """Plan ``geometry`` as ``request`` asks and write its files (module doc: the rules and their order).

    ``report``: the estimation's report when the geometry was just estimated (its ``bag`` record stamps the
    bag; else the geometry file's ``estimation.bag``).  ``also``: more plan files (``*.csv`` / ``*.yaml``),
    written last.  ``bag_copy_of``: the bag ``request.write_bag`` is a copy of this input bag with the plan
    added (``batch``), not a bag of the plan alone (``plan``).  ``record``: what the files record beyond the
    plan (:class:`PlanRecord`).  Raises the ``ibvsplan.errors`` of the planner and of the writers.
    """
    from .core.planner import plan as make_plan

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
    written = _write_files(out, planned, K, request, also, _goal_stamp_ns(geometry, report), bag_copy_of)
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


def _write_files(out: Plan, planned: Plan, K: "np.ndarray | None", request: PlanRequest, also: Sequence[str],
                 stamp_ns: int | None, bag_copy_of: str | None) -> tuple[str, ...]:
    """Write the files of rule 6 in its order; returns their paths."""
    from .io.plan_file import write_plan

    written: list[str] = []
    if request.output is not None:
        write_plan(out, request.output)
        written.append(str(request.output))
    if request.camera_path:
        from .io.camera_path_file import write_camera_path

        write_camera_path(planned, request.camera_path, K)
        written.append(str(request.camera_path))
    if request.write_bag:
        from .io import bag_writer

        if bag_copy_of is not None:
            bag_writer.copy_bag_with_plan(bag_copy_of, request.write_bag, out, stamp_ns=stamp_ns, overwrite=True)
        else:
            bag_writer.write_plan_bag(out, request.write_bag, stamp_ns=stamp_ns, overwrite=True)
        written.append(str(request.write_bag))
    for path in also:
        write_plan(out, path)
        written.append(str(path))
    return tuple(written)
