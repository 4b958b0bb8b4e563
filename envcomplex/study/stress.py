"""How a policy drives at each level of complexity: crash rate, speed and return, level by level.

    python -m benchmarks.stress --policy idm --episodes 100 --json stress.json --plot stress.png
    python -m benchmarks.stress --policy RUN/model.zip --policy idm --env ComplexityHighway-v0

A crash rate averaged over held-out traffic is mostly a rate in easy traffic (levels 3 and 4
are a few percent of the windows). This command asks for each level, two ways, each figure
with a 95 % interval from a bootstrap over episodes:

- ``episode``: ``--episodes`` held-out episodes started at each level with the complexity
  dial (:mod:`envcomplex.sim.dial`): the share that crash, the mean speed, the return, and
  how often the dial hit the level. A level the dial cannot reach in the env is listed with
  the reason.
- ``window``: ``--episodes`` plain held-out episodes (no dial); every window of the last 4 s
  that ends at a policy step, from the first full one on, while the ego has not crashed: the
  share followed by a crash within the next 4 s, by the window's rubric level (the windows of
  one episode are resampled together).

With several ``--policy``, each one's paired difference to the first, level by level: the
same seeds, so the same starting scenes (the dial's choice depends on the seed only).
Policies: ``idm`` (highway-env's IDM + MOBIL drives the ego), ``random`` (seeded uniform
actions), or a trained agent's ``model.zip`` (its own env, variant and options, from the
``result.json`` beside it). Each episode is written to its own file under
``--out/POLICY/CELL``; a rerun skips those there, ``--fresh`` drives them again.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from envcomplex.cli import ArgumentParser, UsageError, at_least, run
from envcomplex.io import atomic_write_json
from envcomplex.jobs import Job, start_over
from envcomplex.parallel import Backend, add_backend_arguments, run_tasks
from envcomplex.study import risk
from envcomplex.study.roc import env_timing, first_full_step, label_windows

LEVELS = range(5)
PLAIN = "plain"  # the cell of episodes without the dial
METRICS = ("crashed", "mean_speed", "return")
ENV_DEFAULT = "ComplexityHighway-v0"


class RandomPolicy:
    """Uniform random actions, seeded by the episode's seed."""

    name = "random"

    def reset(self, env: Any, seed: int) -> None:
        self.space = env.action_space
        self.space.seed(seed)

    def act(self, obs: Any) -> Any:
        return self.space.sample()


class Cell(NamedTuple):
    """One policy's episodes of one kind: started at a level (``"level-3"``) or plain."""

    policy: str  # idm, random or a model.zip path
    name: str  # the policy's name in the figures
    cell: str
    folder: str
    seeds: tuple[int, ...]
    env_id: str
    classifier: str
    duration_s: int

    @property
    def level(self) -> int | None:
        return None if self.cell == PLAIN else int(self.cell.split("-")[1])


def cell_names() -> list[str]:
    return [PLAIN, *(f"level-{k}" for k in LEVELS)]


def _policy(spec: str) -> tuple[Any, Any]:
    """The policy of ``--policy spec`` and how its env is made: ``maker(levels)``."""
    if spec == "idm":
        return risk.IdmPolicy(), None
    if spec == "random":
        return RandomPolicy(), None
    model, run_spec = risk.load_agent(Path(spec), None)
    return risk.AgentPolicy(model, "agent"), (model, run_spec)


def make_cell_env(cell: Cell, agent: Any) -> Any:
    """The env of a cell: the agent's own (its variant and options) or ``--env``'s, with the
    dial at the cell's level."""
    levels = None if cell.level is None else [cell.level]
    if agent is not None:
        model, spec = agent
        return risk.agent_env(model, spec, cell.classifier, "default", cell.duration_s, levels)
    kwargs = {} if levels is None else {"levels": levels}
    return risk.make_env(cell.classifier, "default", cell.duration_s, cell.env_id, kwargs)


def drive_cell(cell: Cell) -> dict[str, Any]:
    """Every episode of a cell not driven before (a task of the backend)."""
    import torch

    torch.set_num_threads(1)
    policy, agent = _policy(cell.policy)
    policy.name = f"{cell.name} {cell.cell}"  # what its progress bar says
    job = _job(cell)

    def env_maker() -> Any:
        return make_cell_env(cell, agent)

    start = time.perf_counter()
    episodes, spent_s, steps, failed = risk.drive_episodes(job, env_maker, policy, cell.seeds)
    return {
        "driven_now_s": spent_s,
        "driven_now_steps": steps,
        "failed": failed,
        "wall_s": time.perf_counter() - start,
        "episodes": len(episodes),
    }


def _job(cell: Cell) -> Job:
    """A cell's folder of episodes as a job: a rerun with other settings is refused."""
    remedy = "use another --out, or --fresh"
    return Job(Path(cell.folder), "benchmarks.stress", _settings(cell), remedy=remedy)


def _settings(cell: Cell) -> dict[str, Any]:
    policy = cell.policy if cell.policy in ("idm", "random") else str(Path(cell.policy).resolve())
    return {
        "policy": policy,
        "cell": cell.cell,
        "env": cell.env_id,
        "classifier": cell.classifier,
        "duration_s": cell.duration_s,
    }


def read_cell(cell: Cell) -> list[dict[str, Any]]:
    folder = Path(cell.folder)
    paths = [folder / f"{s}.json" for s in cell.seeds]
    return [json.loads(p.read_text()) for p in paths if p.is_file()]


# -- the figures ------------------------------------------------------------------------------


def _interval(draws: np.ndarray, mean: float) -> dict[str, float]:
    finite = draws[np.isfinite(draws)]
    if not len(finite) or not math.isfinite(mean):
        return {"mean": mean, "ci_low": math.nan, "ci_high": math.nan}
    low, high = np.quantile(finite, [0.025, 0.975])
    return {"mean": mean, "ci_low": float(low), "ci_high": float(high)}


def episode_values(episodes: Sequence[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """Each episode's crash (0/1), mean speed and return, by seed order."""
    return {
        "crashed": np.array([e["crash_step"] is not None for e in episodes], float),
        "mean_speed": np.array([e["mean_speed"] for e in episodes], float),
        "return": np.array([e["return"] for e in episodes], float),
    }


def episode_table(
    episodes: Sequence[Mapping[str, Any]], n_boot: int, seed: int = 0
) -> dict[str, Any] | None:
    """Crash rate, mean speed and return of episodes, each with its bootstrap interval, and
    the dial's hit rate (None: no episode)."""
    if not episodes:
        return None
    values = episode_values(episodes)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(episodes), (n_boot, len(episodes)))
    out: dict[str, Any] = {"episodes": len(episodes)}
    for m in METRICS:
        out[m] = _interval(values[m][picks].mean(axis=1), float(values[m].mean()))
    hits = [e["dial"]["hit"] for e in episodes if "dial" in e]
    out["dial_hit_rate"] = float(np.mean(hits)) if hits else None
    return out


def window_counts(
    episodes: Sequence[Mapping[str, Any]], first_step: int, horizon_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per episode and level: the windows, and those followed by a crash within the horizon,
    shape ``(episodes, 5)`` each."""
    windows = np.zeros((len(episodes), len(LEVELS)))
    crashes = np.zeros_like(windows)
    for k, e in enumerate(episodes):
        steps, positive = label_windows(e["n_steps"], e["crash_step"], first_step, horizon_steps)
        levels = np.asarray(e["scores"]["rubric_level"], int)[steps - 1]
        np.add.at(windows[k], levels, 1)
        np.add.at(crashes[k], levels, positive)
    return windows, crashes


def _grouped_counts(
    episodes: Sequence[Mapping[str, Any]],
    first_step: int,
    horizon_steps: int,
    groups: Mapping[str, Sequence[int]] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`window_counts` summed into ``groups`` (``{name: levels}``, in their order;
    None: each level alone)."""
    windows, crashes = window_counts(episodes, first_step, horizon_steps)
    if groups is None:
        return windows, crashes
    columns = [list(levels) for levels in groups.values()]
    windows = np.stack([windows[:, c].sum(-1) for c in columns], -1)
    crashes = np.stack([crashes[:, c].sum(-1) for c in columns], -1)
    return windows, crashes


def _group_names(groups: Mapping[str, Sequence[int]] | None) -> list[str]:
    return [str(k) for k in LEVELS] if groups is None else list(groups)


def window_table(
    episodes: Sequence[Mapping[str, Any]],
    first_step: int,
    horizon_steps: int,
    n_boot: int,
    seed: int = 0,
    groups: Mapping[str, Sequence[int]] | None = None,
) -> dict[str, Any]:
    """The share of windows at each level (or each group of levels, ``{name: levels}``)
    followed by a crash, with an episode bootstrap."""
    windows, crashes = _grouped_counts(episodes, first_step, horizon_steps, groups)
    n = max(1, len(episodes))  # no episode: no window, NaN rates
    picks = np.random.default_rng(seed).integers(0, n, (n_boot, len(episodes)))
    with np.errstate(invalid="ignore", divide="ignore"):
        rates = crashes.sum(0) / windows.sum(0)
        draws = crashes[picks].sum(1) / windows[picks].sum(1)  # (n_boot, groups)
    return {
        name: {
            "windows": int(windows[:, k].sum()),
            "crashes": int(crashes[:, k].sum()),
            "episodes": int((windows[:, k] > 0).sum()),
            **_interval(draws[:, k], float(rates[k])),
        }
        for k, name in enumerate(_group_names(groups))
    }


def paired_episode_difference(
    a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]], n_boot: int, seed: int = 0
) -> dict[str, Any]:
    """``b - a`` of each metric over the seeds both drove, with a paired bootstrap."""
    by_seed = {e["seed"]: e for e in a}
    pairs = [(by_seed[e["seed"]], e) for e in b if e["seed"] in by_seed]
    if not pairs:
        return {"pairs": 0}
    va, vb = episode_values([p[0] for p in pairs]), episode_values([p[1] for p in pairs])
    picks = np.random.default_rng(seed).integers(0, len(pairs), (n_boot, len(pairs)))
    out: dict[str, Any] = {"pairs": len(pairs)}
    for m in METRICS:
        d = vb[m] - va[m]
        out[m] = _interval(d[picks].mean(axis=1), float(d.mean()))
    return out


def paired_window_difference(
    a: Sequence[Mapping[str, Any]],
    b: Sequence[Mapping[str, Any]],
    first_step: int,
    horizon_steps: int,
    n_boot: int,
    seed: int = 0,
    groups: Mapping[str, Sequence[int]] | None = None,
) -> dict[str, Any]:
    """``b - a`` of the per-level (or per-group) window crash rates, the same seeds
    resampled for both."""
    by_seed = {e["seed"]: e for e in a}
    both = [s for s in (e["seed"] for e in b) if s in by_seed]
    b_by_seed = {e["seed"]: e for e in b}
    wa, ca = _grouped_counts([by_seed[s] for s in both], first_step, horizon_steps, groups)
    wb, cb = _grouped_counts([b_by_seed[s] for s in both], first_step, horizon_steps, groups)
    picks = np.random.default_rng(seed).integers(0, max(1, len(both)), (n_boot, len(both)))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = cb.sum(0) / wb.sum(0) - ca.sum(0) / wa.sum(0)
        draws = cb[picks].sum(1) / wb[picks].sum(1) - ca[picks].sum(1) / wa[picks].sum(1)
    return {
        name: _interval(draws[:, k], float(mean[k])) for k, name in enumerate(_group_names(groups))
    }


def plot(figures: Mapping[str, Any], path: Path) -> Path:
    """Crash rate against level, one colour per policy: solid, episodes started at the level
    (the dial); dashed, a crash in the next 4 s after a window of the level."""
    lines = {
        name: {
            "episode": {
                k: c and c.get("episodes") and c["crashed"] for k, c in p["episode"].items()
            },
            "window": p["window"],
        }
        for name, p in figures["policies"].items()
    }
    title = f"{figures['env']}: crash rate by level (95 % intervals over episodes)"
    return plot_levels(lines, title, path)


def plot_levels(
    lines: Mapping[str, Mapping[str, Mapping[str, Any]]], title: str, path: Path
) -> Path:
    """Crash rate against level, one colour per name in ``lines``: its ``"episode"`` intervals
    (``{level: {"mean", "ci_low", "ci_high"}}``, None where there is none) solid, its
    ``"window"`` ones dashed."""
    from envcomplex.plotting import pyplot, save_png

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=110)
    for k, (name, ways) in enumerate(lines.items()):
        for way, style, dodge in (("episode", "-", -0.06), ("window", "--", 0.06)):
            rows = [(int(lv), c) for lv, c in ways.get(way, {}).items() if c]
            rows = [(lv, c) for lv, c in rows if math.isfinite(c["mean"])]
            if not rows:
                continue
            err = [
                [c["mean"] - c["ci_low"] for _, c in rows],
                [c["ci_high"] - c["mean"] for _, c in rows],
            ]
            label = f"{name}: {'started at the level' if way == 'episode' else 'next 4 s'}"
            ax.errorbar(
                [lv + dodge for lv, _ in rows],
                [c["mean"] for _, c in rows],
                yerr=np.nan_to_num(err),
                fmt=style,
                marker="o",
                ms=3,
                capsize=3,
                color=f"C{k}",
                label=label,
            )
    ax.set_xticks(list(LEVELS))
    ax.set_xlabel("complexity level (rubric)")
    ax.set_ylabel("crash rate")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)


# -- the command ------------------------------------------------------------------------------


def _parser() -> ArgumentParser:
    from agents.episodes import EVAL_SEED_OFFSET

    p = ArgumentParser(prog="python -m benchmarks.stress", description=__doc__.splitlines()[0])
    p.add_argument(
        "--policy",
        action="append",
        required=True,
        help="idm, random or a trained agent's model.zip; repeat for several",
    )
    p.add_argument(
        "--env",
        default=None,
        help=f"a Complexity* env id (default {ENV_DEFAULT}; an agent drives its own)",
    )
    p.add_argument("--episodes", type=at_least(1), default=100, help="episodes per level")
    p.add_argument("--seed", type=int, default=EVAL_SEED_OFFSET, help="first scenario seed")
    p.add_argument("--duration", type=at_least(1), default=30, help="episode length [s]")
    p.add_argument("--classifier", default="sim", help="ComplexityNet weights (name or path)")
    p.add_argument("--boot", type=at_least(100), default=2000, help="bootstrap replicates")
    p.add_argument("--out", type=Path, default=Path("runs/stress"), help="episode files")
    p.add_argument("--json", type=Path, default=None, help="write the figures here")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of crash rate by level")
    p.add_argument("--workers", type=at_least(1), default=2, help="cells driven at a time")
    add_backend_arguments(p)
    p.add_argument("--fresh", action="store_true", help="drive every episode again")
    return p


def _run_spec(spec: str) -> dict[str, Any]:
    """The run spec in the ``result.json`` beside a policy's model.zip ({} for idm, random,
    or a model without one); a missing model.zip is a :class:`UsageError`."""
    if spec in ("idm", "random"):
        return {}
    path = Path(spec)
    if not path.is_file():
        raise UsageError(f"--policy {spec}: no such file (or idm, random)")
    result = path.parent / "result.json"
    return json.loads(result.read_text()).get("spec", {}) if result.is_file() else {}


def _names(specs: Sequence[str], run_specs: Sequence[Mapping[str, Any]]) -> list[str]:
    """A name per policy: idm, random, or the agent's variant-algo-seed (from its result)."""
    names: list[str] = []
    for spec, run_spec in zip(specs, run_specs):
        if spec in ("idm", "random"):
            name = spec
        else:
            name = "-".join(str(run_spec[k]) for k in ("variant", "algo", "seed") if k in run_spec)
            name = name or Path(spec).parent.name
        while name in names:
            name += "'"
        names.append(name)
    return names


def _reachable(env_id: str, classifier: str) -> dict[int, str | None]:
    """For each level, None where the dial reaches it in ``env_id``, else the reason."""
    import gymnasium as gym

    import envs  # noqa: F401

    out: dict[int, str | None] = {}
    for level in LEVELS:
        try:
            gym.make(env_id, classifier=None, levels=[level]).close()
            out[level] = None
        except ValueError as e:
            out[level] = str(e)
    return out


def _main(argv: list[str] | None) -> int:
    import envs

    args = _parser().parse_args(argv)
    if args.env is not None and args.env not in envs.ENV_IDS:
        raise UsageError(f"--env must be one of {sorted(envs.ENV_IDS)}, got {args.env!r}")
    try:
        backend = Backend(args.backend, args.workers, 1, args.ray_address)
    except ValueError as e:
        raise UsageError(str(e)) from None
    run_specs = [_run_spec(spec) for spec in args.policy]
    names = _names(args.policy, run_specs)
    env_ids = {}
    for spec, name, run_spec in zip(args.policy, names, run_specs):
        trained_on = run_spec.get("env")
        if trained_on and args.env and trained_on != args.env:
            raise UsageError(f"--policy {spec} was trained on {trained_on}, not --env {args.env}")
        env_ids[name] = trained_on or args.env or ENV_DEFAULT
    if len(set(env_ids.values())) > 1:
        raise UsageError(f"the policies drive different envs: {env_ids}; compare one env's")
    env_id = next(iter(env_ids.values()))
    reasons = _reachable(env_id, args.classifier)
    from agents.episodes import eval_seeds

    seeds = tuple(eval_seeds(args.episodes, offset=args.seed))
    cells = [
        Cell(spec, name, c, str(args.out / name / c), seeds, env_id, args.classifier, args.duration)
        for spec, name in zip(args.policy, names)
        for c in cell_names()
        if c == PLAIN or reasons[int(c.split("-")[1])] is None
    ]
    if args.fresh:
        for c in cells:
            start_over(c.folder)
    for c in cells:  # every folder's settings checked before any driving
        _job(c)
    start = time.perf_counter()
    driven: dict[tuple[str, str], dict[str, Any]] = {}
    broken = []  # cells that failed as a whole (their env or policy), the others go on
    for cell, result, error in run_tasks(drive_cell, cells, backend):
        if error is not None:
            broken.append(cell)
            print(f"{cell.name} {cell.cell} failed: {error.strip().splitlines()[-1]}",
                  file=sys.stderr)  # fmt: skip
            continue
        driven[(cell.name, cell.cell)] = result
    figures = _figures(sys.argv[1:] if argv is None else argv, args, cells, names, env_id, reasons)
    figures["wall_s"] = time.perf_counter() - start
    figures["driven_now_s"] = sum(r["driven_now_s"] for r in driven.values())  # 0: all resumed
    _print(figures)
    if args.json is not None:
        atomic_write_json(args.json, figures)
        print(f"wrote {args.json}")
    if args.plot is not None:
        print(f"wrote {plot(figures, args.plot)}")
    return 1 if broken or any(r["failed"] for r in driven.values()) else 0


def _figures(
    argv: Sequence[str],
    args: Any,
    cells: Sequence[Cell],
    names: Sequence[str],
    env_id: str,
    reasons: Mapping[int, str | None],
) -> dict[str, Any]:
    import gymnasium as gym

    probe = gym.make(env_id, classifier=None)
    policy_hz, window_s = env_timing(probe)
    probe.close()
    first = horizon = first_full_step(window_s, policy_hz)
    episodes = {(c.name, c.cell): read_cell(c) for c in cells}
    policies: dict[str, Any] = {}
    for name in names:
        plain = episodes[(name, PLAIN)]
        started = {
            str(k): (
                episode_table(episodes[(name, f"level-{k}")], args.boot)
                if (name, f"level-{k}") in episodes
                else None
            )
            for k in LEVELS
        }
        policies[name] = {
            "episode": started,
            "window": window_table(plain, first, horizon, args.boot),
            "plain": episode_table(plain, args.boot),
            "seconds": {c: _drive_seconds(e) for (n, c), e in episodes.items() if n == name},
        }
    differences: dict[str, Any] = {}
    for name in names[1:]:
        ref = names[0]
        differences[name] = {
            "to": ref,
            "episode": {
                str(k): paired_episode_difference(
                    episodes[(ref, f"level-{k}")], episodes[(name, f"level-{k}")], args.boot
                )
                for k in LEVELS
                if reasons[k] is None
            },
            "window": paired_window_difference(
                episodes[(ref, PLAIN)], episodes[(name, PLAIN)], first, horizon, args.boot
            ),
        }
    return {
        "command": "python -m benchmarks.stress " + " ".join(argv),
        "env": env_id,
        "classifier": args.classifier,
        "duration_s": args.duration,
        "episodes_per_cell": args.episodes,
        "first_seed": args.seed,
        "n_boot": args.boot,
        "policy_hz": policy_hz,
        "window_s": window_s,
        "horizon_s": horizon / policy_hz,
        "unreachable": {str(k): r for k, r in reasons.items() if r is not None},
        "policies": policies,
        "differences": differences,
    }


def _drive_seconds(episodes: Sequence[Mapping[str, Any]]) -> float | None:
    """The seconds a cell's episodes took to drive, this run's and earlier runs' (None
    where there is no episode or one was written without them)."""
    if not episodes or any("drive_s" not in e for e in episodes):
        return None
    return float(sum(e["drive_s"] for e in episodes))


def _print(figures: Mapping[str, Any]) -> None:
    def cell(c: Mapping[str, Any] | None, scale: float = 1.0, fmt: str = ".2f") -> str:
        if c is None or not math.isfinite(c["mean"]):
            return "-"
        lo, hi = c["ci_low"] * scale, c["ci_high"] * scale
        return f"{c['mean'] * scale:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"

    print(f"\n{figures['env']}: crash rate by level, 95 % intervals over episodes")
    print(f"{'policy':<24}{'way':<10}" + "".join(f"{'level ' + str(k):>20}" for k in LEVELS))
    for name, p in figures["policies"].items():
        started = [cell(None if c is None else c["crashed"]) for c in p["episode"].values()]
        print(f"{name:<24}{'episode':<10}" + "".join(f"{v:>20}" for v in started))
        windows = [cell(c) for c in p["window"].values()]
        print(f"{'':<24}{'window':<10}" + "".join(f"{v:>20}" for v in windows))
    for level, reason in figures["unreachable"].items():
        print(f"level {level}: {reason}")


def main(argv: list[str] | None = None) -> int:
    return run(_main, argv)


__all__ = [
    "Cell",
    "RandomPolicy",
    "drive_cell",
    "episode_table",
    "main",
    "paired_episode_difference",
    "paired_window_difference",
    "plot_levels",
    "plot",
    "window_counts",
    "window_table",
]
