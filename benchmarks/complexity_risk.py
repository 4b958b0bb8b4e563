"""Does the predicted complexity warn of a crash? ROC AUC of complexity and simple baselines.

    python -m benchmarks.complexity_risk --episodes 300 --json risk.json --plot risk.png
    python -m benchmarks.complexity_risk --policy RUN_DIR/model.zip   # and a trained agent

The command's entry point; the code is :mod:`envcomplex.study.risk`.
"""

from envcomplex.study.risk import *  # noqa: F403  (the names tests and docs use)
from envcomplex.study.risk import cli

if __name__ == "__main__":
    raise SystemExit(cli())
