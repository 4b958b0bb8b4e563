"""How many labelled target segments a classifier takes, from scratch and from the
simulator's weights, in random and in the labelling app's uncertainty order.

    python -m benchmarks.label_efficiency --json docs/results/label_efficiency.json \
        --plot docs/label_efficiency.png

The command's entry point; the code is :mod:`envcomplex.label_efficiency`.
"""

from envcomplex.label_efficiency import *  # noqa: F403  (the names tests and docs use)
from envcomplex.label_efficiency import main

if __name__ == "__main__":
    raise SystemExit(main())
