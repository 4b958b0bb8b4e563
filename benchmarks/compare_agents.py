"""Train RL agents with and without the complexity feature and compare how they drive.

    python -m benchmarks.compare_agents                      # quick preset (< 15 min)
    python -m benchmarks.compare_agents --preset full        # >= 5 seeds, 2e4 steps each
    python -m benchmarks.compare_agents --env highway-fast-v0 --variants baseline noise
    python -m benchmarks.compare_agents --preset study --variants baseline complexity oracle
    python -m benchmarks.compare_agents --preset study --backend ray --ray-address auto

The command's entry point; the code is :mod:`envcomplex.study.compare`.
"""

from envcomplex.study.compare import *  # noqa: F403  (the names tests and docs use)
from envcomplex.study.compare import cli

if __name__ == "__main__":
    raise SystemExit(cli())
