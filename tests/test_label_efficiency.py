"""Tests of envcomplex.label_efficiency (benchmarks.label_efficiency): the second labeller, the
campaign's orders, the headline counts, and a tiny real run that resumes after a kill, refuses
other settings and lists a failed training."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import envcomplex.label_efficiency as le
from envcomplex.jobs import read_skipped
from envcomplex.labels.segments import entropy, volunteer_order
from envcomplex.sim.rubric import DEFAULT_THRESHOLDS, score_to_level

# a run of seconds: 3 + 2 short highway drives, one size, one seed, two epochs a training
TINY = le.Preset(
    pool_videos=3,
    test_videos=2,
    sizes=(3,),
    seeds=1,
    detector="labels",
    envs="highway-fast-v0",  # the machinery, not the scenes: the fastest env
    seconds=12.0,
    min_test_segments=1,
    recipe_overrides=(("scratch", (("epochs", 2), ("min_steps", 2))),
                      ("init", (("epochs", 2), ("min_steps", 2)))),
)  # fmt: skip


def test_the_second_labeller_cuts_the_same_scores_at_lower_thresholds(tmp_path) -> None:
    scores = [0.5, 1.8, 3.0, 4.9, 7.5, 12.0, 15.0]
    record = {"video": "v", "segments": [
        {"start_s": 4 * k, "end_s": 4 * k + 4, "score": s, "driving": 1}
        for k, s in enumerate(scores)]}  # fmt: skip
    (tmp_path / "scores").mkdir()
    (tmp_path / "scores" / "v.json").write_text(json.dumps(record))
    rows = le.write_second_labels(tmp_path).read_text().splitlines()
    assert rows[0] == "video,start_s,end_s,complexity,driving" and len(rows) == 1 + len(scores)
    levels = [int(r.split(",")[3]) for r in rows[1:]]
    thresholds = le.second_labeller_thresholds()
    assert levels == [score_to_level(s, thresholds) for s in scores]
    shipped = [score_to_level(s, DEFAULT_THRESHOLDS) for s in scores]
    assert all(a >= b for a, b in zip(levels, shipped)) and levels != shipped  # complex sooner


def test_the_orders_are_the_apps() -> None:
    ids = [f"v{k}@{4 * k}" for k in range(40)]
    probs = np.random.default_rng(0).dirichlet(np.ones(5), size=len(ids))
    h = dict(zip(ids, entropy(probs).tolist()))
    ranked = le.order("init-uncertainty", ids, 0, h)
    assert ranked == volunteer_order(ids, "lead", 0, 0.0, h)
    assert [h[s] for s in ranked] == sorted(h.values(), reverse=True)  # most uncertain first
    random0, random1 = le.order("init", ids, 0, h), le.order("scratch", ids, 1, h)
    assert sorted(random0) == sorted(ids) and random0 != random1
    assert le.order("scratch", ids, 0, h) == random0  # the seed decides, not the method


def test_the_headline_reads_the_grid_and_between_its_points() -> None:
    points = [{"n": 0, "mean": 0.5}, {"n": 100, "mean": 0.6}, {"n": 400, "mean": 0.8},
              {"n": 1600, "mean": 0.9}]  # fmt: skip
    need = le.needed(points, 0.7)
    assert need["grid"] == 400 and need["interpolated"] == pytest.approx(200.0)
    assert le.needed(points, 0.95) == {"grid": None, "interpolated": None}
    assert le.needed(points, 0.4)["grid"] == 0

    def curve(means):
        return {m: [{"n": n, "mean": v} for n, v in zip((0, 100, 400, 1600), means)]
                for m in le.METRICS}  # fmt: skip

    by_method = {"scratch": curve([0.5, 0.2, 0.6, 1.0]), "init": curve([0.5, 0.7, 0.85, 0.98]),
                 "init-uncertainty": curve([0.5, 0.92, 0.95, 0.98])}  # fmt: skip
    head = le.headline(by_method, seconds_per_segment=9.0)
    recall = head["macro_recall"]
    assert recall["all_labels"] == 1.0
    assert recall["methods"]["scratch"]["0.9"]["grid"] == 1600  # N = 0 is not from scratch
    assert recall["methods"]["init-uncertainty"]["0.9"]["grid"] == 100
    assert recall["methods"]["init-uncertainty"]["0.9"]["labelling_hours"] == 0.25
    assert recall["methods"]["init"]["0.95"]["grid"] == 1600
    assert head["goal"]["met"] and head["goal"]["segments"] == 100


def test_the_interval_holds_the_mean_and_widens_with_disagreeing_seeds() -> None:
    labels = np.repeat(np.arange(5), 20)
    groups = np.repeat([f"v{k}" for k in range(25)], 4)
    right = labels.copy()
    wrong = (labels + 1) % 5
    same = le.intervals([right, right, right], labels, groups, n_boot=200)["accuracy"]
    assert same == {"mean": 1.0, "ci_low": 1.0, "ci_high": 1.0, "n_seeds": 3}
    mixed = le.intervals([right, wrong, right], labels, groups, n_boot=200)["accuracy"]
    assert mixed["mean"] == pytest.approx(2 / 3)
    assert mixed["ci_low"] < mixed["mean"] < mixed["ci_high"]


# -- a tiny real run --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One finished tiny run; tests copy its folder (the data is what takes time)."""
    out = tmp_path_factory.mktemp("le") / "run"
    le.PRESETS["tiny"] = TINY
    try:
        status = le.main(["--preset", "tiny", "--out", str(out), "--workers", "1",
                          "--json", str(out.parent / "figures.json"), "--boot", "100",
                          "--plot", str(out.parent / "curves.png")])  # fmt: skip
    finally:
        del le.PRESETS["tiny"]
    assert status == 0
    return out


def _untrained(run):
    """``run`` as it was about to train (its trainings and results gone); the data stays,
    since it is what takes time (and a store records its absolute box folder)."""
    for sub in ("results", "work/trainings"):
        shutil.rmtree(run / sub, ignore_errors=True)
    (run / "skipped.csv").unlink(missing_ok=True)
    return run


def test_a_tiny_run_gives_every_curve_and_resumes_with_nothing_to_do(tiny_run, capsys) -> None:
    figures = json.loads((tiny_run.parent / "figures.json").read_text())
    assert (tiny_run.parent / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert figures["drive_cpu_hours"] > 0 and figures["headline"]["goal"]["text"]
    pool = figures["pool_segments"]
    assert figures["complete"] and figures["trainings_done"] == figures["trainings_planned"] == 5
    assert figures["test_segments"] >= 2 and sum(figures["test_levels"]) == figures["test_segments"]
    for method in le.METHODS:
        for metric in le.METRICS:
            ns = [p["n"] for p in figures["curves"][method][metric]]
            assert ns == [0, 3, pool]
            assert all(
                p["ci_low"] <= p["mean"] <= p["ci_high"] for p in figures["curves"][method][metric]
            )
    n0 = {m: figures["curves"][m]["accuracy"][0]["mean"] for m in le.METHODS}
    assert len(set(n0.values())) == 1  # N = 0: the shipped classifier, the same for all
    results = {r["key"]: r for r in figures["results"]}
    assert (
        results["scratch-n3-seed0"]["repeats"] >= 1
        and sum(results["scratch-n3-seed0"]["levels"]) == 3
    )
    assert not list(tiny_run.glob("work/trainings/*/checkpoint"))  # removed once saved
    le.PRESETS["tiny"] = TINY
    try:
        assert (
            le.main(["--preset", "tiny", "--out", str(tiny_run), "--workers", "1", "--boot", "100"])
            == 0
        )
    finally:
        del le.PRESETS["tiny"]
    assert "5 trainings: 5 done before, 0 to do" in capsys.readouterr().out


def test_other_settings_are_refused_naming_them(tiny_run, tmp_path, capsys) -> None:
    le.PRESETS["tiny"] = TINY
    out = tiny_run
    le.PRESETS["tiny2"] = replace(TINY, pool_seed=7)
    try:
        assert (
            le.main(["--preset", "tiny2", "--out", str(out), "--workers", "1", "--boot", "100"])
            == 2
        )
    finally:
        del le.PRESETS["tiny"], le.PRESETS["tiny2"]
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: {out} was made with other settings: pool_seed 2000000 (now 7)")


def test_a_failed_training_is_listed_and_the_others_go_on(tiny_run, tmp_path, monkeypatch) -> None:
    out = _untrained(tiny_run)
    real = le.train_point

    def broken(point):
        if point.key == "init-n3-seed0":
            raise RuntimeError("out of memory (a test)")
        return real(point)

    monkeypatch.setattr(le, "train_point", broken)
    monkeypatch.setitem(le.PRESETS, "tiny", TINY)
    assert le.main(["--preset", "tiny", "--out", str(out), "--workers", "1", "--boot", "100"]) == 1
    (row,) = read_skipped(out / "skipped.csv")
    assert (row.item, row.outcome, row.reason) == ("init-n3-seed0", "failed", "error")
    assert "out of memory (a test)" in row.detail
    assert len(list((out / "results").glob("*.json"))) == 4
    monkeypatch.setattr(le, "train_point", real)
    assert le.main(["--preset", "tiny", "--out", str(out), "--workers", "1", "--boot", "100"]) == 0
    assert read_skipped(out / "skipped.csv") == []


KILL_IN_SECOND_TRAINING = """
import os, signal, sys
import envcomplex.label_efficiency as le
import envcomplex.train as train
sys.path.insert(0, os.environ["TESTS"])
from test_label_efficiency import TINY
le.PRESETS["tiny"] = TINY
real, trainings = train._save_checkpoint, []
def save(folder, *args, **kwargs):
    real(folder, *args, **kwargs)
    if folder not in trainings:
        trainings.append(folder)
    if len(trainings) == 2:  # the second training dies after its first epoch's checkpoint
        os.kill(os.getpid(), signal.SIGKILL)
train._save_checkpoint = save
sys.exit(le.main(sys.argv[1:]))
"""


def test_a_kill_mid_training_resumes_to_the_same_results(tiny_run, tmp_path) -> None:
    reference = tmp_path / "reference"
    shutil.copytree(tiny_run / "results", reference)
    out = _untrained(tiny_run)
    argv = ["--preset", "tiny", "--out", str(out), "--workers", "1", "--boot", "100"]
    env = {**os.environ, "TESTS": os.path.dirname(__file__)}
    killed = subprocess.run([sys.executable, "-c", KILL_IN_SECOND_TRAINING, *argv], env=env)
    assert killed.returncode == -9
    assert len(list((out / "results").glob("*.json"))) == 1
    (checkpoint,) = out.glob("work/trainings/*/checkpoint")  # the second's, after one epoch
    assert json.loads((checkpoint / "state.json").read_text())["epoch"] == 0
    le.PRESETS["tiny"] = TINY
    try:
        assert le.main(argv) == 0
    finally:
        del le.PRESETS["tiny"]
    for path in sorted(reference.glob("*.json")):
        again = json.loads((out / "results" / path.name).read_text())
        first = json.loads(path.read_text())
        assert again["predicted"] == first["predicted"], path.name  # bit for bit
        assert again["subset_sha"] == first["subset_sha"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--preset", "huge"], "--preset must be one of"),
        (["--workers", "0"], "--workers"),
        (["--fresh", "--report-only"], "--fresh and --report-only"),
    ],
)
def test_bad_input_is_one_error_line(tmp_path, capsys, argv, message) -> None:
    try:
        status = le.main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as e:  # argparse's own refusals
        status = e.code
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0]
