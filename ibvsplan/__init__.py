"""ibvsplan: calibration-free image-point path planning for image-based visual servoing.

Public API (imported lazily, so ``import ibvsplan`` is cheap)::

    import ibvsplan
    geom = ibvsplan.load_geometry("geometry.yaml")
    plan = ibvsplan.plan(geom, algorithm="cmin", samples=101, margin=20)
    ibvsplan.write_plan(plan, "plan.csv")

See README.md for conventions (frames, units, the scale zeta) and file formats.
"""

from __future__ import annotations

import importlib  # (no typing import: the console script imports this package first, keep it instant)

__version__ = "0.1.0"

_LAZY = {
    "Camera": "ibvsplan.types",
    "Geometry": "ibvsplan.types",
    "Plan": "ibvsplan.types",
    "FOV": "ibvsplan.types",
    "Margins": "ibvsplan.types",
    "load_geometry": "ibvsplan.io.geometry_file",
    "save_geometry": "ibvsplan.io.geometry_file",
    "plan": "ibvsplan.core.planner",
    "ALGORITHMS": "ibvsplan.core.algorithms",
    "write_plan": "ibvsplan.io.plan_file",
    "read_plan": "ibvsplan.io.plan_file",
    "IbvsplanError": "ibvsplan.errors",
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name: str) -> "Any":  # noqa: F821 - typing.Any
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ibvsplan' has no attribute {name!r}")
