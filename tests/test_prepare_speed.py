"""Tests of benchmarks.prepare_speed on short real videos (slow: real YOLOv3-tiny)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.prepare_speed import main_benchmark


@pytest.mark.slow
def test_benchmark_figures_add_up(tmp_path: Path, yolov3_tiny_dir: Path) -> None:
    out = tmp_path / "speed.json"
    figures = main_benchmark(
        [
            "--duration-s",
            "8",
            "--videos",
            "2",
            "--repeat",
            "1",
            "--json",
            str(out),
            "--model-dir",
            str(yolov3_tiny_dir),
        ]  # fmt: skip
    )
    assert figures["segments_per_video"] == 2 and figures["samples_per_video"] == 2
    assert figures["prepare_over_predict"] == pytest.approx(
        figures["prepare_seconds_per_video_rounds"][0]
        / figures["predict_seconds_per_video_rounds"][0]
    )
    parts = sum(figures[f"prepare_{k}_seconds_per_video"] for k in ("decode", "detect", "heatmaps"))
    assert 0 < parts < 2 * figures["prepare_seconds_per_video"]
    best = figures["workers_for_800"]
    assert figures["hours_for_800_videos"] == pytest.approx(
        800 * figures[f"command_seconds_per_video_{best}_worker{'s' if best == 2 else ''}"] / 3600
    )
    assert json.loads(out.read_text())["videos"] == 2
