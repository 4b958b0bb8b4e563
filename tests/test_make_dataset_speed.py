"""Tests of benchmarks.make_dataset_speed on one tiny video per run."""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.make_dataset_speed import main


def test_figures_are_written(tmp_path: Path) -> None:
    path = tmp_path / "speed.json"
    figures = main(["--videos", "1", "--seconds", "4", "--size", "64x36", "--json", str(path)])
    written = json.loads(path.read_text())
    assert written["videos"] == 1 and written["size"] == "64x36"
    for key in ("s_per_video_1w", "wall_s_per_video_1w", "wall_s_per_video_2w", "speedup_2w"):
        assert written[key] == figures[key] > 0
    assert written["hours_for_800_2w"] == figures["wall_s_per_video_2w"] * 800 / 3600
