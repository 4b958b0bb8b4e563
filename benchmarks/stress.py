"""Per-level evaluation of a policy: ``python -m benchmarks.stress --policy idm|random|MODEL.zip``.

The command is :mod:`envcomplex.study.stress`; this entry point keeps it beside the other
benchmarks. ``--help`` lists its options.
"""

import sys

from envcomplex.study.stress import main

if __name__ == "__main__":
    sys.exit(main())
