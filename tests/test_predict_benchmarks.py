"""Tests of the real-video benchmarks: predict_speed, predict_fallback and domain_gap, each
on a small input, for figures that add up (not for their values)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import domain_gap, predict_fallback, predict_speed
from envcomplex import prepare
from envcomplex.sim import make_dataset


@pytest.fixture(scope="module")
def heldout(tmp_path_factory) -> tuple[Path, Path]:
    """Two 8 s simulator videos of a seed the shipped classifier never saw, and their store."""
    root = tmp_path_factory.mktemp("heldout")
    data, store = root / "data", root / "store"
    argv = ["--videos", "2", "--seconds", "8", "--seed", "424242", "--out", str(data)]
    assert make_dataset.main([*argv, "--no-progress"]) == 0
    argv = ["--bdd-root", str(data), "--labels", str(data / "labels.csv"), "--out", str(store)]
    assert prepare.main([*argv, "--detector", "labels", "--no-progress", "--previews", "0"]) == 0
    return data, store


def test_predict_speed_figures_add_up(
    real_dashcam_dir: Path, yolov3_tiny_dir: Path, tmp_path
) -> None:
    out = tmp_path / "speed.json"
    argv = ["--video", str(real_dashcam_dir / "udacity-solidWhiteRight.mp4"), "--rounds", "1"]
    figures = predict_speed.main([*argv, "--model-dir", str(yolov3_tiny_dir), "--json", str(out)])
    assert figures["segments"] == 2 and figures["keyframes"] == 24
    assert figures["seconds_per_video_second"] == pytest.approx(
        figures["wall_s"] / figures["video_seconds"]
    )
    shares = [v for k, v in figures.items() if k.startswith("share_")]
    assert sum(shares) == pytest.approx(1.0) and min(shares[:-1]) >= 0
    assert (
        figures["detector_ms_per_frame"] > 0
        and figures["annotated_video_seconds_per_video_second"] > 0
    )
    assert json.loads(out.read_text())["wall_s"] == pytest.approx(figures["wall_s"])


def test_fallback_accuracies(heldout) -> None:
    data, store = heldout
    figures = predict_fallback.main(["--data", str(data), "--store", str(store)])
    assert figures["samples"] == 4 and sum(figures["levels"]) == 4
    names = ["true_dynamics", "fallback", "constant_50_kmh", "constant_90_kmh", "constant_120_kmh"]
    for name in names:
        assert 0 <= figures[f"accuracy_{name}"] <= 1
    for name in names[1:]:
        cost = 100 * (figures["accuracy_true_dynamics"] - figures[f"accuracy_{name}"])
        assert figures[f"cost_points_{name}"] == pytest.approx(cost)


def test_fallback_compares_other_classifiers_with_paired_intervals(heldout, tmp_path) -> None:
    data, store = heldout
    figures = predict_fallback.main(["--data", str(data), "--store", str(store), "--boot", "200",
                                     "--compare", "same=complexity-sim"])  # fmt: skip
    assert figures["rows"][-2:] == ["same, true dynamics", "same, fallback"]
    assert figures["cost_points_same_true_dynamics"] == 0  # the same weights: no cost
    assert figures["cost_points_same_true_dynamics_ci95"] == [0.0, 0.0]
    assert figures["cost_macro_recall_points_same_fallback"] == pytest.approx(
        figures["cost_macro_recall_points_fallback"]
    )
    low, high = figures["cost_macro_recall_points_fallback_ci95"]
    assert low <= high


def test_video_weights_draw_whole_videos() -> None:
    import numpy as np

    groups = np.array(["a", "a", "b", "c", "c", "c"])
    weights = predict_fallback.video_weights(groups, 50, 0)
    assert weights.shape == (50, 6) and (weights.sum(1) > 0).all()
    assert (weights[:, 0] == weights[:, 1]).all() and (weights[:, 3] == weights[:, 5]).all()


def test_fallback_refuses_the_training_seed(tmp_path, capsys) -> None:
    data = tmp_path / "data"
    assert (
        make_dataset.main(["--videos", "1", "--seconds", "4", "--out", str(data), "--no-progress"])
        == 0
    )
    store = tmp_path / "store"
    argv = ["--bdd-root", str(data), "--labels", str(data / "labels.csv"), "--out", str(store)]
    assert prepare.main([*argv, "--detector", "labels", "--no-progress", "--previews", "0"]) == 0
    from envcomplex.cli import run

    assert run(predict_fallback.main, ["--data", str(data), "--store", str(store)]) == 2
    assert "training seed" in capsys.readouterr().err


def test_domain_gap_compares_the_three_sources(
    heldout, real_dashcam_dir, yolov3_tiny_dir, tmp_path
) -> None:
    data, _ = heldout
    png = tmp_path / "gap.png"
    argv = [
        "--sim",
        str(data),
        "--sim-videos",
        "1",
        "--real",
        str(real_dashcam_dir / "udacity-solidWhiteRight.mp4"),
    ]
    figures = domain_gap.main([*argv, "--model-dir", str(yolov3_tiny_dir), "--plot", str(png)])
    for source in ("sim_oracle", "sim_yolov3_tiny", "real_yolov3_tiny"):
        assert sum(figures[f"{source}.level_share"]) == pytest.approx(1.0)
        share = sum(figures[f"{source}.group_share"].values())
        assert share == pytest.approx(1.0 if figures[f"{source}.boxes_per_keyframe"] else 0.0)
    assert figures["sim_oracle.segments"] == figures["sim_yolov3_tiny.segments"] == 2
    assert figures["real_yolov3_tiny.keyframes"] == 24
    assert (
        figures["sim_oracle.boxes_per_keyframe"] > 0
        and figures["real_yolov3_tiny.boxes_per_keyframe"] > 0
    )
    assert png.read_bytes()[:4] == b"\x89PNG"
