"""Tests of envcomplex.study.risk (benchmarks.complexity_risk): the scene's scores, the risk
table, real runs that resume, refuse other settings and list a failed episode."""

from __future__ import annotations

import json
import math

import pytest

from envcomplex.study.risk import (
    CONDITIONS,
    SCORES,
    main,
    risk_table,
    scene_scores,
)
from envcomplex.study.roc import label_windows

pytestmark = pytest.mark.usefixtures("one_thread")


# -- the scene's baselines ----------------------------------------------------------------------


def test_scene_scores_take_the_closing_vehicles_ahead_in_the_lane() -> None:
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.kinematics import Vehicle

    road = Road(RoadNetwork.straight_road_network(3))
    ego = Vehicle(road, [0.0, 4.0], 0.0, 25.0)  # middle lane (y = 4 m)
    ahead = Vehicle(road, [30.0, 4.0], 0.0, 20.0)  # gap 30 - 5 = 25 m, closing 5 m/s
    farther = Vehicle(road, [60.0, 4.0], 0.0, 10.0)  # gap 55 m, closing 15 m/s: 1/TTC 0.27
    faster = Vehicle(road, [10.0, 3.5], 0.0, 30.0)  # ahead, in the lane, moving away
    beside = Vehicle(road, [8.0, 8.0], 0.0, 0.0)  # the next lane: not ahead in the lane
    behind = Vehicle(road, [-20.0, 4.0], 0.0, 40.0)
    got = scene_scores(ego, [ego, ahead, farther, faster, beside, behind])
    assert got["inverse_ttc"] == pytest.approx(15.0 / 55.0)
    assert got["neg_nearest_distance"] == pytest.approx(-math.hypot(8.0, 4.0))
    assert scene_scores(ego, [ego, ahead])["inverse_ttc"] == pytest.approx(5.0 / 25.0)
    assert scene_scores(ego, [ego, faster, behind])["inverse_ttc"] == 0.0


# -- a tiny real run ----------------------------------------------------------------------------


def test_a_tiny_run_adds_up_resumes_and_refuses_other_settings(tmp_path, capsys) -> None:
    out, figures_path, png = tmp_path / "episodes", tmp_path / "risk.json", tmp_path / "roc.png"
    argv = ["--episodes", "2", "--duration", "8", "--boot", "20", "--out", str(out)]
    result = main([*argv, "--json", str(figures_path), "--plot", str(png)])
    assert json.loads(figures_path.read_text())["policies"].keys() == {"idm"}
    idm = result["policies"]["idm"]
    episodes = [json.loads(p.read_text()) for p in sorted((out / "idm").glob("1*.json"))]
    assert len(episodes) == idm["episodes"] == 2
    assert sum(idm["episodes_by_condition"].values()) == 2
    for e in episodes:
        assert e["n_steps"] == 8 and all(len(v) == 8 for v in e["scores"].values())
        assert set(e["scores"]) == set(SCORES) and e["condition"] in CONDITIONS
    for h in ("2", "4"):
        expected = [label_windows(e["n_steps"], e["crash_step"], 4, int(h)) for e in episodes]
        n_pos = sum(int(y.sum()) for _, y in expected)
        n_windows = sum(len(y) for _, y in expected)
        cells = idm["auc"][h]
        for score in SCORES:
            overall = cells["overall"][score]
            assert (overall["n_pos"], overall["n_pos"] + overall["n_neg"]) == (n_pos, n_windows)
            by_condition = [cells[c][score] for c in CONDITIONS]
            assert sum(a["n_pos"] + a["n_neg"] for a in by_condition) == n_windows
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    before = {p: p.stat().st_mtime_ns for p in (out / "idm").glob("1*.json")}
    again = main(argv)  # every episode is on disk: nothing is driven
    assert again["policies"]["idm"]["driven_now_steps"] == 0
    assert {p: p.stat().st_mtime_ns for p in before} == before
    with pytest.raises(SystemExit) as exit_info:
        main([*argv[:-2], "--out", str(out), "--duration", "9"])
    assert exit_info.value.code == 2
    assert "error:" in capsys.readouterr().err
    fresh = main([*argv, "--duration", "9", "--fresh"])  # start over: driven again
    assert fresh["policies"]["idm"]["driven_now_steps"] == 2 * 9
    assert json.loads((out / "idm" / "job.json").read_text())["settings"]["duration_s"] == 9


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scenario", "calm"], "--scenario"),
        (["--horizons", "2.5"], "whole number"),
        (["--policy", "nowhere/model.zip"], "no such file"),
        (["--classifier", "no-such-weights"], "no-such-weights"),
    ],
)
def test_bad_input_is_one_error_line(tmp_path, capsys, args, message) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--episodes", "1", "--out", str(tmp_path), *args])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and message in err


def test_a_trained_agent_drives_its_own_variant(tmp_path) -> None:
    from agents import AgentConfig, make_agent, make_variant_env

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    spec = {"variant": "baseline", "seed": 0, "env": "ComplexityHighway-v0", "algo": "dqn"}
    env = make_variant_env(spec["env"], "baseline", 0)
    make_agent(env, AgentConfig.for_algo("dqn", buffer_size=100), seed=0).save(
        run_dir / "model.zip"
    )
    env.close()
    (run_dir / "result.json").write_text(json.dumps({"spec": spec}))
    argv = ["--episodes", "1", "--duration", "5", "--boot", "10", "--out", str(tmp_path / "ep")]
    result = main([*argv, "--policy", str(run_dir / "model.zip")])
    assert result["policies"].keys() == {"idm", "baseline-dqn"}
    (episode,) = [json.loads(p.read_text()) for p in (tmp_path / "ep" / "baseline-dqn").glob("1*")]
    assert 1 <= episode["n_steps"] <= 5 and set(episode["scores"]) == set(SCORES)
    (run_dir / "result.json").unlink()
    with pytest.raises(SystemExit):  # without result.json nothing names the algorithm
        main([*argv, "--policy", str(run_dir / "model.zip")])


def _flag_episode(seed: int, crash_step: int | None, condition: str) -> dict:
    flag = float(crash_step is not None)  # the same in every window of the episode
    scores = {name: [flag] * 20 for name in SCORES}
    return {
        "seed": seed,
        "condition": condition,
        "n_steps": crash_step or 20,
        "crash_step": crash_step,
        "scores": scores,
    }


def test_the_crashed_episodes_cell_keeps_only_their_windows() -> None:
    """A score that only tells crashing episodes apart scores high overall, 0.5 within them."""
    episode = _flag_episode
    episodes = [episode(k, 15 if k % 2 else None, CONDITIONS[k % 3]) for k in range(12)]
    table = risk_table(episodes, [2.0], first_step=4, n_boot=50)["2"]
    # overall: positives beat the 6 x 15 windows of episodes without a crash and tie with
    # the 6 x 9 negatives of the crashed ones
    assert table["overall"]["rubric_level"]["auc"] == pytest.approx((90 + 0.5 * 54) / 144)
    within = table["crashed_episodes"]["rubric_level"]
    assert within["auc"] == 0.5 and within["n_episodes"] == 6
    assert (within["n_pos"], within["n_neg"]) == (6 * 2, 6 * 9)  # steps 4..14, 13 and 14 positive


def test_the_plot_leaves_out_a_policy_that_never_crashed(tmp_path) -> None:
    import cv2

    from benchmarks.complexity_risk import plot_roc

    crashing = [_flag_episode(k, 15 if k % 2 else None, CONDITIONS[k % 3]) for k in range(12)]
    safe = [_flag_episode(k, None, CONDITIONS[k % 3]) for k in range(12)]
    one = cv2.imread(str(plot_roc({"agent": crashing}, [2.0, 4.0], 4, tmp_path / "a.png")))
    both = plot_roc({"idm": safe, "agent": crashing}, [2.0, 4.0], 4, tmp_path / "b.png")
    assert cv2.imread(str(both)).shape == one.shape  # two rows, not four
    only_safe = cv2.imread(str(plot_roc({"idm": safe}, [2.0], 4, tmp_path / "c.png")))
    assert only_safe.shape[0] > 0  # nothing crashed: the empty panels still say so


KILL_IN_SECOND_EPISODE = """
import os, signal, sys
import envcomplex.study.risk as risk
real, seen = risk.run_episode, []
def run_episode(env, policy, seed):
    seen.append(seed)
    if len(seen) == 2:
        os.kill(os.getpid(), signal.SIGKILL)  # the process dies inside the second episode
    return real(env, policy, seed)
risk.run_episode = run_episode
risk.cli(sys.argv[1:])
"""


def test_a_kill_mid_episode_resumes_and_a_failed_episode_is_listed(
    tmp_path, monkeypatch, capsys
) -> None:
    import os
    import subprocess
    import sys

    import envcomplex.study.risk as risk
    from envcomplex.jobs import read_skipped

    out = tmp_path / "episodes"
    argv = ["--episodes", "3", "--duration", "5", "--boot", "10", "--out", str(out)]
    killed = subprocess.run([sys.executable, "-c", KILL_IN_SECOND_EPISODE, *argv], env=os.environ)
    assert killed.returncode == -9
    assert len(list((out / "idm").glob("1*.json"))) == 1  # the first episode is kept
    real, driven = risk.run_episode, []

    def broken(env, policy, seed):
        driven.append(seed)
        if len(driven) == 1:
            raise RuntimeError("the simulator diverged")
        return real(env, policy, seed)

    monkeypatch.setattr(risk, "run_episode", broken)
    assert risk.cli(argv) == 1  # one episode failed; the figures are of the other two
    (row,) = read_skipped(out / "idm" / "skipped.csv")
    assert (row.item, row.outcome) == (str(driven[0]), "failed")
    assert row.detail == "RuntimeError: the simulator diverged"
    assert len(list((out / "idm").glob("1*.json"))) == 2
    monkeypatch.setattr(risk, "run_episode", real)
    assert risk.cli(argv) == 0  # the failed episode is driven again
    assert len(list((out / "idm").glob("1*.json"))) == 3
    assert read_skipped(out / "idm" / "skipped.csv") == []
    capsys.readouterr()
    with pytest.raises(SystemExit):
        risk.main([*argv[:-2], "--out", str(out), "--scenario", "aggressive"])
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: {out / 'idm'} was made with other settings: scenario ")
