"""Tests of benchmarks.dial_speed: the dial's hit rate and seconds per reset, per env and level."""

from __future__ import annotations

import json

from benchmarks import dial_speed


def test_hits_costs_and_unreachable_levels_are_written(tmp_path) -> None:
    out, png = tmp_path / "dial.json", tmp_path / "dial.png"
    argv = ["--envs", "ComplexityMerge-v0", "--levels", "0", "4", "--resets", "2",
            "--classifier", "none", "--json", str(out), "--plot", str(png)]  # fmt: skip
    dial_speed.main(argv)
    merge = json.loads(out.read_text())["envs"]["ComplexityMerge-v0"]
    assert merge["plain_reset_s"] > 0 and set(merge["levels"]) == {"0", "4"}
    zero, four = merge["levels"]["0"], merge["levels"]["4"]
    assert zero["reachable"] and 0 <= zero["hit_rate"] <= 1 and zero["tries"] >= 1
    assert zero["ratio"] == zero["reset_s"] / merge["plain_reset_s"] > 1  # the dial costs tries
    assert not four["reachable"] and "cannot be reached in merge-v1" in four["reason"]
    assert png.stat().st_size > 0
