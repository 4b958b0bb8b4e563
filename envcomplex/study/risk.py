"""Does the predicted complexity warn of a crash? ROC AUC of complexity and simple baselines.

    python -m benchmarks.complexity_risk --episodes 300 --json risk.json --plot risk.png
    python -m benchmarks.complexity_risk --policy RUN_DIR/model.zip   # and a trained agent

Held-out episodes of ComplexityHighway-v0 (oracle detector, the shipped classifier) are
driven by fixed policies: ``idm`` (highway-env's IDM + MOBIL drives the ego, as in the
dataset) and, with ``--policy``, a trained SB3 agent on the observation it was trained on.
Each policy step ``t`` from ``window_s`` on ends a window ``(t - window_s, t]``. It is a
sample while the ego has not crashed by ``t``: the rubric adds points for a crash, so a
window that holds the crash would predict it trivially. It is positive at horizon ``H`` if
the ego crashes in ``(t, t + H]``; a window whose horizon runs past the end of an episode
without a crash is left out (its label is not known).

Scores of a window, higher meaning riskier (:data:`SCORES`): the classifier's expected level,
level and probabilities; the rubric's level and score; the inverse time-to-collision with
the vehicles ahead in the ego's lane, the nearest vehicle's distance (negated), and the
vehicles in view. Each gets a ROC AUC (Mann-Whitney, ties count half) with a 95 % bootstrap
interval that resamples episodes (the windows of one episode are correlated), per horizon,
per condition, overall and within the crashed episodes alone, and its paired difference
to the AUC of ``inverse_ttc``. Each episode is written to its own file under ``--out``; a rerun
skips the episodes already there.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from envcomplex.cli import ArgumentParser
from envcomplex.io import atomic_write_json
from envcomplex.jobs import Job, start_over
from envcomplex.plotting import pyplot, save_png
from envcomplex.study.roc import (
    MIN_CRASH_EPISODES,
    bootstrap_aucs,
    env_timing,
    first_full_step,
    label_windows,
    roc_auc,
)

SCORES = {
    "predicted_expected": "classifier: expected level, sum_k k p_k",
    "predicted_level": "classifier: its level (arg-max)",
    "predicted_p_ge2": "classifier: P(level >= 2)",
    **{f"predicted_p{k}": f"classifier: P(level = {k})" for k in range(5)},
    "rubric_level": "rubric: its level of the window",
    "rubric_score": "rubric: its score of the window",
    "inverse_ttc": "1 / time-to-collision with the vehicles ahead in the ego's lane [1/s]",
    "neg_nearest_distance": "minus the nearest vehicle's centre distance [m]",
    "vehicles_in_view": "the oracle's boxes in the window's last keyframe",
}
SCENARIOS: dict[str, dict[str, Any]] = {
    "default": {},  # ComplexityHighway-v0's own ranges
    # dense traffic, mostly aggressive drivers, few lanes: where an IDM ego crashes most
    "aggressive": {
        "aggressive_share": (0.8, 1.0),
        "vehicles_density": (1.5, 2.5),
        "vehicles_count": (30, 50),
        "lanes_count": (2, 3),
    },
}
CONDITIONS = ("day", "night", "rain")
# the sets of windows an AUC is taken on: all, each condition, and the crashed episodes'
# alone (whether a score times the crash, rather than telling crashing episodes apart)
CELLS = ("overall", *CONDITIONS, "crashed_episodes")
REFERENCE = "inverse_ttc"  # the baseline every score's AUC is compared with, paired
NO_VEHICLE_M = 1000.0  # the nearest distance when the ego is alone [m]
_IDLE = 1  # highway-env's DiscreteMetaAction IDLE (the IDM ego ignores its action)

# -- what the simulator shows at a step -------------------------------------------------------


def scene_scores(ego: Any, vehicles: Sequence[Any]) -> dict[str, float]:
    """``inverse_ttc`` and ``neg_nearest_distance`` of the ego among ``vehicles``.

    In the frame of the ego's lane, a vehicle is ahead in the lane if its centre is ahead of
    the ego's and its body overlaps the lane (``|lateral| < (lane width + its width) / 2``,
    so one changing into the lane counts). Its gap is the distance between the centres less
    half of both lengths (at least 0.1 m); the closing speed is the difference of the speeds
    along the lane. ``inverse_ttc`` is the largest closing speed / gap (0: nothing closes in).
    """
    lane = ego.road.network.get_lane(ego.lane_index)
    s_ego, _ = lane.local_coordinates(ego.position)
    u_ego = ego.speed * math.cos(ego.heading - lane.heading_at(s_ego))
    inverse_ttc, nearest = 0.0, NO_VEHICLE_M
    for other in vehicles:
        if other is ego:
            continue
        nearest = min(nearest, float(np.linalg.norm(np.subtract(other.position, ego.position))))
        s, lateral = lane.local_coordinates(other.position)
        if s <= s_ego or abs(lateral) >= (lane.width_at(s) + other.WIDTH) / 2:
            continue
        gap = max(s - s_ego - (ego.LENGTH + other.LENGTH) / 2, 0.1)
        closing = u_ego - other.speed * math.cos(other.heading - lane.heading_at(s))
        inverse_ttc = max(inverse_ttc, closing / gap)
    return {"inverse_ttc": float(inverse_ttc), "neg_nearest_distance": -nearest}


def step_scores(env: Any, info: Mapping[str, Any]) -> dict[str, float]:
    """Every score of :data:`SCORES` after a policy step of a ComplexityHighway-v0 env."""
    probs = np.asarray(info["complexity"]["probs"], np.float64)
    base = env.unwrapped
    out = {
        "predicted_expected": float(info["complexity"]["expected"]),
        "predicted_level": float(info["complexity"]["level"]),
        "predicted_p_ge2": float(probs[2:].sum()),
        **{f"predicted_p{k}": float(p) for k, p in enumerate(probs)},
        "rubric_level": float(info["complexity_true"]),
        "rubric_score": float(info["complexity_true_score"]),
        **scene_scores(base.vehicle, base.road.vehicles),
        "vehicles_in_view": float(len(env.get_wrapper_attr("last_detection").boxes)),
    }
    return out


# -- policies and episodes --------------------------------------------------------------------


class IdmPolicy:
    """highway-env's IDM + MOBIL model drives the ego, as it drives the other traffic."""

    name = "idm"

    def reset(self, env: Any, seed: int) -> None:
        from envcomplex.sim.drive import make_idm_ego

        make_idm_ego(env)

    def act(self, obs: Any) -> int:
        return _IDLE


class AgentPolicy:
    """A trained SB3 agent's deterministic policy."""

    def __init__(self, model: Any, name: str) -> None:
        self.model, self.name = model, name

    def reset(self, env: Any, seed: int) -> None:
        pass

    def act(self, obs: Any) -> Any:
        return self.model.predict(obs, deterministic=True)[0]


def run_episode(env: Any, policy: Any, seed: int) -> dict[str, Any]:
    """Drive one episode from ``reset(seed=seed)``; its condition, crash, return, mean speed,
    step scores and, where the env has the complexity dial, its ``info["dial"]``.

    ``crash_step`` is the policy step (1-based) during which the ego crashed, None if never;
    ``scores[name][t - 1]`` is the score of the window ending at step ``t``.
    """
    obs, info = env.reset(seed=seed)
    dial = info.get("dial")
    policy.reset(env, seed)
    scores: dict[str, list[float]] = {name: [] for name in SCORES}
    crash_step, done, total, speeds = None, False, 0.0, []
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
        total += float(reward)
        speeds.append(float(env.unwrapped.vehicle.speed))
        for name, value in step_scores(env, info).items():
            scores[name].append(value)
        if crash_step is None and env.unwrapped.vehicle.crashed:
            crash_step = len(scores["rubric_level"])
    return {
        "seed": seed,
        "condition": str(env.get_wrapper_attr("condition")),
        "n_steps": len(scores["rubric_level"]),
        "crash_step": crash_step,
        "return": total,
        "mean_speed": float(np.mean(speeds)),
        **({} if dial is None else {"dial": dial}),
        "scores": scores,
    }


def make_env(
    classifier: str,
    scenario: str,
    duration_s: int,
    env_id: str = "ComplexityHighway-v0",
    env_kwargs: Mapping[str, Any] | None = None,
) -> Any:
    """``env_id`` with the oracle detector and ``classifier``, the named scenario ranges and
    episodes of ``duration_s`` (``env_kwargs``: a trained agent's own, e.g. its reward)."""
    from dataclasses import replace

    import gymnasium as gym

    import envs  # noqa: F401  (registers the Complexity* ids)
    from envs.options import EnvOptions

    options = EnvOptions.from_kwargs(env_kwargs or {})
    options = replace(options, classifier=classifier, detector="oracle")
    config, ranges = {"duration": duration_s}, dict(SCENARIOS[scenario])
    return gym.make(env_id, config=config, scenario=ranges, **options.to_kwargs())


def load_agent(path: Path, algo: str | None) -> tuple[Any, dict[str, Any]]:
    """A trained SB3 model and the run's spec (from ``result.json`` beside it, if there)."""
    if not path.is_file():
        raise ValueError(f"--policy {path}: no such file")
    result = path.parent / "result.json"
    spec = json.loads(result.read_text()).get("spec", {}) if result.is_file() else {}
    algo = algo or spec.get("algo")
    if algo not in ("dqn", "ppo"):
        raise ValueError(
            f"--policy {path}: say its algorithm with --algo dqn|ppo (no result.json beside "
            f"it names one), got {algo!r}"
        )
    from stable_baselines3 import DQN, PPO

    return (DQN if algo == "dqn" else PPO).load(path, device="cpu"), {**spec, "algo": algo}


def agent_env(
    model: Any,
    spec: Mapping[str, Any],
    classifier: str,
    scenario: str,
    duration_s: int,
    levels: Sequence[int] | None = None,
) -> Any:
    """The env a trained agent drives: its training env and variant, with perception on
    (the variant's observation is unchanged; ``info`` then carries the prediction), and the
    complexity dial at ``levels`` if given."""
    from agents.variants import VariantObservation

    env_id = spec.get("env", "ComplexityHighway-v0")
    if not str(env_id).startswith("Complexity"):
        raise ValueError(f"--policy: the agent was trained on {env_id}, not a Complexity* env")
    env_kwargs = dict(spec.get("env_kwargs") or {})
    if levels is not None:
        env_kwargs["levels"] = list(levels)
    env = make_env(classifier, scenario, duration_s, env_id, env_kwargs)
    env = VariantObservation(env, spec.get("variant", "baseline"), seed=int(spec.get("seed", 0)))
    if env.observation_space != model.observation_space:
        raise ValueError(
            f"--policy: the agent observes {model.observation_space}, its env gives "
            f"{env.observation_space}"
        )
    return env


# -- the figures ------------------------------------------------------------------------------


def samples(
    episodes: Sequence[Mapping[str, Any]], horizon_steps: int, first_step: int
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
    """Every sample window of ``episodes`` at one horizon: ``(scores, labels, episode index,
    condition)``."""
    scores: dict[str, list[np.ndarray]] = {name: [] for name in SCORES}
    labels, which, conditions = [], [], []
    for k, episode in enumerate(episodes):
        steps, y = label_windows(
            episode["n_steps"], episode["crash_step"], first_step, horizon_steps
        )
        for name in SCORES:
            scores[name].append(np.asarray(episode["scores"][name], np.float64)[steps - 1])
        labels.append(y)
        which.append(np.full(len(y), k))
        conditions.append(np.full(len(y), episode["condition"]))
    join = lambda parts, dtype: np.concatenate(parts) if parts else np.zeros(0, dtype)  # noqa: E731
    return (
        {name: join(v, float) for name, v in scores.items()},
        join(labels, bool),
        join(which, int),
        join(conditions, str),
    )


def horizon_steps(horizon_s: float, policy_hz: float) -> int:
    """A horizon in policy steps; it must be a whole number of them."""
    steps = horizon_s * policy_hz
    if horizon_s <= 0 or not math.isclose(steps, round(steps)):
        raise ValueError(
            f"a horizon must be a positive whole number of policy steps ({policy_hz:g} Hz), "
            f"got {horizon_s:g} s"
        )
    return int(round(steps))


def risk_table(
    episodes: Sequence[Mapping[str, Any]],
    horizons_s: Sequence[float],
    first_step: int,
    policy_hz: float = 1.0,
    n_boot: int = 2000,
    seed: int = 0,
) -> dict[str, dict[str, dict[str, dict[str, Any]]]]:
    """``{horizon_s: {cell: {score: AucInterval.to_dict()}}}`` for the :data:`CELLS`; every
    cell resamples its own episodes."""
    out: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    for h in horizons_s:
        scores, labels, which, conditions = samples(
            episodes, horizon_steps(h, policy_hz), first_step
        )
        crashed = np.array([e["crash_step"] is not None for e in episodes], bool)
        out[f"{h:g}"] = {}
        for cell in CELLS:
            if cell == "overall":
                keep = np.ones(len(labels), bool)
            elif cell == "crashed_episodes":  # negatives only from windows long before a crash
                keep = crashed[which] if len(which) else np.zeros(0, bool)
            else:
                keep = conditions == cell
            table = bootstrap_aucs(
                {name: v[keep] for name, v in scores.items()},
                labels[keep],
                which[keep],
                n_boot,
                seed=seed,
                reference=REFERENCE,
            )
            out[f"{h:g}"][cell] = {name: a.to_dict() for name, a in table.items()}
    return out


PLOTTED = (
    "predicted_expected",
    "predicted_p_ge2",
    "rubric_score",
    "inverse_ttc",
    "neg_nearest_distance",
    "vehicles_in_view",
)


def plot_roc(
    by_policy: Mapping[str, Sequence[Mapping[str, Any]]],
    horizons_s: Sequence[float],
    first_step: int,
    path: Path,
    policy_hz: float = 1.0,
) -> Path:
    """ROC curves of the :data:`PLOTTED` scores: a row per policy and horizon, a column per
    cell (overall, day, night, rain), each panel titled with its crashed episodes. A policy
    that never crashed has no curve and gets no row (unless no policy crashed)."""
    from sklearn.metrics import roc_curve

    plt = pyplot()
    crashing = [n for n, eps in by_policy.items() if any(e["crash_step"] is not None for e in eps)]
    rows = [(name, h) for name in crashing or list(by_policy) for h in horizons_s]
    cells = ("overall", *CONDITIONS)
    fig, axes = plt.subplots(
        len(rows), len(cells), figsize=(3.2 * len(cells), 3.0 * len(rows)), squeeze=False
    )
    for r, (name, h) in enumerate(rows):
        scores, labels, which, conditions = samples(
            by_policy[name], horizon_steps(h, policy_hz), first_step
        )
        for c, cell in enumerate(cells):
            ax = axes[r, c]
            keep = np.ones(len(labels), bool) if cell == "overall" else conditions == cell
            y = labels[keep]
            crashed = len(np.unique(which[keep][y]))
            ax.plot([0, 1], [0, 1], color="#999999", lw=0.8, ls="--")
            if y.any() and not y.all():
                for score in PLOTTED:
                    fpr, tpr, _ = roc_curve(y, scores[score][keep])
                    ax.plot(
                        fpr, tpr, lw=1.2, label=f"{score} {roc_auc(scores[score][keep], y):.2f}"
                    )
                ax.legend(fontsize=6, loc="lower right")
            ax.set_title(f"{name}, {h:g} s, {cell}: {crashed} crashes", fontsize=9)
            ax.set_xlabel("false positive rate", fontsize=8)
            ax.set_ylabel("true positive rate", fontsize=8)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)


# -- the command ------------------------------------------------------------------------------


def _recorded(folder: Path) -> dict[str, Any] | None:
    """The settings of a folder made before ``job.json``: its ``settings.json``."""
    saved = folder / "settings.json"
    return json.loads(saved.read_text()) if saved.is_file() else None


def _job(folder: Path, settings: Mapping[str, Any]) -> Job:
    """A policy's folder of episodes as a job: a rerun with other settings is refused."""
    return Job(folder, "benchmarks.complexity_risk", settings, recorded=_recorded(folder))


def drive_episodes(
    job: Job, env_maker: Any, policy: Any, seeds: Sequence[int]
) -> tuple[list[dict[str, Any]], float, int, list[str]]:
    """Every episode of ``seeds``: read if written before, else driven and written into the
    job's folder; also the seconds and steps driven now, and the seeds whose episode failed
    (listed in ``skipped.csv``)."""
    folder = job.out
    todo = job.plan(seeds, key=str, done=lambda s: (folder / f"{s}.json").is_file())
    spent_s, steps, env = 0.0, 0, None
    bar = job.progress(len(todo), policy.name, "episode", disable=not todo)
    for seed in todo:
        env = env or env_maker()
        start = time.perf_counter()
        try:
            episode = run_episode(env, policy, seed)
        except Exception as e:  # one broken episode must not lose the others
            job.fail(str(seed), "error", f"{type(e).__name__}: {e}")
            env.close()
            env = None  # a fresh env for the next episode
            continue
        finally:
            bar.update(1)
        episode["drive_s"] = time.perf_counter() - start  # what it cost, kept for a resume
        spent_s += episode["drive_s"]
        steps += episode["n_steps"]
        atomic_write_json(folder / f"{seed}.json", episode)
    bar.close()
    if env is not None:
        env.close()
    job.finish()
    done = [s for s in seeds if (folder / f"{s}.json").is_file()]
    episodes = [json.loads((folder / f"{s}.json").read_text()) for s in done]
    return episodes, spent_s, steps, [row.item for row in job.failed()]


def _summary(episodes: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    crashed = [e for e in episodes if e["crash_step"] is not None]
    return {
        "episodes": len(episodes),
        "crashed": len(crashed),
        "crash_rate": len(crashed) / len(episodes),
        "policy_steps": sum(e["n_steps"] for e in episodes),
        "episodes_by_condition": {
            c: sum(e["condition"] == c for e in episodes) for c in CONDITIONS
        },
        "crashed_by_condition": {c: sum(e["condition"] == c for e in crashed) for c in CONDITIONS},
        "crash_steps": sorted(e["crash_step"] for e in crashed),
    }


def _print_table(name: str, table: Mapping[str, Any]) -> None:
    """A score per row, a cell per column; cells with too few crashes marked ``*``."""
    for h, cells in table.items():
        print(f"\n{name}, crash within {h} s: AUC [95 % interval]")
        counts = {cell: next(iter(by_score.values())) for cell, by_score in cells.items()}
        print(f"{'':<22}" + "".join(f"{cell:>22}" for cell in cells))
        windows = [f"{a['n_pos']}/{a['n_neg']}" for a in counts.values()]
        print(f"{'windows pos/neg':<22}" + "".join(f"{w:>22}" for w in windows))
        crashes = [
            f"{a['n_crash_episodes']}{'' if a['readable'] else '*'}" for a in counts.values()
        ]
        print(f"{'crashed episodes':<22}" + "".join(f"{c:>22}" for c in crashes))
        for score in SCORES:
            row = [cells[cell][score] for cell in cells]
            shown = [f"{a['auc']:.2f} [{a['low']:.2f}, {a['high']:.2f}]" for a in row]
            print(f"{score:<22}" + "".join(f"{v:>22}" for v in shown))
    print(f"* fewer than {MIN_CRASH_EPISODES} crashed episodes: not to be read")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from agents.episodes import EVAL_SEED_OFFSET, eval_seeds

    p = ArgumentParser(
        prog="python -m benchmarks.complexity_risk", description=__doc__.splitlines()[0]
    )
    p.add_argument("--json", type=Path, default=None, help="write the figures to this file")
    p.add_argument("--episodes", type=int, default=200, help="held-out episodes per policy")
    p.add_argument("--seed", type=int, default=EVAL_SEED_OFFSET, help="first scenario seed")
    p.add_argument("--horizons", type=float, nargs="+", default=[2.0, 4.0], help="horizons [s]")
    p.add_argument("--scenario", default="default", help=f"scenario ranges: {', '.join(SCENARIOS)}")
    p.add_argument("--duration", type=int, default=30, help="episode length [s]")
    p.add_argument("--classifier", default="sim", help="ComplexityNet weights (name or path)")
    p.add_argument("--policy", type=Path, default=None, help="a trained agent's model.zip")
    p.add_argument(
        "--algo", default=None, help="dqn or ppo; unset: the algo in result.json beside --policy"
    )
    p.add_argument("--boot", type=int, default=2000, help="bootstrap replicates")
    p.add_argument("--out", type=Path, default=Path("runs/complexity_risk"), help="episode files")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of the ROC curves")
    p.add_argument(
        "--fresh",
        action="store_true",
        help="start over: delete the episodes --out holds for these policies and drive them again",
    )
    args = p.parse_args(argv)
    try:
        return _run(args, eval_seeds)
    except (ValueError, FileNotFoundError) as err:  # bad input: one line, no traceback
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None


def _run(args: Any, eval_seeds: Any) -> dict[str, Any]:
    import torch

    if args.episodes < 1 or args.boot < 10 or args.duration < 1:
        raise ValueError(
            f"--episodes and --duration must be >= 1 and --boot >= 10, got {args.episodes}, "
            f"{args.duration}, {args.boot}"
        )
    if args.scenario not in SCENARIOS:
        raise ValueError(f"--scenario must be one of {sorted(SCENARIOS)}, got {args.scenario!r}")
    torch.set_num_threads(1)
    seeds = eval_seeds(args.episodes, offset=args.seed)
    common = {"classifier": args.classifier, "scenario": args.scenario, "duration_s": args.duration}
    runs = [
        ("idm", IdmPolicy(), lambda: make_env(args.classifier, args.scenario, args.duration), {})
    ]
    if args.policy is not None:
        model, spec = load_agent(args.policy, args.algo)
        name = f"{spec.get('variant', 'agent')}-{spec['algo']}"
        runs.append(
            (
                name,
                AgentPolicy(model, name),
                lambda: agent_env(model, spec, args.classifier, args.scenario, args.duration),
                {"policy": str(args.policy.resolve()), "spec": spec},
            )
        )
    probe = make_env(args.classifier, args.scenario, args.duration)
    policy_hz, window_s = env_timing(probe)
    probe.close()
    first_step = first_full_step(window_s, policy_hz)
    for h in args.horizons:
        horizon_steps(h, policy_hz)
    by_policy, figures = {}, {}
    if args.fresh:  # start over: each policy's episodes driven before go
        for name, *_ in runs:
            start_over(args.out / name, "settings.json")
    jobs = {name: _job(args.out / name, {**common, **extra}) for name, _, _, extra in runs}
    for name, policy, env_maker, _ in runs:  # every folder checked before any driving
        episodes, spent_s, steps, failed = drive_episodes(jobs[name], env_maker, policy, seeds)
        if not episodes:
            raise RuntimeError(f"{name}: every episode failed ({jobs[name].out / 'skipped.csv'})")
        by_policy[name] = episodes
        table = risk_table(episodes, args.horizons, first_step, policy_hz, args.boot)
        figures[name] = {
            **_summary(episodes),
            "driven_now_s": spent_s,
            "driven_now_steps": steps,
            "seconds_per_step": spent_s / steps if steps else None,
            "episodes_failed": failed,
            "auc": table,
        }
        _print_table(name, table)
    result = {
        "command": "python -m benchmarks.complexity_risk " + " ".join(sys.argv[1:]),
        "env": "ComplexityHighway-v0",
        "detector": "oracle",
        **common,
        "scenario_ranges": SCENARIOS[args.scenario],
        "first_seed": args.seed,
        "policy_hz": policy_hz,
        "window_s": window_s,
        "first_window_step": first_step,
        "horizons_s": list(args.horizons),
        "n_boot": args.boot,
        "min_crash_episodes": MIN_CRASH_EPISODES,
        "reference_score": REFERENCE,
        "scores": SCORES,
        "policies": figures,
    }
    if args.json is not None:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.plot is not None:
        print(f"wrote {plot_roc(by_policy, args.horizons, first_step, args.plot, policy_hz)}")
    print(f"episodes under {args.out}")
    return result


def cli(argv: list[str] | None = None) -> int:
    """The command: 0 when every episode was driven, 1 when some failed (each policy's
    ``skipped.csv`` lists them; the figures are of the others), 2 for bad input."""
    result = main(argv)
    return 1 if any(p["episodes_failed"] for p in result["policies"].values()) else 0


__all__ = [
    "CELLS",
    "CONDITIONS",
    "MIN_CRASH_EPISODES",
    "REFERENCE",
    "SCENARIOS",
    "SCORES",
    "AgentPolicy",
    "IdmPolicy",
    "agent_env",
    "cli",
    "drive_episodes",
    "horizon_steps",
    "load_agent",
    "main",
    "make_env",
    "plot_roc",
    "risk_table",
    "run_episode",
    "samples",
    "scene_scores",
    "step_scores",
]
