"""The cost of ``--backend ray`` against ``--backend local``: one compare_agents command
run on each backend, back to back, and the start-up time of a local Ray.

    python -m benchmarks.backend_overhead [--preset quick] [--workers 2] [--json PATH]

Both runs train the same runs from scratch in fresh folders under ``--out``; their
results.json rows are compared too (the backends must give the same numbers). The load
average of the machine before and after each run is recorded, since other work on it
changes the times.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

from envcomplex.cli import ArgumentParser, at_least
from envcomplex.io import atomic_write_json

__all__ = ["main", "ray_startup_s"]


def _pid() -> int:
    return os.getpid()


def ray_startup_s(cpus: int) -> dict[str, float]:
    """Seconds to import Ray, start a local Ray of ``cpus`` CPUs, run a first task on each
    CPU, and shut it down."""
    start = time.perf_counter()
    import ray

    imported = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    started = time.perf_counter()
    ray.get([ray.remote(num_cpus=1)(_pid).remote() for _ in range(cpus)])
    first = time.perf_counter()
    ray.shutdown()
    return {
        "import_s": imported - start,
        "init_s": started - imported,
        "first_tasks_s": first - started,
        "shutdown_s": time.perf_counter() - first,
    }


def _run(backend: str, argv: list[str], out: Path) -> dict[str, Any]:
    from envcomplex.study import compare

    shutil.rmtree(out, ignore_errors=True)
    load_before = os.getloadavg()
    start = time.perf_counter()
    summary = compare.main([*argv, "--backend", backend, "--out", str(out)])
    wall = time.perf_counter() - start
    return {
        "wall_s": wall,
        "load_before": list(load_before),
        "load_after": list(os.getloadavg()),
        "runs_finished": summary["runs_finished"],
        "runs_failed": summary["runs_failed"],
        "train_s": {k: v["train_s"] for k, v in summary["training"].items()},
    }


def _rows(out: Path) -> list[dict]:
    rows = json.loads((out / "results.json").read_text())
    drop = ("wall_s", "seconds")  # timings differ by nature
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from envcomplex.study.report import git_commit

    p = ArgumentParser(
        prog="python -m benchmarks.backend_overhead",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--preset", default="quick", help="compare_agents preset")
    p.add_argument("--env", default="ComplexityHighway-v0", help="gymnasium env id")
    p.add_argument(
        "--workers", type=at_least(1), default=2, help="processes, and the local Ray's CPUs"
    )
    p.add_argument("--out", type=Path, default=Path("runs/backend-overhead"), help="folder")
    p.add_argument("--json", type=Path, default=None, help="also write the result here")
    args = p.parse_args(argv)
    commit = git_commit()
    base = ["--preset", args.preset, "--env", args.env, "--workers", str(args.workers)]
    result: dict[str, Any] = {
        "command": "python -m benchmarks.compare_agents " + " ".join(base),
        "date": f"{dt.date.today():%Y-%m-%d}",
        "git_commit": commit,
        "cpus": os.cpu_count(),
        "ray_startup": ray_startup_s(args.workers),
    }
    for backend in ("local", "ray"):
        result[backend] = _run(backend, base, args.out / backend)
        print(f"{backend}: {result[backend]['wall_s']:.1f} s")
    result["ray_over_local"] = result["ray"]["wall_s"] / result["local"]["wall_s"]
    result["identical_rows"] = _rows(args.out / "local") == _rows(args.out / "ray")
    atomic_write_json(args.out / "backend_overhead.json", result)
    if args.json is not None:
        atomic_write_json(args.json, result)
    print(
        f"ray / local wall time: {result['ray_over_local']:.3f}; identical rows: "
        f"{result['identical_rows']}; Ray start-up {result['ray_startup']['init_s']:.1f} s"
    )
    print(f"wrote {args.out / 'backend_overhead.json'}")
    return result


if __name__ == "__main__":
    main()
