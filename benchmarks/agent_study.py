"""The agent study across its settings: one figure and one JSON of every setting's answer.

    python -m benchmarks.agent_study docs/study/vehicles-5 docs/study/vehicles-2 \\
        --png docs/study/study.png --json docs/study/study.json --md docs/study/study.md

The command's entry point; the code is :mod:`envcomplex.study.agent_study`.
"""

from envcomplex.study.agent_study import *  # noqa: F403  (the names tests and docs use)
from envcomplex.study.agent_study import cli

if __name__ == "__main__":
    raise SystemExit(cli())
