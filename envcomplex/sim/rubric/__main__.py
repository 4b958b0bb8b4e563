"""``python -m envcomplex.sim.rubric``: the calibration command of :mod:`envcomplex.sim.rubric.calibrate`."""

from __future__ import annotations

from envcomplex.cli import run
from envcomplex.sim.rubric.calibrate import main

if __name__ == "__main__":
    raise SystemExit(run(main))
