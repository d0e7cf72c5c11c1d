"""The package's import graph: no circles, and the one-way layers of docs/architecture.md.

Every ``import`` of a ``posedyn_cli`` module counts, deferred (inside a function) or not;
only imports under ``if TYPE_CHECKING:`` are left out (they never run).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "posedyn_cli"


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _owner(name: str) -> str | None:
    """The module a dotted import name lands in (a package's ``__init__`` for a package)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for n in ast.walk(node))
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith("posedyn_cli"):
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    target = full if full in MODULES else _owner(node.module)
                    if target:
                        found.add(target)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("posedyn_cli") and (target := _owner(alias.name)):
                    found.add(target)
    return found


def _graph() -> dict[str, set[str]]:
    # the top-level package only re-exports names lazily (posedyn_cli/__init__.py)
    return {
        m: ({t for t in _imports(p) if t != m} if m != "posedyn_cli" else set())
        for m, p in MODULES.items()
    }


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_the_checker_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circles():
    assert _cycles(_graph()) == []


#: Layers that must not import from others (docs/architecture.md): the learning code knows
#: no simulator, controllers talk to a robot through interfaces, nothing imports the CLI.
FORBIDDEN = {
    "posedyn_cli.learning": (
        "posedyn_cli.sim",
        "posedyn_cli.robot",
        "posedyn_cli.stages",
        "posedyn_cli.commands",
    ),
    "posedyn_cli.control": (
        "posedyn_cli.sim",
        "posedyn_cli.robot",
        "posedyn_cli.stages",
        "posedyn_cli.commands",
    ),
    "posedyn_cli.geometry": (
        "posedyn_cli.sim",
        "posedyn_cli.robot",
        "posedyn_cli.stages",
        "posedyn_cli.learning",
    ),
    "posedyn_cli.interfaces": (
        "posedyn_cli.sim",
        "posedyn_cli.robot",
        "posedyn_cli.stages",
        "posedyn_cli.control",
    ),
    # the UR backend sits beside sim: interfaces, geometry, io and config only
    "posedyn_cli.robot": (
        "posedyn_cli.sim",
        "posedyn_cli.control",
        "posedyn_cli.learning",
        "posedyn_cli.task",
        "posedyn_cli.planners",
        "posedyn_cli.stages",
        "posedyn_cli.commands",
        "posedyn_cli.cli",
    ),
    "posedyn_cli.stages": ("posedyn_cli.commands", "posedyn_cli.cli"),
    "posedyn_cli.task": ("posedyn_cli.stages", "posedyn_cli.commands", "posedyn_cli.cli"),
    "posedyn_cli.planners": (
        "posedyn_cli.stages",
        "posedyn_cli.commands",
        "posedyn_cli.sim",
        "posedyn_cli.robot",
    ),
    "posedyn_cli.report": ("posedyn_cli.stages", "posedyn_cli.commands"),
}


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_one_way_layers(layer):
    graph = _graph()
    bad = sorted(
        f"{m} imports {t}"
        for m, targets in graph.items()
        if m == layer or m.startswith(layer + ".")
        for t in targets
        if any(t == f or t.startswith(f + ".") for f in FORBIDDEN[layer])
    )
    assert bad == []
