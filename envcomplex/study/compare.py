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
import os
import shlex
import sys
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from envcomplex.cli import ArgumentParser, UsageError, check_env_id, run
from envcomplex.io import atomic_write_json
from envcomplex.jobs import Job, check_resume, start_over
from envcomplex.parallel import Backend, run_tasks
from envcomplex.study.runs import (
    RunSpec,
    job_settings,
    load_finished,
    recorded_settings,
    save_run,
    train_task,
)

if TYPE_CHECKING:
    from envs.options import EnvOptions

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
    level_episodes: int = field(
        default=0,
        metadata={
            "help": "Complexity* envs: also held-out episodes started at each complexity "
            "level 0..4 by the dial, this many per level and run (0: none)",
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
            "help": "Complexity* envs: a named reward of envs.options.REWARDS "
            "(None: the preset's, else highway)"
        },
    )
    speeds: str | None = field(
        default=None,
        metadata={
            "help": "Complexity* envs: the ego's target speeds, a name of envs.options.SPEEDS "
            "(highway: 20-30 m/s; full-range: 0-30 m/s; None: the preset's, else highway)"
        },
    )
    feature: str = field(
        default="probs",
        metadata={
            "help": "Complexity* envs: what the complexity variant gets of the prediction, "
            "probs (the 5 class probabilities) or level (their arg-max as a one-hot)"
        },
    )
    conditions: tuple[float, float, float] | None = field(
        default=None,
        metadata={
            "help": "Complexity* envs: the probabilities of day, night and rain (three "
            "numbers summing to 1; None: the scenario's)",
            "type": float,
            "nargs": 3,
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
    fresh: bool = field(
        default=False,
        metadata={
            "help": "start over: delete the runs --out holds (a folder this command made) "
            "and train every run again",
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
        if self.level_episodes < 0:
            raise ValueError(f"--level-episodes must be >= 0, got {self.level_episodes}")
        if self.level_episodes and not self.env.startswith("Complexity"):
            raise ValueError(
                f"--level-episodes needs a Complexity* env (the dial), not {self.env!r}"
            )
        self.executor()  # checks --workers, --backend and --ray-address
        _check_env_id(self.env)
        _check_env_options(self.env, replace(self, **filled).env_options())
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

    def env_options(self) -> EnvOptions:
        """The env options of every run, built from the command line once (``self``
        resolved: its reward and speeds filled); a bad one raises naming its flag."""
        from envs.options import EnvOptionError, EnvOptions

        try:
            return EnvOptions(
                detector=self.detector,
                classifier=self.classifier,
                vehicles_observed=self.vehicles_observed,
                reward=self.reward,
                speeds=self.speeds,
                feature=self.feature,
                conditions=self.conditions,
            )
        except EnvOptionError as e:
            raise ValueError(f"--{e.option.replace('_', '-')} {e.reason}") from None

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


def _check_env_options(env_id: str, options: EnvOptions) -> None:
    """The options of the observation, reward and scenario are the Complexity* envs' only."""
    from envs.options import EnvOptions

    if env_id.startswith("Complexity"):
        return
    own = EnvOptions(detector=options.detector, classifier=options.classifier)
    if options != own:
        raise ValueError(
            "--vehicles-observed, --reward, --speeds, --feature and --conditions apply to the "
            f"Complexity* envs, not {env_id!r}"
        )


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
    if ns["conditions"] is not None:
        ns["conditions"] = tuple(ns["conditions"])
    return Args(**ns)


def plan_runs(args: Args) -> list[RunSpec]:
    """Every (variant, seed) run of ``args`` (resolved)."""
    env_kwargs = args.env_options().to_kwargs() if args.env.startswith("Complexity") else {}
    agent = args.agent_config().to_dict()
    return [
        RunSpec(
            v,
            s,
            args.env,
            args.algo,
            args.timesteps,
            args.eval_episodes,
            env_kwargs,
            agent,
            args.level_episodes,
        )  # fmt: skip
        for s in range(args.seeds)
        for v in args.variants
    ]


def _finished(out: Path, specs: list[RunSpec]) -> tuple[dict[str, Any], list[RunSpec]]:
    """The results of the runs ``out`` holds, by name, and the runs still to train; a run
    of other settings under a run's name is a :class:`UsageError`."""
    results, todo = {}, []
    for spec in specs:
        try:
            done = load_finished(out / "runs" / spec.name, spec)
        except ValueError as e:
            raise UsageError(str(e)) from None
        if done is None:
            todo.append(spec)
        else:
            results[spec.name] = done
    return results, todo


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from tqdm import tqdm

    from envcomplex.study.report import git_commit, write_report

    try:
        args = parse_args(argv).resolved()
    except ValueError as e:
        raise UsageError(str(e)) from None
    commit = git_commit()  # at the start: the code that trains is the code reported
    out: Path = args.out  # type: ignore[assignment]
    specs = plan_runs(args)
    remedy = "use another --out, or --fresh to train every run again"
    if args.fresh and args.report_only:
        raise UsageError("--fresh and --report-only: one trains everything again, one nothing")
    if args.fresh:  # start over: the runs and the report made before go
        start_over(out)
    if args.report_only:  # reads only: checked, nothing written
        recorded = Job.read_record(out) or recorded_settings(out)
        check_resume(recorded, job_settings(specs), out, remedy)
    else:
        job = Job(out, "benchmarks.compare_agents", job_settings(specs), remedy=remedy,
                  recorded=recorded_settings(out))  # fmt: skip

    results, todo = _finished(out, specs)  # skip the runs finished before
    failures: dict[str, str] = {}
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
            train_task, jobs, args.executor(), progress=bar.update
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


__all__ = [
    "PRESETS",
    "Args",
    "RunSpec",
    "UsageError",
    "cli",
    "load_finished",
    "main",
    "parse_args",
    "plan_runs",
]
