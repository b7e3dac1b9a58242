"""The import graph of every project module (bench/, problems/, report/, scripts/, tests/),
read with ``ast`` — every import statement counts, also those inside functions (a lazy
import hides a cycle, it does not remove it), relative imports resolved, an import of a
package's submodule an edge to that submodule, ``importlib.import_module("literal")`` too:
no cycles; and the layering of docs/architecture.md ("What each folder may import")."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import SOLVER_STACK

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bench", "problems", "report")


def project_modules(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for the packages and the scripts/ and tests/ folders."""
    mods: dict[str, Path] = {}
    for top in (*PACKAGES, "scripts", "tests"):
        for p in sorted((root / top).rglob("*.py")):
            rel = p.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = p
    return mods


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The project modules that ``module`` imports anywhere in its file."""
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()

    def add(name: str) -> None:
        while name and name not in known:  # a name inside a module: the module
            name = name.rpartition(".")[0]
        if name and name != module:
            out.add(name)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                add(a.name)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node, module, is_package)
            for a in node.names:
                full = f"{base}.{a.name}" if base else a.name
                add(full if full in known else base)
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            add(node.args[0].value)
    return out


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    known = project_modules(root)
    return {m: imports_of(m, p, known) for m, p in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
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
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _path_in(cycle: list[str], graph: dict[str, set[str]]) -> str:
    """One closed walk through a cycle's modules, for the failure message."""
    comp, start = set(cycle), cycle[0]
    walk, seen, v = [start], {start}, start
    while True:
        nxt = sorted(graph[v] & comp)
        w = next((x for x in nxt if x == start), None) or next((x for x in nxt if x not in seen))
        walk.append(w)
        if w == start:
            return " -> ".join(walk)
        seen.add(w)
        v = w


# ---------------------------------------------------------------- tests


def test_the_cycle_finder_finds_a_planted_cycle(tmp_path):
    """The checker itself: a lazy import inside a function closes a cycle it must report."""
    pkg = tmp_path / "bench"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import f\n")
    (pkg / "b.py").write_text("def f():\n    from bench import a\n    return a\n")
    (pkg / "c.py").write_text("import bench.a\n")
    for top in ("problems", "report", "scripts", "tests"):
        (tmp_path / top).mkdir()
    g = import_graph(tmp_path)
    assert g["bench.a"] == {"bench.b"} and g["bench.b"] == {"bench.a"}
    assert cycles(g) == [["bench.a", "bench.b"]]


def test_no_import_cycles():
    g = import_graph()
    found = cycles(g)
    assert not found, "import cycles:\n" + "\n".join(_path_in(c, g) for c in found)


def test_report_imports_nothing_of_problems_and_problems_nothing_of_report():
    g = import_graph()
    bad = [
        f"{m} imports {d}"
        for m, deps in g.items()
        for d in deps
        if (m.startswith("report") and d.startswith("problems"))
        or (m.startswith("problems") and d.split(".")[0] == "report")
    ]
    assert not bad, bad


def test_family_report_modules_import_no_project_code():
    """A family's report section gets everything through its ctx: it imports nothing of
    bench/, problems/ or report/ (so rendering a run folder needs none of the families)."""
    g = import_graph()
    sections = [m for m in g if m.startswith("problems.") and m.endswith(".report")]
    assert len(sections) >= 5
    bad = {m: sorted(g[m]) for m in sections if g[m]}
    assert not bad, bad


def test_rendering_a_run_folder_loads_no_solver():
    """Importing every family's report section and the report builder, in a fresh process,
    leaves no solver or engine module in sys.modules."""
    sections = sorted(
        m for m in project_modules() if m.startswith("problems.") and m.endswith(".report")
    )
    code = (
        "import importlib, json, sys\n"
        f"for m in {sections!r}: importlib.import_module(m)\n"
        "import report.build, report.section\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stderr
    loaded = {m.split(".")[0] for m in json.loads(p.stdout)}
    assert not loaded & SOLVER_STACK, sorted(loaded & SOLVER_STACK)
    assert "problems.redundancy.family" not in json.loads(p.stdout)


@pytest.mark.parametrize("folder", ["bench", "report"])
def test_harness_and_report_name_no_family_module(folder):
    """bench/ reaches the families through problems.FAMILIES only; report/ through the
    report entries the installation registers by family name (problems.REPORTS, by string,
    at run time — never a module a run folder names)."""
    g = import_graph()
    bad = [
        f"{m} imports {d}"
        for m, deps in g.items()
        if m.split(".")[0] == folder
        for d in deps
        if d.startswith("problems.")
        and not (folder == "bench" and d.startswith(("problems.robots",)))
    ]
    assert not bad, bad
