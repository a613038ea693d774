"""The import graph of the packages, read statically from their source: no cycle, and the layers import
downwards only: flexsuite <- agents <- analysis <- benchmarks (flexsuite imports none of the others, agents
neither analysis nor benchmarks, analysis not benchmarks). The tests are exempt.

Every import statement counts, at module level or inside a function, a method or an ``if TYPE_CHECKING:``
block alike: an import deferred into a function still makes the two modules depend on each other (it only
moves the failure from import time to call time), and it is how cycles hide. An import of ``a.b.c`` (or
``from a.b import c`` where ``c`` is a module) is an edge to ``a.b.c`` only, not to the packages ``a`` and
``a.b`` that Python initialises first: a package's ``__init__`` that re-exports its submodules would
otherwise be a cycle with each of them, and that is how a package presents its API (grimp and import-linter
count edges the same way). A computed import (``importlib.import_module(name)``, ``__import__``) would hide
an edge from this reading, so one that is not a string literal is refused.
"""

from __future__ import annotations

import ast
import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Lowest first: a module may import its own layer and the layers before it, never one after it.
LAYERS = ("flexsuite", "agents", "analysis", "benchmarks")
DYNAMIC_IMPORTS = ("import_module", "__import__")


@dataclasses.dataclass(frozen=True)
class Edge:
    """`importer` imports `imported` (dotted module names) at line `line` of `path`."""

    importer: str
    imported: str
    path: Path
    line: int

    def __str__(self) -> str:
        where = self.path.relative_to(ROOT) if self.path.is_relative_to(ROOT) else self.path
        return f"{self.importer} -> {self.imported} ({where}:{self.line})"


def modules(root: Path, packages: Sequence[str]) -> dict[str, Path]:
    """Every module of `packages` under `root`: dotted name -> file (a package is its ``__init__.py``)."""
    found = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _absolute(importer: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute name a (possibly relative) ``from ... import`` refers to."""
    if level == 0:
        return module or ""
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    if level - 1 > len(base) - 1:
        raise ValueError(f"{importer}: a relative import beyond the top-level package")
    base = base[: len(base) - (level - 1)]
    return ".".join([*base, module] if module else base)


def imports_of(name: str, path: Path, known: Iterable[str]) -> list[Edge]:
    """The imports of module `name` (file `path`) anywhere in its source, as edges; ``from x import y`` is an
    edge to ``x.y`` where that is a module of `known`, else to ``x``. ValueError for a computed import."""
    known = set(known)
    is_package = path.name == "__init__.py"
    edges = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            edges += [Edge(name, alias.name, path, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(name, is_package, node.level, node.module)
            for alias in node.names:
                target = f"{base}.{alias.name}"
                edges.append(Edge(name, target if target in known else base, path, node.lineno))
        elif isinstance(node, ast.Call) and _called_name(node.func) in DYNAMIC_IMPORTS:
            argument = node.args[0] if node.args else None
            if not (isinstance(argument, ast.Constant) and isinstance(argument.value, str)):
                raise ValueError(f"{path}:{node.lineno}: a computed import the import graph cannot read; import the "
                                 "module by its name")
            edges.append(Edge(name, argument.value, path, node.lineno))
    return edges


def _called_name(func: ast.expr) -> str | None:
    if isinstance(func, ast.Name):
        return func.id
    return func.attr if isinstance(func, ast.Attribute) else None


def import_graph(root: Path, packages: Sequence[str]) -> dict[str, list[Edge]]:
    """Module -> its edges to modules of `packages` (imports of anything else are left out)."""
    found = modules(root, packages)
    graph = {}
    for name, path in found.items():
        graph[name] = [e for e in imports_of(name, path, found) if e.imported.split(".")[0] in packages
                       and e.imported != name]
    return graph


def cycles(graph: Mapping[str, Sequence[Edge]]) -> list[list[Edge]]:
    """One cycle (its edges, in order) per strongly connected group of two or more modules, by Tarjan's
    algorithm; [] when the graph has none. Edges to modules outside the graph are ignored."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[set[str]] = []

    def visit(v: str) -> None:  # recursion depth is bounded by the number of modules (about a hundred)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for edge in graph[v]:
            w = edge.imported
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.add(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(group)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_a_cycle_through(graph, group) for group in groups]


def _a_cycle_through(graph: Mapping[str, Sequence[Edge]], group: set[str]) -> list[Edge]:
    """A shortest cycle within `group` (a strongly connected set) through its first module, by breadth-first
    search back to it."""
    start = min(group)
    came_by: dict[str, Edge] = {}
    frontier = [start]
    while frontier:
        following = []
        for v in frontier:
            for edge in graph[v]:
                w = edge.imported
                if w == start:
                    path = [edge]
                    while path[0].importer != start:
                        path.insert(0, came_by[path[0].importer])
                    return path
                if w in group and w not in came_by:
                    came_by[w] = edge
                    following.append(w)
        frontier = following
    raise AssertionError(f"{sorted(group)} is not strongly connected")


def upward_edges(graph: Mapping[str, Sequence[Edge]], layers: Sequence[str]) -> list[Edge]:
    """The edges from a module of one layer (top-level package) to a module of a later one."""
    rank = {layer: i for i, layer in enumerate(layers)}
    return [e for edges in graph.values() for e in edges
            if rank[e.imported.split(".")[0]] > rank[e.importer.split(".")[0]]]


def _describe(found: Iterable[Sequence[Edge]]) -> str:
    return "\n".join("  " + "; ".join(map(str, edges)) for edges in found)


@pytest.fixture(scope="module")
def graph():
    return import_graph(ROOT, LAYERS)


def test_the_graph_reads_every_module_and_its_imports(graph):
    """Not vacuous: the graph holds the packages' modules and the imports known to be there, deferred ones
    included."""
    assert {"flexsuite.suite", "agents.trainer", "analysis.mi.api", "benchmarks.batched"} <= set(graph)
    files = [path for layer in LAYERS for path in (ROOT / layer).rglob("*.py")]
    assert len(graph) == len(files) > 100  # one module per file

    def targets(module):
        return {e.imported for e in graph[module]}

    assert {"agents.policy", "agents.run_dir", "flexsuite.recording"} <= targets("agents.member")
    assert "flexsuite.recording.layout" in targets("flexsuite.recording.recorder")  # `from flexsuite.recording
    # import layout`: the module
    assert "flexsuite.suite" in targets("agents.envs")  # imported inside make_env


def test_no_import_cycle(graph):
    found = cycles(graph)
    assert not found, f"import cycles (move the shared piece to a module both can import):\n{_describe(found)}"


def test_the_layers_import_downwards_only(graph):
    found = upward_edges(graph, LAYERS)
    assert not found, (f"imports against the direction {' <- '.join(LAYERS)}:\n"
                       + "\n".join(f"  {e}" for e in found))


def test_the_environments_never_import_the_measurement_tooling(graph):
    """`flexsuite.measure` (the measurements, references and doc tables) sits above the environment package:
    it imports the environments, never the reverse, so the environments load without it."""
    assert any(name.startswith("flexsuite.measure.") for name in graph)
    found = [e for edges in graph.values() for e in edges
             if e.imported.startswith("flexsuite.measure") and not e.importer.startswith("flexsuite.measure")
             and e.importer.split(".")[0] == "flexsuite"]
    assert not found, "the environment package imports flexsuite.measure:\n" + "\n".join(f"  {e}" for e in found)


# --- the checks themselves, on a small package planted under tmp_path ----------------------------------------


def _plant(root: Path, files: Mapping[str, str]) -> Path:
    for relative, text in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root


CLEAN = {
    "low/__init__.py": "from low.a import A\n",  # a package re-exporting its submodule: no cycle
    "low/a.py": "import numpy\n\nA = 1\n",
    "low/b.py": "from . import a\n\n\ndef f():\n    from low.sub.c import C\n    return a.A + C\n",
    "low/sub/__init__.py": "",
    "low/sub/c.py": "from ..a import A\n\nC = A\n",
    "high/__init__.py": "",
    "high/x.py": "import low.b\nfrom low import a\n",
}


def test_a_clean_package_has_no_cycle_and_no_upward_edge(tmp_path):
    graph = import_graph(_plant(tmp_path, CLEAN), ("low", "high"))
    assert {e.imported for e in graph["low.b"]} == {"low.a", "low.sub.c"}  # relative and deferred imports read
    assert {e.imported for e in graph["low.sub.c"]} == {"low.a"}  # `from ..a import A`
    assert {e.imported for e in graph["high.x"]} == {"low.b", "low.a"}
    assert cycles(graph) == [] and upward_edges(graph, ("low", "high")) == []


def test_a_planted_cycle_is_found_even_behind_a_function_level_import(tmp_path):
    planted = {**CLEAN, "low/a.py": "A = 1\n\n\ndef g():\n    from low.sub import c\n    return c\n"}
    graph = import_graph(_plant(tmp_path, planted), ("low", "high"))
    (cycle,) = cycles(graph)
    assert [(e.importer, e.imported) for e in cycle] == [("low.a", "low.sub.c"), ("low.sub.c", "low.a")]
    assert cycle[0].line == 5 and cycle[0].path == tmp_path / "low" / "a.py"


def test_a_planted_longer_cycle_is_reported_whole(tmp_path):
    planted = {**CLEAN, "low/p.py": "import low.q\n", "low/q.py": "from low import r\n",
               "low/r.py": "def f():\n    from . import p\n    return p\n"}
    (cycle,) = cycles(import_graph(_plant(tmp_path, planted), ("low", "high")))
    assert [(e.importer, e.imported) for e in cycle] == [("low.p", "low.q"), ("low.q", "low.r"), ("low.r", "low.p")]


def test_a_planted_upward_edge_is_found(tmp_path):
    planted = {**CLEAN, "low/sub/c.py": "C = 1\n\n\ndef h():\n    import high.x\n    return high.x\n"}
    graph = import_graph(_plant(tmp_path, planted), ("low", "high"))
    assert [(e.importer, e.imported, e.line) for e in upward_edges(graph, ("low", "high"))] == [
        ("low.sub.c", "high.x", 5)]


def test_a_computed_import_is_refused_and_a_literal_one_read(tmp_path):
    literal = {**CLEAN, "low/a.py": "import importlib\n\nA = importlib.import_module('low.sub.c')\n"}
    graph = import_graph(_plant(tmp_path, literal), ("low", "high"))
    assert "low.sub.c" in {e.imported for e in graph["low.a"]} and len(cycles(graph)) == 1
    computed = {**CLEAN, "low/a.py": "import importlib\n\nNAME = 'low.b'\nA = importlib.import_module(NAME)\n"}
    with pytest.raises(ValueError, match=r"a\.py:4: a computed import"):
        import_graph(_plant(tmp_path, computed), ("low", "high"))
