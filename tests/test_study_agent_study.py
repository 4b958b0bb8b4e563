"""Tests of envcomplex.study.agent_study (benchmarks.agent_study): the settings gathered into one figure and JSON."""

from __future__ import annotations

import json

import pytest

import envcomplex.study.agent_study as study
import envcomplex.study.compare as compare
from tests.test_study_compare import TINY


@pytest.fixture(scope="module")
def two_settings(tmp_path_factory):
    """A real compare_agents folder that kept its best policies, and a copy of it standing for
    a second setting that kept its last."""
    root = tmp_path_factory.mktemp("study")
    first = root / "observed-5"
    selection = ["--agent", "select_every=20", "select_episodes=1"]
    compare.main([*TINY, "--variants", "baseline", "noise", *selection, "--out", str(first)])
    second = root / "observed-2"
    second.mkdir()
    summary = json.loads((first / "summary.json").read_text())
    summary["settings"]["vehicles_observed"] = 2
    summary["runs_planned"] = 3  # one run not trained yet
    (second / "summary.json").write_text(json.dumps({**summary, "selection": {}}))
    return first, second, summary


def test_settings_are_gathered_with_their_differences_and_compute(two_settings, tmp_path):
    first, second, summary = two_settings
    out = study.main(
        [
            str(first),
            str(second),
            "--png",
            str(tmp_path / "s.png"),
            "--json",
            str(tmp_path / "s.json"),
        ]
    )
    assert [s["setting"] for s in out["settings"]] == ["vehicles observed 5", "vehicles observed 2"]
    assert (out["runs_planned"], out["runs_finished"]) == (5, 4)
    assert out["command"].startswith("python -m benchmarks.agent_study ") and out["git_commit"]
    one = out["settings"][0]
    assert set(one["variants"]) == {"baseline", "noise"}
    assert (
        one["differences_vs_baseline"]["noise"]["crash_rate"]
        == (summary["differences_vs_baseline"]["noise"]["crash_rate"])
    )
    detectable = summary["differences_vs_baseline"]["noise"]["crash_rate"]["detectable_80"]
    assert one["detectable_crash_rate_80"] == [detectable, detectable]
    last = summary["selection"]["noise"]["last"]
    assert one["selection"]["noise"]["last"] == {m: last[m] for m in study.METRICS}
    assert set(one["selection"]["baseline"]) == {"last", "kept_minus_last"}
    assert out["settings"][1]["selection"] == {}
    assert out["cpu_hours"] == pytest.approx(2 * summary["run_seconds_total"] / 3600)
    assert out["wall_hours_2_cores"] == pytest.approx(out["cpu_hours"] / 2)
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "s.json").read_text()) == out


def test_the_markdown_holds_the_table_and_the_power_of_the_seeds(two_settings, tmp_path):
    first, second, summary = two_settings
    out = study.main([str(first), str(second), "--md", str(tmp_path / "s.md")])
    text = (tmp_path / "s.md").read_text()
    rows = study.table_rows(out)
    assert text.startswith("\n".join([*study.TABLE_HEADER, *rows]))
    assert study.power_sentence(out) in text and "Runs finished: 4 of 5" in text
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
    assert [c[:3] for c in cells] == [
        ["vehicles observed 5", "baseline", "1"],
        ["vehicles observed 5", "noise", "1"],
        ["vehicles observed 2", "baseline", "1"],
        ["vehicles observed 2", "noise", "1"],
    ]
    assert all(len(c) == len(study.TABLE_HEADER[1].split("|")) - 2 for c in cells)
    # the kept policy's crash rate, and its runs' last policies' beside it where they kept one
    last = summary["selection"]["noise"]["last"]["crash_rate"]
    assert cells[1][4] == f"{last['mean']:.2f} [{last['ci_low']:.2f}, {last['ci_high']:.2f}]"
    assert cells[3][4] == ""
    # differences only for the variants against baseline
    assert cells[0][6] == "" and cells[1][6].endswith(
        f"p {summary['differences_vs_baseline']['noise']['crash_rate']['p_sign_flip']:.2f}"
    )


def test_a_setting_with_the_noise_control_gets_its_differences_against_it(two_settings, tmp_path):
    first, _, summary = two_settings
    d = summary["differences_vs_baseline"]["noise"]  # a real paired difference, as a stand-in
    third = tmp_path / "observed-2"
    third.mkdir()
    control = {"kept": {"complexity": d, "oracle": d}, "last": {"complexity": d}}
    (third / "summary.json").write_text(json.dumps({**summary, "differences_vs_noise": control}))
    out = study.gather([first, third])
    assert out["settings"][0]["differences_vs_noise"] == {}
    got = out["settings"][1]["differences_vs_noise"]
    assert got["kept"]["oracle"] == {m: d[m] for m in study.METRICS} and set(got["last"]) == {
        "complexity"
    }
    rows = study.control_rows(out)
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
    assert [c[:2] for c in cells] == [
        ["vehicles observed 2", "complexity"],
        ["vehicles observed 2", "oracle"],
    ]
    c = d["crash_rate"]
    assert (
        cells[0][2]
        == f"{c['mean']:+.2f} [{c['ci_low']:.2f}, {c['ci_high']:.2f}], p {c['p_sign_flip']:.2f}"
    )
    assert cells[0][3] == cells[0][2] and cells[1][3] == ""  # oracle: no last policies
    assert "\n".join([*study.CONTROL_HEADER, *rows]) in study.markdown(out)
    assert study.control_rows(study.gather([first])) == []


def test_a_setting_is_named_by_its_vehicles_observed_and_a_reward_other_than_highways():
    settings = {"vehicles_observed": None, "reward": "highway"}
    assert study.setting_label({"settings": settings}) == "vehicles observed 5"
    settings = {"vehicles_observed": 2, "reward": "speed-from-zero"}
    label = study.setting_label({"settings": settings})
    assert label == "vehicles observed 2, reward speed-from-zero"


def test_a_study_of_baselines_only_has_no_power_sentence(two_settings):
    first, _, _ = two_settings
    gathered = study.gather([first])
    gathered["settings"][0]["detectable_crash_rate_80"] = None  # no variant against baseline
    assert study.power_sentence(gathered) == ""
    assert "Power:" not in study.markdown(gathered)


def test_a_folder_without_a_summary_is_one_error_line(two_settings, tmp_path, capsys):
    first, _, _ = two_settings
    assert study.cli([str(first), str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "nothing/summary.json: no such file" in err
    assert len(err.strip().splitlines()) == 1


def test_a_summary_of_something_else_is_named(tmp_path, capsys):
    (tmp_path / "summary.json").write_text(json.dumps({"variants": {}}))
    assert study.cli([str(tmp_path)]) == 2
    assert "summary.json: not a compare_agents summary (KeyError" in capsys.readouterr().err
