"""Tests of benchmarks.prepare_speed on a short video (slow: it writes 1280x720 frames)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.prepare_speed import main_benchmark


@pytest.mark.slow
def test_benchmark_figures_add_up(tmp_path: Path) -> None:
    out = tmp_path / "speed.json"
    figures = main_benchmark(
        ["--duration-s", "4.2", "--videos", "2", "--repeat", "1", "--json", str(out)]
    )
    parts = figures["keyframes_s"] + figures["heatmaps_s"] + figures["dynamics_s"]
    assert figures["seconds_per_video_no_detector"] == pytest.approx(parts)
    assert figures["process_video_wall_s"] >= parts > 0
    assert figures["darknet_tiny_detect_s"] > 0 and "1 segments" in figures["video"]
    assert json.loads(out.read_text())["keyframes_s"] == pytest.approx(figures["keyframes_s"])
