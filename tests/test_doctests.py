"""The docstring examples of every module run, as ``pytest --doctest-modules`` would run them.

Each module of the packages whose source holds a ``>>>`` example is found by reading the
files, so a new module's examples run without being listed here.
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("envcomplex", "agents", "envs", "benchmarks")
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

# module -> why its examples fail today; they must be fixed by the module's owner
STALE: dict[str, str] = {}  # module -> why its example is known to fail (xfail)


def modules_with_examples() -> list[str]:
    names = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if ">>> " in path.read_text(encoding="utf-8"):
                parts = path.relative_to(ROOT).with_suffix("").parts
                names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _param(name: str):
    if name in STALE:
        return pytest.param(name, marks=pytest.mark.xfail(reason=STALE[name], strict=False))
    return name


def test_the_wrapper_and_the_store_are_among_them() -> None:
    found = modules_with_examples()
    for name in ("envcomplex.wrappers", "envcomplex.data.samples", "agents.extractor"):
        assert name in found


@pytest.mark.parametrize("name", [_param(n) for n in modules_with_examples()])
def test_docstring_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    report: list[str] = []
    for test in finder.find(module, name):
        runner.run(test, out=report.append)
    results = runner.summarize(verbose=False)
    assert results.failed == 0, "".join(report)
