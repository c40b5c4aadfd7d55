#!/usr/bin/env python3
"""Rewrite the README's sample log lines from a real run (``make readme-log``; deterministic).

    python docs/readme_log.py [--check] [--datasets DIR]

The block between ``<!-- readme-log -->`` and ``<!-- /readme-log -->`` in README.md shows what the Quick
start's commands print on stderr.  This runs those commands (:data:`COMMANDS`) on the sample data
(``datasets/``, made by ``make datasets``) in a temporary folder where ``datasets`` and ``out/`` are where
the Quick start has them, and writes the lines it picked into the block.  ``--check`` only compares (exit 1
when the README differs).  ``tests/test_quickstart.py`` compares the block with the Quick start's own run.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- readme-log -->", "<!-- /readme-log -->"

#: (command line as the Quick start writes it, the prefix of the stderr line to show)
COMMANDS = (
    ("ibvsplan estimate datasets/bags/synth_ros1.bag -o out/geometry.yaml", "estimate[datasets/bags/synth_ros1.bag]: "),
    ("ibvsplan estimate datasets/bags/synth_mcap -o out/mcap.yaml", "warning: estimate[datasets/bags/synth_mcap]: "),
    ("ibvsplan plan --geometry out/geometry.yaml --algorithm cmin --margin 15 --duration 10 -o out/plan.yaml",
     "plan[out/geometry.yaml]: "),
    ("ibvsplan plan --geometry missing.yaml -o out/missing.csv", "error: plan[missing.yaml]: "),
)


def run_lines(datasets: Path, exe: "str | None" = None) -> list[str]:
    """The stderr line of each command of :data:`COMMANDS`, run in a temporary folder with ``datasets``."""
    exe = exe or str(Path(sys.executable).with_name("ibvsplan"))
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "datasets").symlink_to(Path(datasets).resolve())
        (work / "out").mkdir()
        for cmd, prefix in COMMANDS:
            args = cmd.split()
            r = subprocess.run([exe, *args[1:]], cwd=work, capture_output=True, text=True, timeout=600,
                               env={**os.environ, "COLUMNS": "200"})
            picked = [ln for ln in r.stderr.splitlines() if ln.startswith(prefix)]
            if len(picked) != 1:
                raise SystemExit(f"{cmd}: expected one stderr line starting {prefix!r}, got:\n{r.stderr}")
            lines.append(picked[0])
    return lines


def block(readme: str) -> list[str]:
    """The lines inside the README's code block between the markers."""
    m = re.search(re.escape(BEGIN) + r"\n```\n(.*?)\n```\n" + re.escape(END), readme, re.S)
    if m is None:
        raise SystemExit(f"README.md has no {BEGIN} ... {END} code block")
    return m.group(1).split("\n")


def rewrite(readme: str, lines: list[str]) -> str:
    new = BEGIN + "\n```\n" + "\n".join(lines) + "\n```\n" + END
    return re.sub(re.escape(BEGIN) + r"\n```\n.*?\n```\n" + re.escape(END), lambda _: new, readme, count=1, flags=re.S)


def main(argv: "list[str] | None" = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--datasets", default=str(REPO / "datasets"), help="the sample data (make datasets)")
    ap.add_argument("--check", action="store_true", help="compare only: exit 1 when the README differs")
    a = ap.parse_args(argv)
    if not (Path(a.datasets) / "bags").is_dir():
        raise SystemExit(f"{a.datasets}/bags not found: run `make datasets` first")
    path = REPO / "README.md"
    text = path.read_text()
    lines = run_lines(Path(a.datasets))
    if a.check:
        if block(text) != lines:
            print("README.md's sample log lines differ from a real run:", *lines, sep="\n", file=sys.stderr)
            return 1
        return 0
    path.write_text(rewrite(text, lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
