"""Train RL agents with and without the complexity feature and compare how they drive.

Every variant (``baseline``, ``complexity``, ``oracle``, ``noise``; see ``agents.variants``)
is trained with the same algorithm, hyper-parameters, budget and seeds, then evaluated with
its deterministic policy on the same held-out scenario seeds. The report gives each
variant's mean and 95 % hierarchical-bootstrap interval of return, crash rate and speed,
and the paired differences against ``baseline``.

    python -m benchmarks.compare_agents                      # quick preset (< 15 min)
    python -m benchmarks.compare_agents --preset full        # >= 5 seeds, 2e4 steps each
    python -m benchmarks.compare_agents --env highway-fast-v0 --variants baseline noise
    python -m benchmarks.compare_agents --preset study --variants baseline complexity oracle
    python -m benchmarks.compare_agents --preset study --backend ray --ray-address auto

Each finished (variant, seed) is written atomically under ``--out``
(``runs/<name>/result.json`` and its trained ``model.zip``); rerunning the same command
skips them, Ctrl-C keeps them, and a failed run is reported (``skipped.csv``,
``report.md``) while the others go on. ``--out`` may grow by variants and seeds; its other
settings are recorded once (``job.json``, :class:`envcomplex.jobs.Job`) and a rerun with any
of them changed is refused, naming each;
``--report-only`` reports the runs finished so far and trains nothing. Runs train in
``--workers`` local processes or as Ray tasks (``--backend ray``, docs/cluster.md).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import shlex
import sys
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from envcomplex.cli import ArgumentParser, UsageError, check_env_id, run
from envcomplex.io import atomic_write_bytes, atomic_write_json
from envcomplex.jobs import Job, check_resume
from envcomplex.parallel import Backend, run_tasks

PRESETS: dict[str, dict[str, Any]] = {
    "quick": {"seeds": 2, "timesteps": 3000, "eval_episodes": 10},
    "full": {"seeds": 5, "timesteps": 20_000, "eval_episodes": 30},
    # the agent study (docs/agents.md): highway-env's DQN example and reward, with target
    # speeds down to a standstill, so that an agent can stay behind a jam instead of
    # running into it (highway-env's lowest is 20 m/s), and each run's best policy on
    # validation scenarios every 2000 steps kept (agents.SelectBest), not its last
    "study": {
        "seeds": 5,
        "timesteps": 20_000,
        "eval_episodes": 30,
        "speeds": "full-range",
        "agent": {"select_every": 2000},
    },
}


@dataclass(frozen=True)
class Args:
    preset: str = field(default="quick", metadata={"help": "quick (< 15 min), full or study"})
    env: str = field(default="ComplexityHighway-v0", metadata={"help": "gymnasium env id"})
    variants: tuple[str, ...] = field(
        default=("baseline", "complexity", "oracle", "noise"),
        metadata={"help": "variants to train (baseline, complexity, oracle, noise)", "nargs": "+"},
    )
    seeds: int | None = field(
        default=None,
        metadata={"help": "training seeds per variant (unset: the preset's)", "type": int},
    )
    timesteps: int | None = field(
        default=None,
        metadata={"help": "environment steps per run (unset: the preset's)", "type": int},
    )
    eval_episodes: int | None = field(
        default=None,
        metadata={
            "help": "held-out evaluation episodes per run (unset: the preset's)",
            "type": int,
        },
    )
    algo: str = field(default="dqn", metadata={"help": "dqn or ppo"})
    detector: str = field(
        default="oracle", metadata={"help": "detector of the Complexity* envs (oracle, yolo)"}
    )
    classifier: str = field(
        default="sim",
        metadata={"help": "ComplexityNet weights of the complexity variant (name or path)"},
    )
    vehicles_observed: int | None = field(
        default=None,
        metadata={
            "help": "Complexity* envs: the nearest N vehicles in the kinematics observation "
            "(None: the env's)",
            "type": int,
        },
    )
    reward: str | None = field(
        default=None,
        metadata={
            "help": "Complexity* envs: a named reward of envs.factory.REWARDS "
            "(None: the preset's, else highway)"
        },
    )
    speeds: str | None = field(
        default=None,
        metadata={
            "help": "Complexity* envs: the ego's target speeds, a name of envs.factory.SPEEDS "
            "(highway: 20-30 m/s; full-range: 0-30 m/s; None: the preset's, else highway)"
        },
    )
    agent: tuple[str, ...] = field(
        default=(),
        metadata={
            "help": "agent hyper-parameters K=V over the preset's and agents.AgentConfig's "
            "(e.g. gamma=0.95 net_arch=256,256)",
            "nargs": "*",
        },
    )
    workers: int = field(
        default=min(2, os.cpu_count() or 1),
        metadata={
            "help": "runs trained at a time (one torch thread each); with a local Ray, its CPUs",
            "type": int,
        },
    )
    backend: str = field(
        default="local",
        metadata={"help": "local (spawned processes) or ray (Ray tasks; docs/cluster.md)"},
    )
    ray_address: str | None = field(
        default=None,
        metadata={"help": "--backend ray: auto or ray://HOST:PORT (None: start a local Ray)"},
    )
    out: Path | None = field(
        default=None,
        metadata={"help": "output folder (default runs/compare-<timestamp>)", "type": Path},
    )
    json: Path | None = field(
        default=None, metadata={"help": "also write summary.json here", "type": Path}
    )
    report_only: bool = field(
        default=False,
        metadata={
            "help": "train nothing: write the report of the runs finished so far (a study "
            "in progress)",
            "action": "store_true",
        },
    )

    def resolved(self) -> Args:
        """Fill what the preset decides, and check every value."""
        from agents import ALGOS, VARIANTS, AgentConfig

        if self.preset not in PRESETS:
            raise ValueError(f"--preset must be one of {sorted(PRESETS)}, got {self.preset!r}")
        preset = PRESETS[self.preset]
        filled = {
            k: preset.get(k) if getattr(self, k) is None else getattr(self, k)
            for k in ("seeds", "timesteps", "eval_episodes")
        }
        for k in ("reward", "speeds"):
            filled[k] = getattr(self, k) or preset.get(k, "highway")
        unknown = [v for v in self.variants if v not in VARIANTS]
        if unknown or not self.variants:
            raise ValueError(f"--variants must be among {VARIANTS}, got {list(self.variants)}")
        if self.algo not in ALGOS:
            raise ValueError(f"--algo must be one of {ALGOS}, got {self.algo!r}")
        for key in ("seeds", "timesteps", "eval_episodes"):
            if filled[key] < 1:
                raise ValueError(f"--{key.replace('_', '-')} must be >= 1, got {filled[key]}")
        self.executor()  # checks --workers, --backend and --ray-address
        _check_env_id(self.env)
        _check_env_options(self.env, self.vehicles_observed, filled["reward"], filled["speeds"])
        try:
            agent = {**preset.get("agent", {}), **AgentConfig.parse_overrides(self.agent)}
            config = AgentConfig.for_algo(self.algo, **agent)
        except (TypeError, ValueError) as e:
            raise ValueError(f"--agent: {e}") from None
        if config.select_every > filled["timesteps"]:
            raise ValueError(
                f"--agent: select_every={config.select_every} is more than --timesteps "
                f"{filled['timesteps']}: no policy would be scored"
            )
        filled["agent"] = tuple(f"{k}={_text(v)}" for k, v in sorted(agent.items()))
        out = self.out or Path("runs") / f"compare-{dt.datetime.now():%Y%m%d-%H%M%S}"
        return replace(self, **filled, out=Path(out))

    def agent_config(self) -> Any:
        """The :class:`agents.AgentConfig` of every run."""
        from agents import AgentConfig

        return AgentConfig.for_algo(self.algo, **AgentConfig.parse_overrides(self.agent))

    def executor(self) -> Backend:
        """Where the runs train (one CPU each)."""
        return Backend(self.backend, self.workers, 1, self.ray_address)


def _text(value: Any) -> str:
    return ",".join(map(str, value)) if isinstance(value, tuple) else str(value)


def _check_env_id(env_id: str) -> None:
    import envs  # noqa: F401  (registers ours, for the error to list them)

    check_env_id(env_id)


def _check_env_options(
    env_id: str, vehicles_observed: int | None, reward: str, speeds: str = "highway"
) -> None:
    from envs.factory import REWARDS, SPEEDS

    if vehicles_observed is None and reward == "highway" and speeds == "highway":
        return
    if not env_id.startswith("Complexity"):
        raise ValueError(
            "--vehicles-observed, --reward and --speeds apply to the Complexity* envs, "
            f"not {env_id!r}"
        )
    if vehicles_observed is not None and vehicles_observed < 1:
        raise ValueError(f"--vehicles-observed must be >= 1, got {vehicles_observed}")
    if reward not in REWARDS:
        raise ValueError(f"--reward must be one of {sorted(REWARDS)}, got {reward!r}")
    if speeds not in SPEEDS:
        raise ValueError(f"--speeds must be one of {sorted(SPEEDS)}, got {speeds!r}")


def parse_args(argv: list[str] | None = None) -> Args:
    p = ArgumentParser(
        prog="python -m benchmarks.compare_agents",
        description=__doc__.split("\n\n")[0],
    )
    for f in fields(Args):
        options = {k: v for k, v in f.metadata.items() if k in ("type", "nargs", "action")}
        p.add_argument(
            "--" + f.name.replace("_", "-"), default=f.default, help=f.metadata["help"], **options
        )
    ns = vars(p.parse_args(argv))
    ns["variants"] = tuple(ns["variants"])
    ns["agent"] = tuple(ns["agent"])
    return Args(**ns)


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

    @property
    def name(self) -> str:
        options = ""
        if "vehicles_observed" in self.env_kwargs:
            options += f"__observed{self.env_kwargs['vehicles_observed']}"
        if "reward" in self.env_kwargs:
            options += f"__reward-{self.env_kwargs['reward']}"
        if "speeds" in self.env_kwargs:
            options += f"__speeds-{self.env_kwargs['speeds']}"
        return f"{self.env}__{self.variant}__{self.algo}{options}__seed{self.seed}"

    def key(self) -> str:
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:16]


def plan_runs(args: Args) -> list[RunSpec]:
    """Every (variant, seed) run of ``args`` (resolved)."""
    env_kwargs: dict[str, Any] = {}
    if args.env.startswith("Complexity"):
        env_kwargs = {"detector": args.detector, "classifier": args.classifier}
        # only when set, so that the runs (and keys) of the defaults stay as they were
        if args.vehicles_observed is not None:
            env_kwargs["vehicles_observed"] = args.vehicles_observed
        if args.reward != "highway":
            env_kwargs["reward"] = args.reward
        if args.speeds != "highway":
            env_kwargs["speeds"] = args.speeds
    agent = args.agent_config().to_dict()
    return [
        RunSpec(v, s, args.env, args.algo, args.timesteps, args.eval_episodes, env_kwargs, agent)
        for s in range(args.seeds)
        for v in args.variants
    ]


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
        val_env = make_variant_env(spec.env, spec.variant, spec.seed + 20_000, spec.env_kwargs)
        select = SelectBest(val_env, config.select_every, config.select_episodes)
    seed_everything(spec.seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    env = Monitor(make_variant_env(spec.env, spec.variant, spec.seed, spec.env_kwargs))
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
    eval_env = make_variant_env(spec.env, spec.variant, spec.seed + 10_000, spec.env_kwargs)
    seeds = eval_seeds(spec.eval_episodes)
    extra: dict[str, Any] = {}
    if select is not None:  # the last policy's held-out episodes too: what selection buys
        extra["episodes_last"] = [e.to_dict() for e in evaluate(model, eval_env, seeds)]
        select.restore(model)
        extra["selection"] = select.to_dict()
        select.val_env.close()
    episodes = evaluate(model, eval_env, seeds)
    eval_env.close()
    env.close()
    model_zip = io.BytesIO()
    model.save(model_zip)
    last = curve["returns"][-100:]
    result = {
        "key": spec.key(),
        "spec": asdict(spec),
        "train_s": train_s,
        "eval_s": time.perf_counter() - start - train_s,
        "ep_rew_mean_last100": sum(last) / len(last) if last else None,
        "ep_len_mean_last100": (sum(curve["lengths"][-100:]) / len(last) if last else None),
        "curve": curve,
        "episodes": [{"variant": spec.variant, "seed": spec.seed, **e.to_dict()} for e in episodes],
        **extra,
    }
    return result, model_zip.getvalue()


def _cumsum(values: list[int]) -> list[int]:
    total, out = 0, []
    for v in values:
        total += v
        out.append(total)
    return out


def _train_task(job: tuple[RunSpec, str], progress: Any) -> tuple[dict[str, Any], bytes]:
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
    return {k: v for k, v in asdict(specs[0]).items() if k not in ("variant", "seed")}


def _recorded(out: Path) -> dict[str, Any] | None:
    """The shared settings of a folder made before ``job.json``: those of a finished run."""
    for path in sorted(out.glob("runs/*/result.json")):
        spec = json.loads(path.read_text()).get("spec")
        if isinstance(spec, dict):
            return {k: v for k, v in spec.items() if k not in ("variant", "seed")}
    return None


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from tqdm import tqdm

    from benchmarks._agent_report import git_commit, write_report

    try:
        args = parse_args(argv).resolved()
    except ValueError as e:
        raise UsageError(str(e)) from None
    commit = git_commit()  # at the start: the code that trains is the code reported
    out: Path = args.out  # type: ignore[assignment]
    specs = plan_runs(args)
    remedy = "use another --out"
    if args.report_only:  # reads only: checked, nothing written
        recorded = Job.read_record(out) or _recorded(out)
        check_resume(recorded, job_settings(specs), out, remedy)
    else:
        job = Job(out, "benchmarks.compare_agents", job_settings(specs), remedy=remedy,
                  recorded=_recorded(out))  # fmt: skip

    # skip the runs finished before
    results, failures, todo = {}, {}, []
    for spec in specs:
        try:
            done = load_finished(out / "runs" / spec.name, spec)
        except ValueError as e:
            raise UsageError(str(e)) from None
        if done is None:
            todo.append(spec)
        else:
            results[spec.name] = done
    if args.report_only:
        if not results:
            raise UsageError(f"--report-only: no finished runs of these settings in {out}")
        print(f"{len(specs)} runs in {out}: {len(results)} finished, {len(todo)} not trained yet")
        todo = []
    else:
        job.plan(specs, key=lambda s: s.name, done=lambda s: s.name in results)
        print(f"{len(specs)} runs in {out}: {len(results)} finished before, {len(todo)} to train")

    # train the others; each is saved as it finishes
    bar = tqdm(
        total=sum(s.timesteps for s in todo),
        unit="step",
        desc="training",
        smoothing=0,
        disable=not todo,
    )
    jobs = [(s, str(out / "runs" / s.name)) for s in todo]
    try:
        for (spec, run_dir), outcome, error in run_tasks(
            _train_task, jobs, args.executor(), progress=bar.update
        ):
            if error is None:
                save_run(Path(run_dir), *outcome)
                results[spec.name] = outcome[0]
            else:
                failures[spec.name] = error
                job.fail(spec.name, "error", error.strip().splitlines()[-1])
                bar.write(f"run {spec.name} failed:\n{error.strip().splitlines()[-1]}")
    except KeyboardInterrupt:
        bar.close()
        print(f"\ninterrupted: {len(results)} finished runs are kept in {out}; rerun to resume")
        raise SystemExit(130) from None
    bar.close()

    # report
    command = "python -m benchmarks.compare_agents " + shlex.join(
        sys.argv[1:] if argv is None else argv
    )
    summary = write_report(out, args, specs, results, failures, command, commit)
    if args.json is not None:
        atomic_write_json(args.json, summary)
    print(f"\nreport: {out / 'report.md'}\nresults in {out}")
    if failures:
        print(
            f"{len(failures)} run(s) failed: {', '.join(sorted(failures))} "
            "(skipped.csv, report.md); rerun to retry them"
        )
    return summary


def _main(argv: list[str] | None) -> int:
    return 1 if main(argv)["runs_failed"] else 0


def cli(argv: list[str] | None = None) -> int:
    """The command: :func:`main`; 0 when every run finished, 1 when some failed (listed in
    ``skipped.csv`` and ``report.md``), 2 after one ``error:`` line for bad input (a bad
    value on the command line, or an output folder of other settings)."""
    return run(_main, argv)


if __name__ == "__main__":
    raise SystemExit(cli())
