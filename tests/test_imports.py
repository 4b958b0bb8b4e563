"""The project's modules import each other one way: no module reaches itself through imports.

The graph is read from the source (every ``import`` and ``from ... import``, also inside
functions and under ``TYPE_CHECKING``), so a new circle fails here even where Python would
tolerate it at run time. Imports named by a string count too: ``importlib.import_module("m")``,
``__import__("m")`` and a ``"package.module:attribute"`` string such as a registry keeps, so
that a string cannot carry an import up the layers unseen. Layers, bottom up: simulation
and data, perception, model, wrapper, env, agents, benchmarks.
"""

from __future__ import annotations

import ast
import importlib
import re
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


# "envcomplex.sim.detectors.yolo:YoloDetector": a module of the project and an attribute
_MODULE_ATTRIBUTE = re.compile(rf"^(?:{'|'.join(PACKAGES)})(?:\.\w+)*:\w+(?:\.\w+)*$")
_IMPORT_FUNCTIONS = ("import_module", "__import__")


def _import_call(node: ast.AST) -> bool:
    """``importlib.import_module(...)``, ``import_module(...)`` or ``__import__(...)``."""
    if not isinstance(node, ast.Call):
        return False
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    return name in _IMPORT_FUNCTIONS


def _string_imports(tree: ast.Module) -> tuple[list[str], list[int]]:
    """Modules named by strings that are imported: the literal argument of an import call,
    and the module of every ``"module:attribute"`` string constant; with the lines of the
    import calls whose argument is not a literal (those cannot be followed)."""
    names: list[str] = []
    unfollowed: list[int] = []
    for node in ast.walk(tree):
        if _import_call(node):
            first = node.args[0] if node.args else None
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                names.append(first.value)
            else:
                unfollowed.append(node.lineno)
        elif (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and _MODULE_ATTRIBUTE.match(node.value)
        ):
            names.append(node.value.partition(":")[0])
    return names, unfollowed


def _imported_names(tree: ast.Module, module: str, is_package: bool) -> list[str]:
    """Dotted names the module imports, relative imports resolved, ``from X import y`` as
    ``X.y`` (a submodule, if there is one) and ``X``; string-named imports included."""
    names: list[str] = _string_imports(tree)[0]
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
    assert not [
        m for m in graph if m.startswith("envcomplex.sim") and "envcomplex.wrappers" in graph[m]
    ]
    assert "envcomplex.model" in graph["envcomplex.inference"]
    assert "envcomplex.sim.rubric" in graph["envcomplex.wrappers"]
    assert "envcomplex.detection.registry" in graph["envcomplex.sim.detectors"]
    assert not _perception_reaching_sim(graph)


def _perception_reaching_sim(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Imports from envcomplex.detection into envcomplex.sim, which sits above it."""
    return sorted(
        (m, target)
        for m, targets in graph.items()
        if m.startswith("envcomplex.detection")
        for target in targets
        if target.startswith("envcomplex.sim")
    )


def test_the_graph_sees_imports_named_by_strings():
    source = (
        "import importlib\n"
        "def f():\n"
        "    importlib.import_module('envcomplex.sim.dashcam')\n"
        "    __import__('envcomplex.heatmap')\n"
        "REGISTRY = {'yolo': 'envcomplex.sim.detectors.yolo:YoloDetector'}\n"
        "TEXT = 'not a module: envcomplex.io:x within words'\n"
    )
    names = _imported_names(ast.parse(source), "envcomplex.detection.registry", False)
    expected = {"envcomplex.sim.dashcam", "envcomplex.heatmap", "envcomplex.sim.detectors.yolo"}
    assert expected <= set(names)
    assert not any("within" in n or n == "envcomplex.io" for n in names)


def test_a_string_import_up_the_layers_fails_the_layers():
    """What detection/registry.py once held: a floor-2 module naming floor-5 detectors."""
    tree = ast.parse("_REGISTRY = {'oracle': 'envcomplex.sim.detectors.oracle:OracleDetector'}")
    graph = import_graph()
    assert not _perception_reaching_sim(graph)
    names = _imported_names(tree, "envcomplex.detection.registry", False)
    graph["envcomplex.detection.registry"] |= {n for n in names if n in graph}
    assert _perception_reaching_sim(graph) == [
        ("envcomplex.detection.registry", "envcomplex.sim.detectors.oracle")
    ]


def test_every_string_import_of_the_project_can_be_followed():
    """An import call with a computed argument would load something the graph cannot see."""
    unfollowed = {}
    for name, path in project_modules().items():
        lines = _string_imports(ast.parse(path.read_text(encoding="utf-8")))[1]
        if lines:
            unfollowed[name] = lines
    assert not unfollowed, f"import calls with a computed module name: {unfollowed}"


@pytest.mark.parametrize("module", sorted(project_modules()))
def test_every_module_imports(module):
    importlib.import_module(module)


def test_the_agent_study_sits_above_agents_and_envs():
    """envcomplex.study imports agents and envs; only itself and benchmarks import it."""
    graph = import_graph()
    study = {m for m in graph if m == "envcomplex.study" or m.startswith("envcomplex.study.")}
    importers = {m for m, targets in graph.items() if targets & study} - study
    assert importers and all(m.startswith("benchmarks.") for m in importers), importers
    reached = set().union(*(graph[m] for m in study))
    assert "agents" in reached and "envs.options" in reached
