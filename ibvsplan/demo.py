"""``ibvsplan demo``: the paper-replica scene through every algorithm, plans on disk, a comparison table.

Library side of the command (the CLI is a thin layer).  The table function is reusable:
:func:`comparison_rows` gives the numbers, :func:`format_table` the text.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from .core.algorithms import ALGORITHMS
from .core.metrics import plan_metrics
from .core.planner import plan as make_plan
from .io.geometry_file import save_geometry
from .io.plan_file import write_plan
from .synthetic import Scene, paper_replica
from .types import Plan

__all__ = ["run_demo", "comparison_rows", "format_table", "TABLE_COLUMNS"]

#: (key, header, format) of the comparison table.
TABLE_COLUMNS = (
    ("algorithm", "algorithm", "{}"),
    ("visible", "visible", "{}"),
    ("min_clearance_px", "min clearance px", "{:.1f}"),
    ("max_image_step_px", "max image step px", "{:.1f}"),
    ("camera_max_deviation_cm", "camera max deviation cm", "{:.1f}"),
    ("camera_path_length_cm", "camera path length cm", "{:.1f}"),
)


def comparison_rows(plans: Sequence[Plan], K=None, zeta: float = 1.0) -> list[dict[str, Any]]:
    """One dict per plan: visible, min clearance, max image step and (with K) camera deviation/length in cm."""
    rows = []
    for p in plans:
        mtr = plan_metrics(p, K, zeta)
        row = {k: mtr[k] for k in ("algorithm", "visible", "min_clearance_px", "max_image_step_px")}
        if abs(row["min_clearance_px"]) < 0.05:
            row["min_clearance_px"] = 0.0  # -0.0 from touching the border
        if K is not None:
            row["camera_max_deviation_cm"] = 100.0 * mtr["camera_max_deviation_m"]
            row["camera_path_length_cm"] = 100.0 * mtr["camera_path_length_m"]
        rows.append(row)
    return rows


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """A fixed-width text table (columns present in the rows only)."""
    cols = [c for c in TABLE_COLUMNS if rows and c[0] in rows[0]]
    cells = [[h for _, h, _ in cols]]
    for r in rows:
        cells.append([("yes" if r[k] else "no") if k == "visible" else fmt.format(r[k]) for k, _, fmt in cols])
    widths = [max(len(row[j]) for row in cells) for j in range(len(cols))]
    lines = []
    for n, row in enumerate(cells):
        lines.append("  ".join(c.ljust(w) if j == 0 else c.rjust(w) for j, (c, w) in enumerate(zip(row, widths))))
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines) + "\n"


def run_demo(out_dir: "str | Path" = "demo_out", samples: int = 101, scene: Scene | None = None) -> dict[str, Any]:
    """Plan the paper replica with every algorithm; write DIR/geometry.yaml, DIR/plan_<alg>.csv/.yaml.

    Returns {"scene", "geometry", "plans" (name -> Plan), "rows", "table", "files"}.
    """
    from ibvsplan.io.atomic import ensure_dir

    out = ensure_dir(out_dir)
    scene = scene if scene is not None else paper_replica()
    geom = scene.geometry(zeta=1.0)
    files = [out / "geometry.yaml"]
    save_geometry(geom, files[0])
    plans: dict[str, Plan] = {}
    for name in ALGORITHMS:
        p = make_plan(geom, algorithm=name, samples=samples, margin=scene.margins)
        plans[name] = p
        for suffix in (".csv", ".yaml"):
            f = out / f"plan_{name}{suffix}"
            write_plan(p, f)
            files.append(f)
    rows = comparison_rows(list(plans.values()), K=scene.K, zeta=1.0)
    result = {"scene": scene, "geometry": geom, "plans": plans, "rows": rows, "table": format_table(rows), "files": files}
    # --- pictures (issue 5, viz stage): DIR/plan_<alg>.png + DIR/comparison.png ---------------------
    from .viz import demo_pictures

    result["files"] += demo_pictures(result, out)
    # --- end pictures --------------------------------------------------------------------------------
    return result
