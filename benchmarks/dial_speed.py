"""The complexity dial's cost: how often a reset hits the asked level and its seconds per reset.

For each env (``ComplexityHighway-v0``, ``ComplexityMerge-v0``, ``ComplexityRoundabout-v0``)
and each level 0..4, ``--resets`` seeded resets with ``levels=[k]``, against as many plain
resets of the same env in the same run: ``hit_rate`` (the share that started at level k),
``tries`` (rejection tries per reset, mean), ``reset_s`` (mean) and ``ratio`` (dial reset
over plain reset). A level the dial refuses for an env (its calibration never saw it) is
listed with the reason. Both envs run the shipped classifier on the oracle's boxes, as an
agent meets them.

    python -m benchmarks.dial_speed --json docs/results/dial_speed.json --plot docs/dial_speed.png
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks._common import finish, parser
from envcomplex.cli import at_least

ENV_IDS = ("ComplexityHighway-v0", "ComplexityMerge-v0", "ComplexityRoundabout-v0")
LEVELS = (0, 1, 2, 3, 4)


def time_resets(env: Any, seeds: range) -> tuple[list[float], list[dict]]:
    """Seconds of each seeded reset and its ``info["dial"]`` (``{}`` without the dial)."""
    seconds, dials = [], []
    for seed in seeds:
        start = time.perf_counter()
        _, info = env.reset(seed=seed)
        seconds.append(time.perf_counter() - start)
        dials.append(info.get("dial", {}))
    return seconds, dials


def measure(
    env_id: str, resets: int, seed: int, classifier: str | None, levels: Sequence[int] = LEVELS
) -> dict[str, Any]:
    """The plain reset of ``env_id`` and the dial's at each of ``levels``."""
    import gymnasium as gym

    seeds = range(seed, seed + resets)
    plain_s, _ = time_resets(gym.make(env_id, classifier=classifier), seeds)
    plain = statistics.mean(plain_s)
    out: dict[str, Any] = {"plain_reset_s": plain, "levels": {}}
    for level in levels:
        try:
            env = gym.make(env_id, classifier=classifier, levels=[level])
        except ValueError as e:
            out["levels"][str(level)] = {"reachable": False, "reason": str(e)}
            continue
        seconds, dials = time_resets(env, seeds)
        out["levels"][str(level)] = {
            "reachable": True,
            "hit_rate": sum(d["hit"] for d in dials) / len(dials),
            "tries": statistics.mean(d["tries"] for d in dials),
            "reset_s": statistics.mean(seconds),
            "reset_s_median": statistics.median(seconds),
            "ratio": statistics.mean(seconds) / plain,
            "expected_hit_rate_per_try": _expected(env, level),
        }
    return out


def _expected(env: Any, level: int) -> float | None:
    calibration = env.get_wrapper_attr("calibration")
    return None if calibration is None else calibration.hit_rate(level)


def plot(figures: dict[str, Any], path: Path) -> Path:
    """Seconds per reset against the asked level, one line per env (log axis), and the
    plain reset as a dotted line."""
    from envcomplex.plotting import pyplot, save_png

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    for k, (env_id, m) in enumerate(figures["envs"].items()):
        reached = [(int(lv), v["reset_s"]) for lv, v in m["levels"].items() if v["reachable"]]
        color = f"C{k}"
        ax.plot(*zip(*reached), marker="o", color=color, label=env_id)
        ax.axhline(m["plain_reset_s"], color=color, ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xticks(range(5))
    ax.set_xlabel("asked level")
    ax.set_ylabel("seconds per reset (dotted: plain)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)


def main(argv: list[str] | None = None) -> dict:
    import torch

    import envs  # noqa: F401

    p = parser("python -m benchmarks.dial_speed", __doc__.splitlines()[0])
    p.add_argument("--envs", nargs="+", default=list(ENV_IDS), choices=ENV_IDS)
    p.add_argument("--resets", type=at_least(1), default=20, help="seeded resets per level")
    p.add_argument(
        "--levels",
        type=int,
        nargs="+",
        default=list(LEVELS),
        choices=LEVELS,
        help="the levels to ask for",
    )
    p.add_argument("--seed", type=int, default=0, help="first reset seed")
    p.add_argument(
        "--classifier", default="sim", help="ComplexityNet weights; 'none': no perception"
    )
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of seconds per reset")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    classifier = None if args.classifier == "none" else args.classifier
    figures: dict[str, Any] = {
        "resets_per_level": args.resets,
        "seed": args.seed,
        "classifier": args.classifier,
        "envs": {},
    }
    for env_id in args.envs:
        figures["envs"][env_id] = measure(env_id, args.resets, args.seed, classifier, args.levels)
    if args.plot is not None:
        print(f"wrote {plot(figures, args.plot)}")
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
