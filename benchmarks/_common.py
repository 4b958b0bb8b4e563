"""Shared pieces of the benchmark modules: timing, argument parsing, writing figures (PNGs: :mod:`envcomplex.plotting`)."""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from envcomplex.cli import ArgumentParser
from envcomplex.io import atomic_write_json


def time_ms(fn: Callable[[], object], number: int, repeat: int = 5) -> float:
    """Median over ``repeat`` rounds of the mean time of one call, in milliseconds."""
    rounds = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        rounds.append((time.perf_counter() - start) / number * 1e3)
    return statistics.median(rounds)


def parser(prog: str, description: str) -> ArgumentParser:
    """An argument parser with the ``--json PATH`` option every benchmark takes; ``prog`` is
    the command as a user types it (``python -m benchmarks.NAME``)."""
    p = ArgumentParser(prog=prog, description=description)
    p.add_argument("--json", type=Path, default=None, help="write the figures to this file")
    return p


def finish(figures: dict[str, Any], json_path: Path | None) -> None:
    """Print the figures, one per line, and write them to ``json_path`` if given."""
    figures = {**figures, "machine": f"{platform.machine()} {platform.processor()}".strip()}
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        shown = f"{value:.4g}" if isinstance(value, float) else value
        print(f"{key:<{width}}  {shown}")
    if json_path is not None:
        atomic_write_json(json_path, figures)
        print(f"wrote {json_path}")
