"""No import circles between the modules of ibvsplan/ and cli/ (issue 18).

Every ``import`` and ``from ... import`` of every module is read from its syntax tree, those inside functions
included (a circle closed at call time is still a circle: the modules cannot be understood, tested or moved
one without the other).  An import of a package's name that is a submodule (``from . import twoview``) is an
edge to that submodule; the implicit import of a parent package's ``__init__`` is not counted.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: installed package name -> source folder (pyproject.toml: package-dir)
ROOTS = {"ibvsplan": REPO / "ibvsplan", "ibvsplan.cli": REPO / "cli"}

#: circles owned by other work (issue 18), each to be removed from here when it is gone: the list is meant to be
#: emptied, and a circle not listed fails the test
KNOWN_CYCLES: set[frozenset[str]] = {
    # the planner's registry: core/algorithms/__init__.py holds the contract (PlanContext, AlgorithmResult, ...) and
    # imports a, b, c, cmin, which import the contract from it (the pattern estimation/registry.py removed for the
    # two-view routes); to empty it: the contract into its own module, e.g. core/algorithms/base.py
    frozenset({"ibvsplan.core.algorithms", "ibvsplan.core.algorithms.a", "ibvsplan.core.algorithms.b",
               "ibvsplan.core.algorithms.c", "ibvsplan.core.algorithms.cmin"}),
}


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg, root in ROOTS.items():
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            mods[".".join([pkg, *parts])] = path
    return mods


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """The modules of ``mods`` that module ``name`` (file ``path``) imports anywhere in its body."""
    package = name if _is_package(path) else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                base_name = ".".join(base + ([node.module] if node.module else []))
            else:
                base_name = node.module or ""
            # `from pkg import sub`: the submodule when there is one, else the module itself
            targets = [f"{base_name}.{a.name}" if f"{base_name}.{a.name}" in mods else base_name for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in mods:  # `import ibvsplan.io.bags.open` -> the longest module prefix
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(name, path, mods) for name, path in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[frozenset[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_imports_inside_functions():
    """The walker itself: a function-level import is an edge, a relative ``from . import x`` names the submodule."""
    g = import_graph()
    assert "ibvsplan.estimation.routes" in g["ibvsplan.pipeline"]  # imported inside the stage functions
    assert {"ibvsplan.estimation.probe", "ibvsplan.estimation.infinity", "ibvsplan.estimation.twoview"} <= \
        g["ibvsplan.estimation.routes"]
    assert "ibvsplan.cli._common" in g["ibvsplan.cli.plan"]
    # planted: a circle through a function-level import is found
    planted = {**g, "ibvsplan.errors": g["ibvsplan.errors"] | {"ibvsplan.pipeline"}}
    assert any("ibvsplan.errors" in c for c in _cycles(planted))


def test_no_import_cycles():
    cycles = _cycles(import_graph())
    new = [sorted(c) for c in cycles if c not in KNOWN_CYCLES]
    assert not new, f"import circles: {new}"


def test_the_known_cycles_still_exist():
    """An allow-listed circle that is gone must leave the list (so that it cannot come back unnoticed)."""
    cycles = set(_cycles(import_graph()))
    gone = [sorted(c) for c in KNOWN_CYCLES if c not in cycles]
    assert not gone, f"remove from KNOWN_CYCLES: {gone}"


def test_the_two_view_registry_imports_no_route():
    g = import_graph()
    routes = {"ibvsplan.estimation.twoview", "ibvsplan.estimation.probe", "ibvsplan.estimation.infinity",
              "ibvsplan.estimation.target_pose"}
    assert not g["ibvsplan.estimation.registry"] & routes
    assert not g["ibvsplan.estimation.geometry"]  # the leaf helpers import nothing of ibvsplan


def test_an_estimate_imports_only_its_route():
    """Start-up (issue 19): the routes' modules are imported when a route is asked for, not all of them."""
    import subprocess
    import sys

    code = ("import sys; from ibvsplan.estimation import routes; assert routes.route_needs_K('essential'); "
            "print(sorted(m.rsplit('.', 1)[1] for m in sys.modules if m.rsplit('.', 1)[-1] in ('probe', 'infinity', "
            "'twoview', 'target_pose'))); assert not routes.route_needs_K('probe'); routes.load('nope'); "
            "print(sorted(routes.TWO_VIEW_ROUTES))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["['twoview']", "['essential', 'infinity', 'probe', 'target']"]
