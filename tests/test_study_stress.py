"""Tests of envcomplex.study.stress (``python -m benchmarks.stress``): policies level by level."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envcomplex.study import risk, stress


def episode(seed: int, levels: list[int], crash_step: int | None, speed=20.0, ret=10.0, hit=None):
    e = {
        "seed": seed,
        "n_steps": len(levels),
        "crash_step": crash_step,
        "mean_speed": speed,
        "return": ret,
        "condition": "day",
        "scores": {"rubric_level": levels},
    }
    if hit is not None:
        e["dial"] = {"hit": hit}
    return e


def test_window_table_counts_windows_by_level_until_the_crash() -> None:
    # first full window at step 4, horizon 4: windows end at steps 4..(crash - 1)
    crashed = episode(0, [0, 0, 1, 3, 3, 4, 4, 4, 4, 4], crash_step=8)  # windows 4..7
    calm = episode(1, [1] * 12, crash_step=None)  # windows 4..8 (later futures unseen)
    windows, crashes = stress.window_counts([crashed, calm], first_step=4, horizon_steps=4)
    assert windows.tolist() == [[0, 0, 0, 2, 2], [0, 5, 0, 0, 0]]
    assert crashes.tolist() == [[0, 0, 0, 2, 2], [0, 0, 0, 0, 0]]
    table = stress.window_table([crashed, calm], 4, 4, n_boot=200)
    assert table["3"]["mean"] == 1.0 and table["3"]["windows"] == 2
    assert table["1"]["mean"] == 0.0 and table["1"]["episodes"] == 1
    assert np.isnan(table["0"]["mean"]) and table["0"]["windows"] == 0
    groups = {"3-4": (3, 4), "0-2": (0, 1, 2)}  # levels pooled: the windows of either
    pooled = stress.window_table([crashed, calm], 4, 4, n_boot=200, groups=groups)
    assert list(pooled) == ["3-4", "0-2"]
    assert (pooled["3-4"]["windows"], pooled["3-4"]["crashes"], pooled["3-4"]["mean"]) == (
        4,
        4,
        1.0,
    )
    assert (pooled["0-2"]["windows"], pooled["0-2"]["crashes"], pooled["0-2"]["mean"]) == (
        5,
        0,
        0.0,
    )
    d = stress.paired_window_difference([crashed], [crashed], 4, 4, n_boot=50, groups=groups)
    assert d["3-4"] == {"mean": 0.0, "ci_low": 0.0, "ci_high": 0.0}


def test_episode_table_and_paired_differences() -> None:
    a = [episode(s, [2] * 5, 3 if s < 2 else None, speed=20, hit=True) for s in range(4)]
    b = [episode(s, [2] * 5, None, speed=22, hit=s != 0) for s in range(4)]
    t = stress.episode_table(a, n_boot=500)
    assert t["crashed"]["mean"] == 0.5 and t["dial_hit_rate"] == 1.0 and t["episodes"] == 4
    assert 0 <= t["crashed"]["ci_low"] <= 0.5 <= t["crashed"]["ci_high"] <= 1
    assert stress.episode_table(b, n_boot=100)["dial_hit_rate"] == 0.75
    d = stress.paired_episode_difference(a, b, n_boot=500)
    assert d["pairs"] == 4 and d["crashed"]["mean"] == -0.5
    assert d["mean_speed"] == {"mean": 2.0, "ci_low": 2.0, "ci_high": 2.0}
    w = stress.paired_window_difference(a, b, 1, 1, n_boot=200)
    assert w["2"]["mean"] < 0  # b's windows at level 2 are followed by fewer crashes


def test_idm_and_random_level_by_level_resumed_and_refused(tmp_path, capsys) -> None:
    out, figures = tmp_path / "stress", tmp_path / "stress.json"
    argv = [
        "--policy",
        "idm",
        "--policy",
        "random",
        "--env",
        "ComplexityHighway-v0",
        "--episodes",
        "2",
        "--duration",
        "3",
        "--boot",
        "200",
        "--workers",
        "1",
        "--out",
        str(out),
        "--json",
        str(figures),
        "--plot",
        str(tmp_path / "s.png"),
    ]
    assert stress.main(argv) == 0
    f = json.loads(figures.read_text())
    assert set(f["policies"]) == {"idm", "random"} and f["differences"]["random"]["to"] == "idm"
    for name, p in f["policies"].items():
        for level, cell in p["episode"].items():
            if level in f["unreachable"]:
                assert cell is None
                continue
            assert cell["episodes"] == 2 and 0 <= cell["dial_hit_rate"] <= 1
            for k in (0, 1):  # the episodes really started where the dial put them
                e = json.loads(
                    (out / name / f"level-{level}" / f"{1_000_000 + k}.json").read_text()
                )
                assert e["dial"]["target"] == int(level)
    assert (tmp_path / "s.png").stat().st_size > 0
    # same seeds and so the same starting scenes for both policies
    a = json.loads((out / "idm" / "level-3" / "1000000.json").read_text())["dial"]
    b = json.loads((out / "random" / "level-3" / "1000000.json").read_text())["dial"]
    assert a == b
    capsys.readouterr()
    assert stress.main(argv) == 0  # a rerun drives nothing
    again = json.loads(figures.read_text())
    assert again["driven_now_s"] == 0 < f["driven_now_s"]
    for name, p in f["policies"].items():  # what each cell cost, kept with its episodes
        assert again["policies"][name]["seconds"] == p["seconds"]
        assert all(s > 0 for s in p["seconds"].values())
    for name in f["policies"]:
        assert again["policies"][name]["episode"] == f["policies"][name]["episode"]
    assert again["differences"] == f["differences"]
    changed = [a if a != "3" else "4" for a in argv]
    assert stress.main(changed) == 2
    err = capsys.readouterr().err
    assert "duration_s 3 (now 4)" in err and "--fresh" in err


def test_a_failed_episode_is_listed_and_the_command_exits_1(tmp_path, monkeypatch) -> None:
    real = risk.run_episode

    def broken(env, policy, seed):
        if seed == 1_000_001:
            raise RuntimeError("the simulator broke")
        return real(env, policy, seed)

    monkeypatch.setattr(risk, "run_episode", broken)
    out = tmp_path / "stress"
    argv = [
        "--policy",
        "idm",
        "--env",
        "ComplexityMerge-v0",
        "--episodes",
        "2",
        "--duration",
        "2",
        "--boot",
        "100",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    assert stress.main(argv) == 1
    skipped = (out / "idm" / "plain" / "skipped.csv").read_text()
    assert "1000001" in skipped and "the simulator broke" in skipped
    monkeypatch.setattr(risk, "run_episode", real)
    assert stress.main(argv) == 0  # the failed one is driven again


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--policy", "nowhere.zip"], "--policy nowhere.zip: no such file"),
        (["--policy", "idm", "--env", "Highway-v9"], "--env must be one of"),
        (["--policy", "idm", "--episodes", "0"], "--episodes"),
    ],
)
def test_bad_input_is_one_error_line(argv, message, tmp_path, capsys) -> None:
    try:
        code = stress.main([*argv, "--out", str(tmp_path)])
    except SystemExit as e:  # argparse's own checks exit from inside the parser
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("error:") and "Traceback" not in err


def test_a_cell_that_breaks_whole_is_listed_and_the_others_go_on(tmp_path, monkeypatch, capsys):
    real = stress.drive_cell

    def broken(cell):
        if cell.cell == "level-0":
            raise RuntimeError("the env would not build")
        return real(cell)

    monkeypatch.setattr(stress, "drive_cell", broken)
    out, figures = tmp_path / "stress", tmp_path / "f.json"
    argv = ["--policy", "idm", "--env", "ComplexityMerge-v0", "--episodes", "1", "--duration",
            "2", "--boot", "100", "--workers", "1", "--out", str(out), "--json", str(figures)]  # fmt: skip
    assert stress.main(argv) == 1
    assert "idm level-0 failed: RuntimeError: the env would not build" in capsys.readouterr().err
    f = json.loads(figures.read_text())["policies"]["idm"]
    assert f["episode"]["0"] is None and f["plain"]["episodes"] == 1
    assert f["seconds"]["level-0"] is None  # the broken cell drove nothing
    assert all(f["seconds"][c] > 0 for c in ("plain", "level-1", "level-2"))
