"""benchmarks.env_overhead: the figures it writes and its plot of the rounds."""

from __future__ import annotations

import json

import pytest

from benchmarks.env_overhead import main

pytestmark = pytest.mark.usefixtures("one_thread")


def test_a_short_run_writes_its_figures_and_plot(tmp_path) -> None:
    out, png = tmp_path / "figures.json", tmp_path / "rounds.png"
    figures = main(["--steps", "4", "--rounds", "2", "--json", str(out), "--plot", str(png)])
    saved = json.loads(out.read_text())
    assert saved["ratio_oracle"] == pytest.approx(figures["ratio_oracle"])
    assert saved["ratio_oracle"] == pytest.approx(saved["oracle_step_ms"] / saved["base_step_ms"])
    variants = {"base", "highway_env", "oracle"} | ({"yolo"} if "yolo_step_ms" in saved else set())
    assert set(saved["rounds_ms"]) == variants
    assert all(len(v) == 2 and min(v) > 0 for v in saved["rounds_ms"].values())
    assert 0.0 <= saved["oracle_agreement"] <= saved["oracle_agreement_within_1"] <= 1.0
    assert saved["simulation_speedup"] == pytest.approx(
        saved["highway_env_step_ms"] / saved["base_step_ms"]
    )
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
