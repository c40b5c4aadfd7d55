"""``ibvsplan demo``: the paper-replica scene through every algorithm (the README's main-job command)."""

from __future__ import annotations

import click

from ._common import info, run, warn


@click.command("demo")
@click.option("--out", "out_dir", default="demo_out", show_default=True, type=click.Path(file_okay=False),
              help="Directory for geometry.yaml, plan_<algorithm>.csv/.yaml/.png, comparison.png and camera_paths.png (created if missing).")
@click.option("--samples", "-n", type=click.IntRange(min=2), default=101, show_default=True, help="tau samples per plan.")
def demo(out_dir, samples):
    """Run the paper-replica scene (26.9 cm, 134 deg, FOV reduced by 100/100/100/50 px)
    through algorithms a, b, c and cmin, write their plans and pictures (image paths per
    algorithm, all four side by side with their camera paths) and print a comparison table
    (camera numbers use the scene's known K and metric depths, zeta = 1).

    \b
    Example:
      ibvsplan demo --out demo_out
    """

    def work():
        from ibvsplan.demo import run_demo

        res = run_demo(out_dir, samples=samples)
        sc = res["scene"]
        info(f"demo: scene {sc.name}, {sc.distance_m * 100:.1f} cm, {sc.rotation_deg:.1f} deg, "
             f"margins {sc.margins.as_tuple()} px; wrote {len(res['files'])} files to {out_dir}")
        for name, p in res["plans"].items():
            for w in p.warnings:
                warn(f"{name}: {w}")
        click.echo(res["table"], nl=False)

    run(work)
