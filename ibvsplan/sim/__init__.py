"""Closed-loop IBVS simulator (numpy/scipy only, no I/O).

* :mod:`ibvsplan.sim.camera`: simulated eye-in-hand pinhole camera, SE(3) helpers, worlds built from a
  synthetic scene or from a geometry file with K.
* :mod:`ibvsplan.sim.ibvs`: the classic IBVS law, plan tracking, the paper's Fig. 8 feasibility test, the
  no-plan baseline, summaries.
"""

from .camera import SimWorld, integrate_twist, se3_exp, world_from_geometry, world_from_scene
from .ibvs import (
    ControllerConfig,
    FeasibilityResult,
    Summary,
    Trajectory,
    baseline,
    feasibility_test,
    interaction_matrix,
    line_deviation,
    servo_to,
    summarize,
    track_plan,
)

__all__ = [
    "SimWorld", "integrate_twist", "se3_exp", "world_from_geometry", "world_from_scene",
    "ControllerConfig", "FeasibilityResult", "Summary", "Trajectory", "baseline", "feasibility_test",
    "interaction_matrix", "line_deviation", "servo_to", "summarize", "track_plan",
]
