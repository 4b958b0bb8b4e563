"""Tests of envcomplex.study.compare (benchmarks.compare_agents): outputs, resuming, failures, argument checks."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import envcomplex.study.compare as compare
from envcomplex.jobs import read_skipped
from envcomplex.study import runs

TINY = [
    "--env",
    "highway-fast-v0",
    "--seeds",
    "1",
    "--timesteps",
    "40",
    "--eval-episodes",
    "2",
    "--workers",
    "1",
]


def test_run_writes_every_output_and_resumes(tmp_path, capsys) -> None:
    out = tmp_path / "cmp"
    argv = [*TINY, "--variants", "baseline", "noise", "--out", str(out)]
    summary = compare.main([*argv, "--json", str(tmp_path / "s.json")])
    for name in (
        "results.json",
        "summary.json",
        "report.md",
        "learning_curves.png",
        "evaluation.png",
    ):
        assert (out / name).is_file(), name
    rows = json.loads((out / "results.json").read_text())
    assert len(rows) == 2 * 1 * 2  # variants x seeds x episodes
    assert {r["variant"] for r in rows} == {"baseline", "noise"}
    assert {r["scenario_seed"] for r in rows} == {1_000_000, 1_000_001}
    for key in (
        "episode_return",
        "crashed",
        "mean_speed",
        "distance",
        "lane_changes",
        "mean_complexity_predicted",
        "mean_complexity_true",
        "crash_kind",
    ):
        assert key in rows[0]
    for v in ("baseline", "noise"):
        crashed = [r for r in rows if r["variant"] == v and r["crashed"]]
        assert sum(summary["crash_kinds"][v].values()) == len(crashed)
    assert all((r["crash_kind"] != "") == r["crashed"] for r in rows)
    assert set(summary["variants"]) == {"baseline", "noise"}
    assert "noise" in summary["differences_vs_baseline"]
    assert json.loads((tmp_path / "s.json").read_text())["runs_finished"] == 2
    report = (out / "report.md").read_text()
    assert "| baseline |" in report and "Git commit" in report and "stable-baselines3" in report
    assert "Env options: vehicles observed the env's (5), reward highway" in report
    assert "gamma 0.8" in report
    assert "Power: with 1 paired seed the sign-flip test cannot give p below 1.0000" in report
    # one difference: one detectable effect, not a range
    assert re.search(r"crash rate smaller than about \d\.\d\d \(80 % power", report)
    assert list((out / "tb").iterdir())  # TensorBoard logs per run

    def must_not_train(*_args, **_kwargs):
        raise AssertionError("a finished run was trained again")

    original = runs.train_and_evaluate
    runs.train_and_evaluate = must_not_train
    try:
        compare.main(argv)  # the same command: everything is skipped
    finally:
        runs.train_and_evaluate = original
    assert "2 finished before, 0 to train" in capsys.readouterr().out
    assert "Compute: the finished runs took" in report
    assert summary["run_seconds_total"] > 0


def test_report_only_reports_the_finished_runs_and_trains_nothing(tmp_path, capsys) -> None:
    out = tmp_path / "cmp"
    compare.main([*TINY, "--variants", "baseline", "--out", str(out)])
    original = runs.train_and_evaluate

    def must_not_train(*_args, **_kwargs):
        raise AssertionError("--report-only trained a run")

    runs.train_and_evaluate = must_not_train
    try:
        argv = [*TINY, "--variants", "baseline", "noise", "--out", str(out)]
        summary = compare.main([*argv, "--report-only"])
    finally:
        runs.train_and_evaluate = original
    assert "1 finished, 1 not trained yet" in capsys.readouterr().out
    assert (summary["runs_planned"], summary["runs_finished"]) == (2, 1)
    assert set(summary["variants"]) == {"baseline"}
    assert "Runs finished: 1 of 2." in (out / "report.md").read_text()
    with pytest.raises(compare.UsageError, match="--report-only: no finished runs"):
        compare.main(
            [*TINY, "--variants", "baseline", "--out", str(tmp_path / "empty"), "--report-only"]
        )


def test_other_settings_in_the_same_folder_are_refused(tmp_path, capsys) -> None:
    out = tmp_path / "cmp"
    compare.main([*TINY, "--variants", "baseline", "--out", str(out)])
    argv = [*TINY, "--eval-episodes", "3", "--variants", "baseline", "--out", str(out)]
    capsys.readouterr()
    assert compare.cli(argv) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: {out} was made with other settings: eval_episodes ")
    assert "(now 3)" in line
    assert compare.cli([*argv, "--report-only"]) == 2  # read-only, checked the same way
    # a folder of the version before job.json: checked against its finished runs' specs
    (out / "job.json").unlink()
    assert compare.cli(argv) == 2 and "eval_episodes" in capsys.readouterr().err
    assert not (out / "job.json").exists()


def test_fresh_trains_again_in_a_folder_it_made_and_refuses_another(tmp_path, capsys) -> None:
    out = tmp_path / "cmp"
    compare.main([*TINY, "--variants", "baseline", "--out", str(out)])
    argv = [*TINY, "--eval-episodes", "3", "--variants", "baseline", "--out", str(out)]
    assert compare.cli([*argv, "--fresh", "--report-only"]) == 2
    assert "--fresh and --report-only" in capsys.readouterr().err
    assert compare.cli([*argv, "--fresh"]) == 0
    assert json.loads((out / "job.json").read_text())["settings"]["eval_episodes"] == 3
    (result,) = out.glob("runs/*/result.json")
    assert json.loads(result.read_text())["spec"]["eval_episodes"] == 3
    mine = tmp_path / "mine"
    (mine / "runs").mkdir(parents=True)
    (mine / "notes.txt").write_text("keep")
    assert compare.cli([*argv[:-1], str(mine), "--fresh"]) == 2
    assert "not a folder this command made" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep"


def test_a_failed_run_is_reported_and_the_others_go_on(tmp_path) -> None:
    out = tmp_path / "cmp"
    # highway-fast-v0 predicts no complexity: the oracle run fails, baseline still runs.
    argv = [*TINY, "--variants", "baseline", "oracle", "--out", str(out)]
    assert compare.cli(argv) == 1  # some run failed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs_failed"] == ["highway-fast-v0__oracle__dqn__seed0"]
    assert summary["runs_finished"] == 1
    report = (out / "report.md").read_text()
    assert "## Failed runs" in report and "needs an environment that predicts" in report
    (row,) = read_skipped(out / "skipped.csv")
    assert (row.item, row.outcome) == ("highway-fast-v0__oracle__dqn__seed0", "failed")
    assert "needs an environment that predicts" in row.detail


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--variants", "fancy"], "--variants must be among"),
        (["--algo", "sac"], "--algo must be one of"),
        (["--preset", "huge"], "--preset must be one of"),
        (["--seeds", "0"], "--seeds must be >= 1"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--env", "Nowhere-v0"], "'Nowhere-v0' is not a registered gymnasium id"),
        (["--speeds", "fast"], "--speeds must be one of"),
        (["--agent", "gamma=2"], "--agent: gamma must be in"),
        (["--agent", "gama=0.9"], "--agent: unknown agent setting 'gama'"),
        (["--agent", "gamma"], "--agent: agent setting 'gamma' is not K=V"),
        (["--agent", "select_every=5000"], "select_every=5000 is more than --timesteps 3000"),
        (["--env", "highway-fast-v0", "--speeds", "full-range"], "apply to the Complexity"),
        (["--env", "highway-fast-v0", "--feature", "level"], "apply to the Complexity"),
        (["--feature", "argmax"], "--feature must be one of"),
        (["--conditions", "0.5", "0.5", "0.5"], "--conditions must be 3 probabilities"),
    ],
)
def test_bad_arguments(argv, message) -> None:
    with pytest.raises(ValueError, match=message):
        compare.parse_args(argv).resolved()


def test_presets_fill_what_is_not_given() -> None:
    quick = compare.parse_args(["--env", "highway-fast-v0"]).resolved()
    full = compare.parse_args(["--env", "highway-fast-v0", "--preset", "full", "--seeds", "7"])
    full = full.resolved()
    assert (quick.seeds, quick.timesteps) == (2, 3000)
    assert (full.seeds, full.timesteps) == (7, 20_000)
    assert str(quick.out).startswith("runs/compare-")
    assert quick.workers >= 1


def test_complexity_env_variants_without_shipped_weights(tmp_path) -> None:
    # baseline, oracle and noise run without perception; complexity needs the classifier.
    from envcomplex.model import ComplexityConfig, ComplexityNet

    weights = tmp_path / "w.safetensors"
    ComplexityNet(ComplexityConfig()).save_pretrained(weights)
    argv = [
        "--env",
        "ComplexityHighway-v0",
        "--seeds",
        "1",
        "--timesteps",
        "20",
        "--eval-episodes",
        "1",
        "--classifier",
        str(weights),
        "--workers",
        "1",
        "--out",
        str(tmp_path / "c"),
    ]
    summary = compare.main(argv)
    assert summary["runs_failed"] == [] and summary["runs_finished"] == 4
    rows = json.loads((tmp_path / "c" / "results.json").read_text())
    by_variant = {r["variant"]: r for r in rows}
    assert by_variant["complexity"]["mean_complexity_predicted"] >= 0
    assert all(0 <= r["mean_complexity_true"] <= 4 for r in rows)


def test_vehicles_observed_and_reward_reach_the_env_and_name_the_runs() -> None:
    from agents import make_variant_env

    default = compare.plan_runs(compare.parse_args([]).resolved())
    assert set(default[0].env_kwargs) == {"detector", "classifier"}  # keys of old runs kept
    assert default[0].name == "ComplexityHighway-v0__baseline__dqn__seed0"
    args = compare.parse_args(["--vehicles-observed", "2", "--reward", "crash-averse"])
    spec = compare.plan_runs(args.resolved())[0]
    assert spec.env_kwargs["vehicles_observed"] == 2 and spec.env_kwargs["reward"] == "crash-averse"
    assert spec.name == "ComplexityHighway-v0__baseline__dqn__observed2__reward-crash-averse__seed0"
    assert spec.key() != default[0].key()
    env = make_variant_env(spec.env, spec.variant, 0, spec.options)
    obs, _ = env.reset(seed=0)
    assert np.asarray(obs["kinematics"]).shape[0] == 2  # the env's default is 5
    env.close()
    spec = compare.plan_runs(compare.parse_args(["--speeds", "full-range"]).resolved())[0]
    assert spec.env_kwargs["speeds"] == "full-range"
    assert spec.name == "ComplexityHighway-v0__baseline__dqn__speeds-full-range__seed0"
    env = make_variant_env(spec.env, spec.variant, 0, spec.options)
    env.reset(seed=0)
    assert min(env.unwrapped.vehicle.target_speeds) == 0
    env.close()
    argv = ["--feature", "level", "--conditions", "0", "1", "0", "--variants", "complexity"]
    spec = compare.plan_runs(compare.parse_args(argv).resolved())[0]
    assert spec.env_kwargs["feature"] == "level" and spec.env_kwargs["conditions"] == [0, 1, 0]
    assert spec.name == (
        "ComplexityHighway-v0__complexity__dqn__feature-level__conditions-0-1-0__seed0"
    )
    env = gym.make(spec.env, **spec.env_kwargs)
    env.reset(seed=0)
    assert env.get_wrapper_attr("condition") == "night"
    env.close()


def test_agent_settings_and_the_presets_env_options_reach_the_runs(monkeypatch) -> None:
    monkeypatch.setitem(
        compare.PRESETS,
        "trial",
        {**compare.PRESETS["quick"], "reward": "crash-averse", "speeds": "full-range",
         "agent": {"gamma": 0.9}},
    )  # fmt: skip
    args = compare.parse_args(["--preset", "trial", "--agent", "batch_size=64"]).resolved()
    (spec, *_) = compare.plan_runs(args)
    assert spec.agent["gamma"] == 0.9 and spec.agent["batch_size"] == 64
    assert spec.env_kwargs["reward"] == "crash-averse"
    assert spec.env_kwargs["speeds"] == "full-range"
    given = compare.parse_args(["--preset", "trial", "--reward", "highway", "--agent", "gamma=0.8"])
    (spec, *_) = compare.plan_runs(given.resolved())
    assert spec.agent["gamma"] == 0.8 and "reward" not in spec.env_kwargs  # the command wins


def test_selection_keeps_the_best_validated_policy_and_leaves_training_as_it_was(
    tmp_path,
) -> None:
    args = compare.parse_args([*TINY, "--timesteps", "300", "--variants", "baseline"]).resolved()
    (spec,) = compare.plan_runs(args)
    plain = replace(spec, agent={**spec.agent, "learning_starts": 50})
    selected = replace(plain, agent={**plain.agent, "select_every": 100, "select_episodes": 2})
    assert selected.key() != plain.key()
    last, _ = runs.train_and_evaluate(plain, tmp_path / "plain")
    best, model_zip = runs.train_and_evaluate(selected, tmp_path / "selected")
    strip = [{k: v for k, v in e.items() if k not in ("variant", "seed")} for e in last["episodes"]]
    # the same training, so the same last policy (json: NaN fields compare equal)
    assert json.dumps(best["episodes_last"]) == json.dumps(strip)
    sel = best["selection"]
    assert sel["timesteps"] == [100, 200, 300] and len(sel["val_return"]) == 3
    assert sel["chosen_timesteps"] == sel["timesteps"][int(np.argmax(sel["val_return"]))]
    assert all(0 <= c <= 1 for c in sel["val_crash_rate"]) and sel["seconds"] > 0
    assert model_zip and best["curve"] == last["curve"]


def test_the_committed_study_runs_resume_with_the_study_commands() -> None:
    """docs/study's runs keep their keys: the commands of docs/agents.md skip every one."""
    from pathlib import Path

    study = Path(__file__).resolve().parents[1] / "docs" / "study"
    five = ["--variants", "baseline", "complexity", "oracle"]
    two = ["--vehicles-observed", "2", "--variants", *compare.Args().variants]
    speed = [*five, "--reward", "speed-from-zero"]
    speed_two = [*two, "--reward", "speed-from-zero"]
    commands = {
        "vehicles-5": five,
        "vehicles-2": two,
        "speed-from-zero": speed,
        "speed-from-zero-2": speed_two,
    }
    checked = {}
    for folder, argv in commands.items():
        args = compare.parse_args(["--preset", "study", *argv]).resolved()
        specs = {s.name: s for s in compare.plan_runs(args)}
        checked[folder] = 0
        for path in sorted((study / folder / "runs").glob("*/result.json")):
            assert compare.load_finished(path.parent, specs[path.parent.name]) is not None
            checked[folder] += 1
    # the whole study (15 runs at the default setting, 20 with 2) and, under the
    # speed-from-zero reward, its 15 at the default setting and those finished of its 20 with 2
    want = {"vehicles-5": 15, "vehicles-2": 20, "speed-from-zero": 15, "speed-from-zero-2": 20}
    assert checked == want


def test_the_report_sets_what_selection_kept_beside_each_runs_last_policy(tmp_path) -> None:
    out = tmp_path / "cmp"
    argv = [*TINY, "--variants", "baseline", "--agent", "select_every=20", "select_episodes=1"]
    summary = compare.main([*argv, "--out", str(out)])
    sel = summary["selection"]["baseline"]
    assert sel["kept_at_timesteps"][0] in (20, 40)
    assert set(sel["last"]) == set(sel["kept_minus_last"]) == {"return", "crash_rate", "speed"}
    report = (out / "report.md").read_text()
    assert "## What selection kept" in report and "select_every 20" in report
    plain = compare.main([*TINY, "--variants", "baseline", "--out", str(tmp_path / "plain")])
    assert "selection" not in plain


KILL_IN_SECOND_RUN = """
import os, signal, sys
import envcomplex.study.runs as runs
from envcomplex.study.compare import cli
real, started = runs.train_and_evaluate, []
def train(spec, run_dir, progress=None):
    started.append(spec)
    if len(started) == 2:
        os.kill(os.getpid(), signal.SIGKILL)  # the process dies inside the second run
    return real(spec, run_dir, progress)
runs.train_and_evaluate = train
sys.exit(cli(sys.argv[1:]))
"""


def test_a_kill_mid_run_resumes_to_the_rows_of_one_run(tmp_path) -> None:
    import os
    import subprocess
    import sys

    argv = [*TINY, "--variants", "baseline", "noise"]
    killed = tmp_path / "killed"
    run = subprocess.run(
        [sys.executable, "-c", KILL_IN_SECOND_RUN, *argv, "--out", str(killed)], env=os.environ
    )
    assert run.returncode == -9
    assert len(list(killed.glob("runs/*/result.json"))) == 1  # the first run is kept
    assert compare.cli([*argv, "--out", str(killed)]) == 0
    assert compare.cli([*argv, "--out", str(tmp_path / "whole")]) == 0
    rows = [json.loads((d / "results.json").read_text()) for d in (killed, tmp_path / "whole")]
    assert rows[0] == rows[1]


def test_level_episodes_evaluate_each_run_level_by_level(tmp_path) -> None:
    out = tmp_path / "levels"
    argv = ["--env", "ComplexityHighway-v0", "--variants", "baseline", "oracle", "--seeds", "1",
            "--timesteps", "20", "--eval-episodes", "1", "--level-episodes", "1",
            "--workers", "1", "--out", str(out)]  # fmt: skip
    summary = compare.main(argv)
    assert summary["runs_finished"] == 2 and set(summary["by_level"]) == {"0", "1", "2", "3", "4"}
    for s in summary["by_level"].values():
        assert set(s["variants"]) == {"baseline", "oracle"}
        assert s["variants"]["oracle"]["crash_rate"]["n_values"] == 1
        assert "oracle" in s["differences_vs_baseline"]
    result = json.loads(next((out / "runs").glob("*oracle*/result.json")).read_text())
    started = [c["episodes"][0] for c in result["episodes_by_level"].values()]
    assert len(started) == 5 and {e["scenario_seed"] for e in started} == {runs.LEVEL_SEED_OFFSET}
    assert result["spec"]["level_episodes"] == 1
    windows = result["window_episodes"]  # five plain episodes, each step's rubric level
    assert [e["seed"] for e in windows["episodes"]] == [
        runs.LEVEL_SEED_OFFSET + k for k in range(5)
    ]
    for e in windows["episodes"]:
        assert len(e["scores"]["rubric_level"]) == e["n_steps"] > 0
        assert set(e["scores"]["rubric_level"]) <= set(range(5))
        assert e["crash_step"] is None or 1 <= e["crash_step"] <= e["n_steps"]
    by_window = summary["by_window_level"]
    assert set(by_window["variants"]) == {"baseline", "oracle"}
    assert set(by_window["differences_vs_baseline"]) == {"oracle"}
    counted = sum(c["windows"] for c in by_window["variants"]["oracle"].values())
    first = math.ceil(windows["window_s"] * windows["policy_hz"] - 1e-9)
    assert counted == sum(  # from the first full window until the crash or the last seen
        max(0, e["crash_step"] - first if e["crash_step"] else e["n_steps"] - 2 * first + 1)
        for e in windows["episodes"]
    )
    complex_levels = summary["complex_levels"]  # levels 3 and 4 together, both ways
    assert complex_levels["levels"] == "3-4"
    assert complex_levels["episode"]["variants"]["oracle"]["crash_rate"]["n_values"] == 2
    assert "oracle" in complex_levels["episode"]["differences_vs_baseline"]
    pooled = complex_levels["window"]["variants"]["oracle"]["3-4"]["windows"]
    assert pooled == sum(by_window["variants"]["oracle"][k]["windows"] for k in ("3", "4"))
    report = (out / "report.md").read_text()
    assert "## By complexity level" in report
    assert "## Complex traffic: levels 3-4 together" in report
    section = report.split("## Complex traffic")[1].split("\n## ")[0]
    assert len(re.findall(r"^\| (baseline|oracle) \| [0-9.]+ \[.* \| \d+ \| ", section, re.M)) == 2
    level_rows = r"^\| [0-4] \| (baseline|oracle) \| [0-9.]+ \[[^|]+\| [0-9.]+ \["
    assert len(re.findall(level_rows, report, re.M)) == 10  # crash rate, then speed
    assert "## By the level of each 4 s window" in report
    assert "![crash rate by level](levels.png)" in report
    assert (out / "levels.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(re.findall(r"^\| [0-4] \| (baseline|oracle) \| \d+ \| \d+ \|", report, re.M)) == 10
    # without the option a run's spec, and so its key and folder settings, are as before
    args = compare.parse_args(argv[:-2] + ["--level-episodes", "0"]).resolved()
    spec = compare.plan_runs(args)[0]
    assert "level_episodes" not in spec.to_dict() and spec.key() != result["key"]
    with pytest.raises(ValueError, match="--level-episodes needs a Complexity"):
        compare.parse_args([*TINY, "--level-episodes", "2"]).resolved()


def test_window_summary_pairs_the_same_seed_and_scenario() -> None:
    from envcomplex.study.summary import window_summary

    def run(variant: str, crash_step: int | None) -> dict:
        episode = {"seed": 5, "n_steps": 10, "crash_step": crash_step,
                   "scores": {"rubric_level": [3] * 10}}  # fmt: skip
        w = {"window_s": 2.0, "policy_hz": 1.0, "episodes": [episode]}
        return {"spec": {"variant": variant, "seed": 0}, "window_episodes": w}

    # baseline crashes in step 6: windows ending at steps 2..5 counted, the last 2 s before it
    # (steps 4, 5) positive; oracle never crashes: windows 2..8 (the later ones' next 2 s
    # were not seen), none positive
    s = window_summary({"a": run("baseline", 6), "b": run("oracle", None)}, ["baseline", "oracle"])
    base, oracle = s["variants"]["baseline"]["3"], s["variants"]["oracle"]["3"]
    assert (base["windows"], base["crashes"], base["mean"]) == (4, 2, 0.5)
    assert (oracle["windows"], oracle["crashes"], oracle["mean"]) == (7, 0, 0.0)
    assert s["differences_vs_baseline"]["oracle"]["3"]["mean"] == -0.5
    assert s["variants"]["oracle"]["0"]["windows"] == 0
    assert window_summary({"a": {"spec": {"variant": "baseline", "seed": 0}}}, ["baseline"]) == {}


def test_a_level_no_run_reaches_is_reported_as_such() -> None:
    from envcomplex.study.report import _level_lines
    from envcomplex.study.summary import level_summary

    row = {"variant": "baseline", "seed": 0, "scenario_seed": 7, "episode_return": 1.0,
           "crashed": True, "mean_speed": 20.0}  # fmt: skip
    results = {"r": {"episodes_by_level": {"0": {"episodes": [row]},
                                           "4": {"unreachable": "level 4 cannot be reached"}}}}  # fmt: skip
    by_level = level_summary(results, ["baseline"])
    assert by_level["4"] == {"unreachable": "level 4 cannot be reached"}
    assert by_level["0"]["variants"]["baseline"]["crash_rate"]["mean"] == 1.0
    lines = _level_lines(by_level)
    assert "| 4 | – | not reachable | | | | |" in lines
    assert any(line.startswith("| 0 | baseline | 1.000") for line in lines)
