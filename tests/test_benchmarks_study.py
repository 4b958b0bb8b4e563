"""The agent study's commands keep their ``python -m benchmarks.*`` entry points."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

ENTRY_POINTS = {
    "benchmarks.compare_agents": "envcomplex.study.compare",
    "benchmarks.agent_study": "envcomplex.study.agent_study",
    "benchmarks.complexity_risk": "envcomplex.study.risk",
}


@pytest.mark.parametrize(("entry", "module"), sorted(ENTRY_POINTS.items()))
def test_an_entry_point_is_its_study_module(entry, module) -> None:
    thin, engine = importlib.import_module(entry), importlib.import_module(module)
    assert thin.cli is engine.cli and thin.main is engine.main
    assert all(getattr(thin, name) is getattr(engine, name) for name in engine.__all__)


@pytest.mark.parametrize("entry", sorted(ENTRY_POINTS))
def test_python_m_runs_the_command(entry) -> None:
    done = subprocess.run(
        [sys.executable, "-m", entry, "--help"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: python -m {entry}")
