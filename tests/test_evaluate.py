"""Tests of envcomplex.evaluate: the k-fold report, its files, ablations, damaged stores."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from envcomplex.data import StoreSpec
from envcomplex.data.toy import make_toy_store
from envcomplex.evaluate import NETWORK, main

SMALL = {
    "head_dim": 8,
    "camera_layers": 1,
    "dynamics_layers": 1,
    "mlp_hidden": 16,
    "branch_dim": 16,
    "dynamics_conv_channels": 8,
}


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture
def store(tmp_path):
    spec = StoreSpec(heatmap_shape=(12, 8, 16))
    return make_toy_store(
        tmp_path / "store", 12, 6, spec=spec, class_shares=(0.3, 0.3, 0.2, 0.1, 0.1), seed=2
    )


def test_report_has_every_method_on_the_same_folds(store, tmp_path, capsys, monkeypatch) -> None:
    cfg = tmp_path / "small.json"
    cfg.write_text(json.dumps(SMALL))
    out = tmp_path / "eval"
    args = [
        "--data",
        str(store.root),
        "--out",
        str(out),
        "--folds",
        "3",
        "--epochs",
        "2",
        "--model-config",
        str(cfg),
        "--ablations",
        "--val-fraction",
        "0.25",
    ]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    methods = list(report["summary"])
    assert methods[:3] == [NETWORK, f"{NETWORK} camera only", f"{NETWORK} dynamics only"]
    assert {
        "majority class",
        "object-count thresholds",
        "gradient boosting on features",
        "logistic regression on features",
    } <= set(methods)
    assert report["box_counts_estimated_from_heat"] == 0
    tested = [v for f in report["fold_info"] for v in f["test_videos"]]
    assert sorted(tested) == sorted(set(store.groups.tolist()))  # each video tested once
    for method in methods:
        folds = report["per_fold"][method]
        assert len(folds) == 3
        pooled = np.asarray(report["summary"][method]["pooled"]["confusion"])
        assert pooled.sum() == len(store)  # every sample predicted exactly once
        np.testing.assert_array_equal(pooled, sum(np.asarray(f["confusion"]) for f in folds))
        mean = report["summary"][method]["folds"]["accuracy"]["mean"]
        assert mean == pytest.approx(np.mean([f["accuracy"] for f in folds]))
    majority = report["summary"]["majority class"]["folds"]["quadratic_weighted_kappa"]["mean"]
    assert majority == pytest.approx(0.0, abs=1e-9) or np.isnan(majority)
    md = (out / "report.md").read_text()
    assert "| Acc (%) |" in md and "mean ± std" in md and "Fold 2" in md
    assert len(list(out.glob("confusion_*.png"))) == len(methods)
    assert json.loads((out / "report.json").read_text())["folds"] == 3
    assert (out / "fold-0" / "camera" / "model.safetensors").is_file()
    assert f"wrote {out}" in capsys.readouterr().out
    import envcomplex.evaluate as evaluate

    trained = []
    monkeypatch.setattr(evaluate, "_fit_task", lambda task: trained.append(task[5]))
    assert main(args) == 0  # a rerun resumes: finished folds are reused, not retrained
    assert trained == []
    monkeypatch.undo()
    again = json.loads((out / "report.json").read_text())
    assert again["per_fold"][NETWORK] == report["per_fold"][NETWORK]
    # two processes of one thread each: the same runs, so the same predictions
    other = tmp_path / "parallel"
    assert main([*args, "--out", str(other), "--workers", "2"]) == 0
    parallel = json.loads((other / "report.json").read_text())
    assert parallel["workers"] == 2 and parallel["threads"] == 1
    for method in methods[:3]:
        assert parallel["per_fold"][method] == report["per_fold"][method], method
    capsys.readouterr()
    assert main([*args, "--out", str(other), "--epochs", "3"]) == 2  # other settings
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: {other} was made with other settings: train_config ")
    assert "--fresh" in line


def test_a_failed_run_is_listed_and_retried(store, tmp_path, monkeypatch, capsys) -> None:
    """A training run that raises is listed in skipped.csv, no report is written, and the
    rerun trains only that run."""
    import envcomplex.evaluate as evaluate
    from envcomplex.jobs import read_skipped

    real = evaluate.fit
    trained, failing = [], ["fold-1"]

    def broken(store, train_idx, val_idx, config, tc, folder, **kwargs):
        if not (Path(folder) / "model.safetensors").exists():
            trained.append(Path(folder).relative_to(out).as_posix())
        if Path(folder).parent.name in failing:
            raise RuntimeError("out of memory")
        return real(store, train_idx, val_idx, config, tc, folder, **kwargs)

    out = tmp_path / "eval"
    args = ["--data", str(store.root), "--out", str(out), "--folds", "2", "--epochs", "1",
            "--val-fraction", "0.25", "--branches", "camera"]  # fmt: skip
    monkeypatch.setattr(evaluate, "fit", broken)
    assert main(args) == 1
    (row,) = read_skipped(out / "skipped.csv")
    assert (row.item, row.outcome, row.detail) == (
        "fold-1/camera",
        "failed",
        "RuntimeError: out of memory",
    )
    assert "training runs failed: fold-1/camera" in capsys.readouterr().err
    assert not (out / "report.json").exists()
    failing.clear()
    trained.clear()
    assert main(args) == 0
    assert trained == ["fold-1/camera"]  # only the failed run is trained again
    assert read_skipped(out / "skipped.csv") == [] and (out / "report.json").is_file()


def test_damaged_store_names_the_shard(store, tmp_path, capsys) -> None:
    path = store.root / store.shard_names[3] / "heatmaps.npy"
    path.write_bytes(path.read_bytes()[:500])
    with pytest.raises(SystemExit) as exit_info:  # one error line, before any fold trains
        main(["--data", str(store.root), "--out", str(tmp_path / "e"), "--folds", "3"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.startswith("error: ")
    assert re.search(rf"shard '{store.shard_names[3]}'.*heatmaps.npy is damaged", err)
    assert not (tmp_path / "e").exists()


KILL_IN_A_FOLD = """
import os, signal, sys
import envcomplex.train as train
from envcomplex.evaluate import main
real = train._save_checkpoint
def save(folder, *args, **kwargs):
    real(folder, *args, **kwargs)
    if "fold-1" in str(folder):
        os.kill(os.getpid(), signal.SIGKILL)  # fold 1 dies after its first epoch's checkpoint
train._save_checkpoint = save
sys.exit(main(sys.argv[1:]))
"""


def test_a_kill_mid_fold_resumes_from_its_checkpoint_to_the_same_report(store, tmp_path) -> None:
    import os
    import subprocess
    import sys

    base = ["--data", str(store.root), "--folds", "2", "--epochs", "2", "--val-fraction",
            "0.25", "--branches", "camera", "--threads", "1"]  # fmt: skip
    killed = tmp_path / "killed"
    argv = [*base, "--out", str(killed)]
    run = subprocess.run([sys.executable, "-c", KILL_IN_A_FOLD, *argv], env=os.environ)
    assert run.returncode == -9
    assert (killed / "fold-0" / "camera" / "model.safetensors").is_file()
    assert (killed / "fold-1" / "camera" / "checkpoint" / "state.json").is_file()
    assert not (killed / "fold-1" / "camera" / "model.safetensors").exists()
    assert main(argv) == 0
    assert main([*base, "--out", str(tmp_path / "whole")]) == 0
    a, b = (json.loads((d / "report.json").read_text()) for d in (killed, tmp_path / "whole"))
    assert a["per_fold"] == b["per_fold"]
