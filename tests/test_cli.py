"""Tests of envcomplex.cli, and of every command's answer to bad input: one ``error:`` line
on stderr, exit status 2, no traceback."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

from envcomplex.cli import (
    ArgumentParser,
    UsageError,
    at_least,
    check_env_id,
    make_out_dir,
    positive,
    run,
)

ROOT = Path(__file__).resolve().parents[1]


def _status(main, argv: list[str]) -> int:
    """What ``python -m`` would exit with: ``run(main)``, or argparse's own exit."""
    try:
        return run(main, argv)
    except SystemExit as e:
        return e.code


def test_parser_errors_are_one_line_with_status_2(capsys) -> None:
    p = ArgumentParser(prog="x")
    p.add_argument("--rounds", type=at_least(1), default=3, help="rounds")
    p.add_argument("--seconds", type=positive, default=1.0, help="seconds")
    for argv, words in [
        (["--rounds", "0"], "argument --rounds: must be >= 1, got 0"),
        (["--rounds", "1.5"], "argument --rounds: not an integer: '1.5'"),
        (["--seconds", "-2"], "argument --seconds: must be > 0, got -2"),
        (["--seconds", "nan"], "argument --seconds: must be > 0, got nan"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            p.parse_args(argv)
        assert exit_info.value.code == 2
        assert capsys.readouterr().err == f"error: {words} (see --help)\n"
    assert p.parse_args(["--rounds", "2", "--seconds", "0.5"]).rounds == 2
    p.add_argument("--out", default=None, help="folder (unset: a new one)")
    shown = p.format_help()
    assert (
        "(default: 3)" in shown and "(default: None)" not in shown
    )  # only defaults that say something


def test_run_turns_a_usage_error_into_one_line(capsys) -> None:
    def main(argv):
        if argv:
            raise UsageError(f"--x {argv[0]}: no such file")
        return {"figures": 1}  # what a benchmark's main returns: success

    assert run(main, []) == 0
    assert run(lambda argv: 1, []) == 1  # a status main returns is kept
    assert run(main, ["a.csv"]) == 2
    assert capsys.readouterr().err == "error: --x a.csv: no such file\n"
    with pytest.raises(RuntimeError):  # a bug stays a traceback
        run(lambda argv: (_ for _ in ()).throw(RuntimeError("bug")), [])


def test_make_out_dir(tmp_path: Path) -> None:
    assert make_out_dir(tmp_path / "a" / "b").is_dir()
    (tmp_path / "file").write_text("")
    with pytest.raises(UsageError, match=r"--store .*file/sub: cannot make this folder"):
        make_out_dir(tmp_path / "file" / "sub", "--store")


def test_check_env_id() -> None:
    check_env_id("highway-fast-v0")  # highway-env's ids need no import by the caller
    with pytest.raises(
        UsageError,
        match=r"^--envs 'Nowhere-v0' is not a registered gym.*"
        r"highway-fast-v0",
    ):
        check_env_id("Nowhere-v0", "--envs")


def _cases(tmp: Path) -> list[tuple[str, str, list[str], str]]:
    """(module, its entry point, bad argv, words the error must hold), one or more per
    command of README's table. ``M``: a path that does not exist; ``B``: one under a file."""
    cases = [
        ("benchmarks.compare_agents:cli", "--timesteps -5", "--timesteps"),
        ("benchmarks.compare_agents:cli", "--out B", "--out"),
        ("benchmarks.agent_study:cli", "M", "summary.json"),
        ("envcomplex.predict", "M --out B --detector oracle", "reads a simulator"),
        ("envcomplex.detection.fetch", "nope", "invalid choice: 'nope'"),
        ("envcomplex.labels.cli", "check --labels M", "missing"),
        ("envcomplex.labels.cli", "template --bdd-root M --out B", "no 'videos' folder"),
        ("envcomplex.labels.cli", "serve --videos M --out B", "not a folder"),
        ("envcomplex.prepare", "--bdd-root M --labels M --detector oracle --out B", "videos"),
        ("envcomplex.prepare", "--bdd-root M --labels M --out M --workers 0", "--workers"),
        ("envcomplex.train", "--data M --out B", "manifest.json"),
        ("envcomplex.train", "--data M --out B --threads 0", "--threads"),
        ("envcomplex.evaluate", "--data M --folds 1", "--folds"),
        ("envcomplex.reach", "--classifier no-such --data M", "no-such.safetensors is missing"),
        ("envcomplex.reach", "--classifier complexity-sim --data M", "is not a sample store"),
        ("envcomplex.prepare", "--videos M --labels M --out B", "not a folder"),
        ("envcomplex.labels.cli", "template --videos M --out B", "not a folder"),
        ("envcomplex.data.toy", "--out M --videos 0", "--videos"),
        ("envcomplex.data.toy", "--out B --videos 1", "--out"),
        ("envcomplex.sim.record", "--env nope-v0 --out M.mp4", "--env nope-v0"),
        ("envcomplex.sim.record", "--seconds 0 --out M.mp4", "--seconds"),
        ("envcomplex.sim.make_dataset", "--videos 0 --out M", "--videos"),
        ("envcomplex.sim.make_dataset", "--videos 1 --out B", "--out"),
        ("envcomplex.sim.make_dataset", "--envs nope-v0 --videos 1 --out M", "--envs 'nope-v0'"),
        ("envcomplex.sim.rubric.calibrate", "--windows 5", "--windows"),
        ("envcomplex.sim.rubric.calibrate", "--env nope-v0", "--env 'nope-v0'"),
        ("envcomplex.sim.detectors.train_yolo", "--out B --epochs 0", "--epochs"),
        ("benchmarks.heatmap_speed", "--boxes -1", "--boxes"),
        ("benchmarks.env_overhead", "--rounds 0", "--rounds"),
        ("benchmarks.classifier_speed", "--batch 0", "--batch"),
        ("benchmarks.sim_perception", "--episodes 0", "--episodes"),
        ("benchmarks.prepare_speed:main_benchmark", "--repeat 0", "--repeat"),
        ("benchmarks.make_dataset_speed", "--videos 0", "--videos"),
        ("benchmarks.predict_speed", "--rounds 0", "--rounds"),
        ("benchmarks.predict_fallback", "--data M --store M", "missing"),
        ("benchmarks.domain_gap", "--sim M --sim-videos 0", "--sim-videos"),
        ("benchmarks.label_speed", "--volunteers 0", "--volunteers"),
        ("benchmarks.out_of_reach", "--data M --store M --classifier no-such", "no-such"),
        ("benchmarks.complexity_risk", "--episodes 0", "--episodes"),
        ("benchmarks.backend_overhead", "--workers 0", "--workers"),
        ("benchmarks.label_efficiency", "--preset huge --out M", "--preset must be one of"),
        ("benchmarks.label_efficiency", "--workers 0 --out M", "--workers"),
        ("benchmarks.label_efficiency", "--out B", "--out"),
        ("benchmarks.stress", "--policy M.zip", "no such file"),
        ("benchmarks.stress", "--policy idm --episodes 0", "--episodes"),
        ("benchmarks.dial_speed", "--resets 0", "--resets"),
        ("envcomplex.sim.dial", "--envs nope-v0 --out M", "--envs 'nope-v0'"),
    ]
    paths = {"M": str(tmp / "missing"), "B": str(tmp / "file" / "out")}
    out = []
    for target, argv, words in cases:
        module, _, entry = target.partition(":")
        argv = [paths[a[0]] + a[1:] if a[0] in paths else a for a in argv.split()]
        out.append((module, entry or "main", argv, words))
    return out


def test_every_command_answers_bad_input_with_one_error_line(tmp_path: Path, capsys) -> None:
    (tmp_path / "file").write_text("")
    for module, entry, argv, words in _cases(tmp_path):
        main = getattr(importlib.import_module(module), entry)
        status = _status(main, argv)
        err = capsys.readouterr().err.strip().splitlines()
        where = f"{module} {' '.join(argv)}"
        assert status == 2, f"{where}: exit status {status}, stderr {err}"
        errors = [line for line in err if line.startswith("error: ")]
        assert len(errors) == 1 and words in errors[0], f"{where}: {err}"
        assert not any("Traceback" in line for line in err), where


def test_every_command_has_help(tmp_path: Path, capsys) -> None:
    for module, entry, *_ in _cases(tmp_path):
        main = getattr(importlib.import_module(module), entry)
        argv = ["check", "--help"] if module == "envcomplex.labels.cli" else ["--help"]
        assert _status(main, argv) == 0, module
        shown = capsys.readouterr().out
        command = f"usage: python -m {module.removesuffix('.cli').removesuffix('.calibrate')}"
        assert shown.startswith(command) and "-h, --help" in shown, (module, shown[:80])


def test_the_cases_cover_every_command_in_the_readme(tmp_path: Path) -> None:
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Commands") : readme.index("## Headline figures")]
    commands = set(re.findall(r"^\| `python -m ([\w.]+)", table, re.M))
    cases = _cases(tmp_path)
    covered = {module.removesuffix(".cli").removesuffix(".calibrate") for module, *_ in cases}
    assert len(commands) > 20 and commands <= covered, sorted(commands - covered)


def test_python_dash_m_prints_one_line_and_exits_2(tmp_path: Path) -> None:
    """The real command, not its main: the ``__main__`` block must go through ``run``."""
    for argv in (
        ["envcomplex.sim.record", "--env", "nope-v0", "--out", str(tmp_path / "x.mp4")],
        ["envcomplex.train", "--data", str(tmp_path), "--out", str(tmp_path / "o")],
    ):
        done = subprocess.run(
            [sys.executable, "-m", *argv], capture_output=True, text=True, cwd=ROOT, timeout=120
        )
        err = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(err) == 1 and err[0].startswith("error: "), err
