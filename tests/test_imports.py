"""The project's modules import each other one way: no module reaches itself through imports.

The graph is read from the source (every ``import`` and ``from ... import``, also inside
functions and under ``TYPE_CHECKING``), so a new circle fails here even where Python would
tolerate it at run time. Layers, bottom up: simulation and data, perception, model,
wrapper, env, agents, benchmarks.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("envcomplex", "envs", "agents", "benchmarks")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_modules() -> dict[str, Path]:
    """Every module of the four packages, by dotted name."""
    return {
        _module_name(path): path
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
    }


def _imported_names(tree: ast.Module, module: str, is_package: bool) -> list[str]:
    """Dotted names the module imports, relative imports resolved, ``from X import y`` as
    ``X.y`` (a submodule, if there is one) and ``X``."""
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            names.append(prefix)
            names.extend(f"{prefix}.{alias.name}" for alias in node.names)
    return names


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules its source imports."""
    modules = project_modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        targets = set()
        for imported in _imported_names(tree, name, path.name == "__init__.py"):
            if imported in modules and imported != name:
                targets.add(imported)
        graph[name] = targets
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of nodes (the first repeated at the end), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)) is not None:
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)) is not None:
            return found
    return None


def test_the_module_import_graph_has_no_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_find_cycle_finds_a_circle_and_accepts_a_chain():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_the_graph_sees_function_level_and_relative_imports():
    tree = ast.parse("def f():\n    from envcomplex.inference import x\nfrom . import io\n")
    names = _imported_names(tree, "envcomplex.model", is_package=False)
    assert "envcomplex.inference" in names
    assert "envcomplex.io" in names


def test_the_layers_run_one_way():
    graph = import_graph()
    assert "envcomplex.inference" not in graph["envcomplex.model"]
    assert "envcomplex.wrappers" not in graph["envcomplex.sim.rubric"]
    assert "envcomplex.model" in graph["envcomplex.inference"]
    assert "envcomplex.sim.rubric" in graph["envcomplex.wrappers"]


@pytest.mark.parametrize("module", sorted(project_modules()))
def test_every_module_imports(module):
    importlib.import_module(module)
