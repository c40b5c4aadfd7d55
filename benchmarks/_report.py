"""Shared by the benchmark scripts: replace (or append) one ``## Title`` section of a markdown file."""

from __future__ import annotations

import re
from pathlib import Path


def write_section(path: Path, title: str, script: str, text: str) -> None:
    """Put ``text`` under ``## title`` in ``path`` (other sections untouched), with the command that made it."""
    section = f"## {title}\n\n`python benchmarks/{script} --write docs/benchmarks.md`\n\n" + text.rstrip("\n") + "\n"
    old = path.read_text() if path.exists() else "# Benchmarks\n"
    pat = re.compile(rf"^## {re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    new = pat.sub(lambda _m: section + "\n", old) if pat.search(old) else old.rstrip("\n") + "\n\n" + section
    path.write_text(new)
