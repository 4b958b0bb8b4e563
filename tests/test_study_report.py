"""Tests of envcomplex.study.report: the report of a comparison and what it compares."""

from __future__ import annotations

import json

import pytest

import envcomplex.study.compare as compare
from envcomplex.study.report import write_report
from envcomplex.study.summary import control_summary, selection_summary


def _episodes(crashed: list[bool], speed: float) -> list[dict]:
    return [
        {"scenario_seed": k, "crashed": c, "mean_speed": speed, "episode_return": 10.0 - 5 * c}
        for k, c in enumerate(crashed)
    ]


def test_the_informative_variants_are_set_against_the_noise_control(tmp_path) -> None:
    """complexity and oracle minus noise, paired, for the kept and the last policies."""
    crashes = {"baseline": [1, 1, 0, 0], "complexity": [0, 0, 0, 0], "noise": [1, 0, 1, 0]}
    results = {}
    for v, crashed in crashes.items():
        for seed in (0, 1):
            kept = _episodes([bool(c) for c in crashed], 20.0)
            results[f"{v}{seed}"] = {
                "spec": {"variant": v, "seed": seed},
                "episodes": [{**e, "variant": v, "seed": seed} for e in kept],
                "episodes_last": _episodes([True] * 4 if v == "noise" else [False] * 4, 25.0),
                "selection": {"chosen_timesteps": 100},
                "train_s": 1.0,
                "eval_s": 1.0,
                "ep_rew_mean_last100": 1.0,
                "ep_len_mean_last100": 1.0,
                "curve": {"timesteps": [10, 20], "returns": [1.0, 2.0], "lengths": [5, 5]},
            }
            results[f"{v}{seed}"]["spec"]["timesteps"] = 20
    variants = list(crashes)
    rows = [row for name in sorted(results) for row in results[name]["episodes"]]
    control = control_summary(rows, results, variants, selection_summary(results, variants))
    assert set(control) == {"kept", "last"} and set(control["kept"]) == {"complexity"}
    assert control["kept"]["complexity"]["crash_rate"]["mean"] == pytest.approx(-0.5)
    assert control["last"]["complexity"]["crash_rate"]["mean"] == pytest.approx(-1.0)
    assert control["kept"]["complexity"]["speed"]["mean"] == pytest.approx(0.0)
    args = compare.parse_args(["--variants", *variants, "--seeds", "2"]).resolved()
    summary = write_report(tmp_path, args, [], results, {}, "cmd", "abc")
    assert summary["differences_vs_noise"] == json.loads(json.dumps(control))
    report = (tmp_path / "report.md").read_text()
    assert "## Against the control (variant - noise)" in report
    assert "| complexity | kept | " in report and "| complexity | last | " in report
    # runs that kept their last policy: only the kept (the reported) policies are compared
    plain = {
        k: {f: x for f, x in r.items() if f not in ("selection", "episodes_last")}
        for k, r in results.items()
    }
    selection = selection_summary(plain, variants)
    assert set(control_summary(rows, plain, variants, selection)) == {"kept"}
    # without the control, or with nothing but it and the baseline: nothing to compare
    assert control_summary(rows, results, ["baseline", "complexity"], {}) == {}
    assert control_summary(rows, results, ["baseline", "noise"], {}) == {}
