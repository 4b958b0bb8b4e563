"""One training run of the agent study: its spec, its training and evaluation, its files.

- :class:`RunSpec`: a variant and a seed with everything that decides the result; its
  ``key()`` (a hash of the spec) tells a finished run of the same settings.
- :func:`train_and_evaluate`: train one agent, keep its best validated policy if asked,
  play the held-out scenarios.
- :func:`save_run` / :func:`load_finished`: a run's ``model.zip`` and ``result.json``.
- :func:`job_settings`: what every run of one ``--out`` folder shares (``job.json``).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from envcomplex.io import atomic_write_bytes, atomic_write_json

if TYPE_CHECKING:
    from envs.options import EnvOptions


@dataclass(frozen=True)
class RunSpec:
    """One training run: a variant and a seed, with everything that decides its result."""

    variant: str
    seed: int
    env: str
    algo: str
    timesteps: int
    eval_episodes: int
    env_kwargs: dict[str, Any]
    agent: dict[str, Any]
    level_episodes: int = 0  # held-out episodes at each complexity level (the dial); 0: none

    @property
    def options(self) -> EnvOptions | None:
        """The env options of a Complexity* env's run (None: another env's, which has none)."""
        from envs.options import EnvOptions

        return EnvOptions.from_kwargs(self.env_kwargs) if self.env_kwargs else None

    @property
    def name(self) -> str:
        options = "" if self.options is None else self.options.run_name()
        return f"{self.env}__{self.variant}__{self.algo}{options}__seed{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """The spec as a result holds it; ``level_episodes`` only where set, so a run made
        before it had the field has the same spec, key and folder settings as before."""
        d = asdict(self)
        if not self.level_episodes:
            d.pop("level_episodes")
        return d

    def key(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def train_and_evaluate(
    spec: RunSpec, run_dir: Path, progress: Any = None
) -> tuple[dict[str, Any], bytes]:
    """Train one agent and evaluate it.

    Returns:
        Its result (rows, curve, timing) and the trained model as SB3's ``model.save`` zip.
    """
    import io

    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor

    from agents import (
        AgentConfig,
        SelectBest,
        eval_seeds,
        evaluate,
        make_agent,
        make_variant_env,
    )
    from envcomplex.seeding import seed_everything

    torch.set_num_threads(1)
    config = AgentConfig(**{**spec.agent, "net_arch": tuple(spec.agent["net_arch"])})
    select = None
    if config.select_every:  # made before seeding: training runs as it would without it
        val_env = make_variant_env(spec.env, spec.variant, spec.seed + 20_000, spec.options)
        select = SelectBest(val_env, config.select_every, config.select_episodes)
    seed_everything(spec.seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    env = Monitor(make_variant_env(spec.env, spec.variant, spec.seed, spec.options))
    model = make_agent(env, config, seed=spec.seed, tensorboard_log=run_dir.parent.parent / "tb")

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            if progress is not None and self.num_timesteps % 100 == 0:
                progress.put(100)
            return True

    start = time.perf_counter()
    callbacks = [Progress()] if select is None else [Progress(), select]
    model.learn(spec.timesteps, callback=callbacks, tb_log_name=spec.name)
    train_s = time.perf_counter() - start
    curve = {
        "timesteps": [int(t) for t in _cumsum(env.get_episode_lengths())],
        "returns": [float(r) for r in env.get_episode_rewards()],
        "lengths": [int(n) for n in env.get_episode_lengths()],
    }
    eval_env = make_variant_env(spec.env, spec.variant, spec.seed + 10_000, spec.options)
    seeds = eval_seeds(spec.eval_episodes)
    extra: dict[str, Any] = {}
    if select is not None:  # the last policy's held-out episodes too: what selection buys
        extra["episodes_last"] = [e.to_dict() for e in evaluate(model, eval_env, seeds)]
        select.restore(model)
        extra["selection"] = select.to_dict()
        select.val_env.close()
    episodes = evaluate(model, eval_env, seeds)
    eval_env.close()
    if spec.level_episodes:
        extra["episodes_by_level"] = evaluate_by_level(model, spec)
        extra["window_episodes"] = evaluate_windows(model, spec)
    env.close()
    model_zip = io.BytesIO()
    model.save(model_zip)
    last = curve["returns"][-100:]
    result = {
        "key": spec.key(),
        "spec": spec.to_dict(),
        "train_s": train_s,
        "eval_s": time.perf_counter() - start - train_s,
        "ep_rew_mean_last100": sum(last) / len(last) if last else None,
        "ep_len_mean_last100": (sum(curve["lengths"][-100:]) / len(last) if last else None),
        "curve": curve,
        "episodes": [{"variant": spec.variant, "seed": spec.seed, **e.to_dict()} for e in episodes],
        **extra,
    }
    return result, model_zip.getvalue()


LEVEL_SEED_OFFSET = 3_000_000  # the per-level held-out scenarios: apart from every other


def evaluate_by_level(model: Any, spec: RunSpec) -> dict[str, Any]:
    """``spec.level_episodes`` held-out episodes started at each complexity level by the
    dial (:mod:`envcomplex.sim.dial`), as rows; a level the dial cannot reach in the env
    gives its reason instead. The same scenario seeds for every run."""
    from dataclasses import replace

    from agents import eval_seeds, evaluate, make_variant_env

    seeds = eval_seeds(spec.level_episodes, offset=LEVEL_SEED_OFFSET)
    out: dict[str, Any] = {}
    for level in range(5):
        options = replace(spec.options, levels=(level,))
        try:
            env = make_variant_env(spec.env, spec.variant, spec.seed + 10_000, options)
        except ValueError as e:  # a level the calibration never saw in this env
            out[str(level)] = {"unreachable": str(e)}
            continue
        rows = [{"variant": spec.variant, "seed": spec.seed, **e.to_dict()}
                for e in evaluate(model, env, seeds)]  # fmt: skip
        env.close()
        out[str(level)] = {"episodes": rows}
    return out


def evaluate_windows(model: Any, spec: RunSpec) -> dict[str, Any]:
    """The per-window way of judging a policy by level: ``5 * spec.level_episodes`` plain
    held-out episodes (no dial; as many as the dial's five cells together), each with the
    rubric level of the window ending at every policy step and the step it crashed in, as
    :func:`envcomplex.study.stress.window_table` reads them."""
    from agents import eval_seeds, make_variant_env
    from envcomplex.study.roc import env_timing

    env = make_variant_env(spec.env, spec.variant, spec.seed + 10_000, spec.options)
    seeds = eval_seeds(5 * spec.level_episodes, offset=LEVEL_SEED_OFFSET)
    episodes = [_window_episode(model, env, s) for s in seeds]
    policy_hz, window_s = env_timing(env)
    out = {"policy_hz": policy_hz, "window_s": window_s, "episodes": episodes}
    env.close()
    return out


def _window_episode(model: Any, env: Any, seed: int) -> dict[str, Any]:
    """One deterministic episode from ``reset(seed=seed)``: its steps, the 1-based step the
    ego crashed in (None if never) and each step's ``info["complexity_true"]``."""
    obs, _ = env.reset(seed=seed)
    levels: list[int] = []
    crash_step, done = None, False
    while not done:
        obs, _, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
        done = terminated or truncated
        levels.append(int(info["complexity_true"]))
        if crash_step is None and env.unwrapped.vehicle.crashed:
            crash_step = len(levels)
    return {"seed": seed, "n_steps": len(levels), "crash_step": crash_step,
            "scores": {"rubric_level": levels}}  # fmt: skip


def _cumsum(values: list[int]) -> list[int]:
    total, out = 0, []
    for v in values:
        total += v
        out.append(total)
    return out


def train_task(job: tuple[RunSpec, str], progress: Any) -> tuple[dict[str, Any], bytes]:
    """One run as an executor's task: its result and model come back to be saved."""
    spec, run_dir = job
    return train_and_evaluate(spec, Path(run_dir), progress)


def save_run(run_dir: Path, result: dict[str, Any], model_zip: bytes) -> None:
    """Write a finished run: ``model.zip``, then ``result.json`` (which marks it done)."""
    atomic_write_bytes(run_dir / "model.zip", model_zip)
    atomic_write_json(run_dir / "result.json", result)


def load_finished(run_dir: Path, spec: RunSpec) -> dict[str, Any] | None:
    """The saved result of ``spec`` in ``run_dir``, or None; a result of another spec raises."""
    path = run_dir / "result.json"
    if not path.is_file():
        return None
    result = json.loads(path.read_text())
    if result.get("key") != spec.key():
        raise ValueError(
            f"{path} holds a run with other settings than this command's {spec.name}; "
            "use another --out or remove it"
        )
    return result


def job_settings(specs: list[RunSpec]) -> dict[str, Any]:
    """What every run of one ``--out`` shares: the spec without its variant and seed (a
    folder may grow by variants and seeds, as the study's did)."""
    return {k: v for k, v in specs[0].to_dict().items() if k not in ("variant", "seed")}


def recorded_settings(out: Path) -> dict[str, Any] | None:
    """The shared settings of a folder made before ``job.json``: those of a finished run."""
    for path in sorted(out.glob("runs/*/result.json")):
        spec = json.loads(path.read_text()).get("spec")
        if isinstance(spec, dict):
            return {k: v for k, v in spec.items() if k not in ("variant", "seed")}
    return None


__all__ = [
    "LEVEL_SEED_OFFSET",
    "RunSpec",
    "evaluate_by_level",
    "evaluate_windows",
    "job_settings",
    "load_finished",
    "recorded_settings",
    "save_run",
    "train_and_evaluate",
    "train_task",
]
