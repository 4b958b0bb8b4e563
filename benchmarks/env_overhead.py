"""What complexity perception costs an environment step: ComplexityHighway-v0 vs its base.

In one run, on the same scenario seeds and the same action sequence, times a policy step of

- ``base``: highway-fast-v0 with the same per-episode scenario randomisation and the same
  faster simulation (:mod:`envcomplex.sim.fast`: neighbour search and observation), so that
  both simulate the same traffic at the same cost and only perception differs,
- ``highway_env``: the base as highway-env simulates it, which gives the same episodes (bit
  for bit) more slowly: ``simulation_speedup`` is its step time over the base's, and
  ``ratio_oracle_to_highway_env`` the oracle env's step over it (what the complexity costs
  against highway-env as it comes),
- ``oracle``: ComplexityHighway-v0 with the oracle detector (no pixels rendered),
- ``yolo``: ComplexityHighway-v0 with the shipped YOLO detector on rendered dashcam frames,

and reports ``ratio_oracle`` and ``ratio_yolo`` (wrapped step time / base step time, of the
median rounds; ``rounds_ms`` has every round's mean step). Targets: ``ratio_oracle <= 1.3``,
``ratio_yolo <= 2.0``, ``simulation_speedup >= 1.2``. Also: the median reset time of each
(``*_reset_ms``), and how often the classifier's level equals the rubric's inside the env
(``*_agreement``, ``*_agreement_within_1``): the shipped classifier was trained on 15 Hz
simulated videos, the env simulates at 5 Hz, so this is its accuracy after that shift.

    python -m benchmarks.env_overhead --json runs/env_overhead.json --plot runs/env_overhead.png

``--plot`` draws every round's mean step of each variant, so the spread between rounds (large
on a shared machine) is seen beside the medians the ratios are taken of.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from benchmarks._common import finish, parser
from envcomplex.cli import at_least
from envcomplex.plotting import pyplot, save_png


def _classifier(path: str | None):
    """The classifier to time: the given weights, the shipped ones, or a random network
    of the default config (timing does not depend on the weights)."""
    from envcomplex.model import WEIGHTS_DIR, ComplexityConfig, ComplexityNet

    if path is not None:
        return ComplexityNet.from_pretrained(path), path
    shipped = WEIGHTS_DIR / "complexity-sim.safetensors"
    if shipped.is_file():
        return ComplexityNet.from_pretrained(shipped), "sim"
    return ComplexityNet(ComplexityConfig()).eval(), "random-init (not shipped yet; timing only)"


TARGETS = {"oracle": 1.3, "yolo": 2.0}  # the most step time of each, in base steps
_SPEEDUPS = {"highway_env": "simulation_speedup"}  # a variant's figure over the base
_LABELS = {"highway_env": "base as\nhighway-env simulates"}


def time_steps(
    env: gym.Env, seeds: list[int], steps: int, actions: np.ndarray
) -> tuple[list[float], list[float], list[tuple[int, int]]]:
    """Seconds of each policy step and of each reset over ``steps`` steps (resetting with
    the next seed), and the (predicted, rubric) levels of every step that has both."""
    times, resets, levels, k, s = [], [], [], 0, 0
    env.reset(seed=seeds[0])
    while k < steps:
        start = time.perf_counter()
        _, _, terminated, truncated, info = env.step(int(actions[k]))
        times.append(time.perf_counter() - start)
        if "complexity" in info:
            levels.append((info["complexity"]["level"], info["complexity_true"]))
        k += 1
        if terminated or truncated:
            s += 1
            start = time.perf_counter()
            env.reset(seed=seeds[s % len(seeds)])
            resets.append(time.perf_counter() - start)
    return times, resets, levels


def main(argv: list[str] | None = None) -> dict:
    import highway_env  # noqa: F401
    import torch

    import envs  # noqa: F401
    from envcomplex.sim.fast import FastSimulation
    from envcomplex.sim.scenario import ScenarioRandomization

    p = parser("python -m benchmarks.env_overhead", __doc__.splitlines()[0])
    p.add_argument("--steps", type=at_least(1), default=150, help="policy steps timed per variant")
    p.add_argument(
        "--rounds", type=at_least(1), default=3, help="interleaved rounds (median is kept)"
    )
    p.add_argument("--classifier", default=None, help="ComplexityNet weights (default: shipped)")
    p.add_argument("--seed", type=int, default=0, help="first scenario seed")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of every round's step")
    args = p.parse_args(argv)
    torch.set_num_threads(1)

    model, classifier = _classifier(args.classifier)
    seeds = list(range(args.seed, args.seed + 50))
    actions = np.random.default_rng(args.seed).choice(
        5, size=args.steps, p=[0.1, 0.5, 0.1, 0.2, 0.1]
    )
    variants = {
        "base": lambda: ScenarioRandomization(FastSimulation(gym.make("highway-fast-v0"))),
        "highway_env": lambda: ScenarioRandomization(gym.make("highway-fast-v0")),
    }
    variants["oracle"] = lambda: gym.make(
        "ComplexityHighway-v0", classifier=model, detector="oracle"
    )
    yolo_weights = (
        Path(__file__).resolve().parents[1] / "envcomplex" / "weights" / "yolo-sim.safetensors"
    )
    if yolo_weights.is_file():
        variants["yolo"] = lambda: gym.make(
            "ComplexityHighway-v0", classifier=model, detector="yolo"
        )
    envs_ = {name: make() for name, make in variants.items()}
    per_round: dict[str, list[float]] = {name: [] for name in envs_}
    reset_s: dict[str, list[float]] = {name: [] for name in envs_}
    levels: dict[str, list[tuple[int, int]]] = {name: [] for name in envs_}
    for _ in range(args.rounds):  # interleaved, so that load changes hit every variant alike
        for name, env in envs_.items():
            times, resets, pairs = time_steps(env, seeds, args.steps, actions)
            per_round[name].append(statistics.mean(times))
            reset_s[name] += resets
            levels[name] += pairs
    ms = {name: 1e3 * statistics.median(v) for name, v in per_round.items()}
    figures = {
        "classifier": classifier,
        "steps_per_round": args.steps,
        "base_step_ms": ms["base"],
        "oracle_step_ms": ms["oracle"],
        "ratio_oracle": ms["oracle"] / ms["base"],
        "base_steps_per_s": 1e3 / ms["base"],
        "oracle_steps_per_s": 1e3 / ms["oracle"],
        "highway_env_step_ms": ms["highway_env"],
        "simulation_speedup": ms["highway_env"] / ms["base"],
        "ratio_oracle_to_highway_env": ms["oracle"] / ms["highway_env"],
    }
    if "yolo" in ms:
        figures.update(
            {
                "yolo_step_ms": ms["yolo"],
                "ratio_yolo": ms["yolo"] / ms["base"],
                "yolo_steps_per_s": 1e3 / ms["yolo"],
            }
        )
    else:
        figures["ratio_yolo"] = "not measured: no shipped YOLO weights"
    figures["rounds_ms"] = {  # each round's mean step, for the spread
        name: [round(1e3 * v, 2) for v in rounds] for name, rounds in per_round.items()
    }
    for name in envs_:
        if reset_s[name]:
            figures[f"{name}_reset_ms"] = 1e3 * statistics.median(reset_s[name])
        if levels[name]:  # the classifier against the rubric, inside the env (5 Hz steps)
            pred, true = np.array(levels[name]).T
            figures[f"{name}_agreement"] = float(np.mean(pred == true))
            figures[f"{name}_agreement_within_1"] = float(np.mean(np.abs(pred - true) <= 1))
    finish(figures, args.json)
    if args.plot is not None:
        print(f"wrote {plot_rounds(figures, args.plot)}")
    return figures


def plot_rounds(figures: dict, path: Path) -> Path:
    """Each variant's mean step per round (dots) and the median round (bar), with the
    ratios to the base step written over them and the targets' limits dashed."""
    plt = pyplot()

    rounds = figures["rounds_ms"]
    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    for x, (name, values) in enumerate(rounds.items()):
        median = statistics.median(values)
        ax.bar(x, median, color="#9ecae1", width=0.6)
        ax.scatter(np.full(len(values), x), values, color="#08519c", s=12, zorder=3)
        if name in TARGETS:  # where the target puts the median step, dashed
            limit = TARGETS[name] * statistics.median(rounds["base"])
            ax.hlines(limit, x - 0.35, x + 0.35, colors="#d62728", linestyles="dashed")
        ratio = figures.get(f"ratio_{name}", figures.get(_SPEEDUPS.get(name, "")))
        label = f"{median:.1f} ms" + (f"\nratio {ratio:.2f}" if ratio is not None else "")
        ax.text(x, max(values) * 1.02, label, ha="center", va="bottom", fontsize=9)
    ax.set_xticks(range(len(rounds)), [_LABELS.get(n, n) for n in rounds])
    ax.set_ylabel("policy step [ms]")
    top = max(max(max(v) for v in rounds.values()), 2.0 * statistics.median(rounds["base"]))
    ax.set_ylim(0, top * 1.2)
    ax.set_title(f"ComplexityHighway-v0 step against its base ({len(rounds['base'])} rounds)")
    fig.tight_layout()
    return save_png(fig, path)


if __name__ == "__main__":
    main()
