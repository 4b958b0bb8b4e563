"""Tests of envcomplex.sim.dial: episodes that start in traffic of an asked level."""

from __future__ import annotations

import json
from dataclasses import replace

import gymnasium as gym
import highway_env  # noqa: F401
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs  # noqa: F401
from envcomplex.sim.dial import (
    CALIBRATION_PATH,
    Calibration,
    ComplexityDial,
    Part,
    calibrate,
    check_levels,
    load_calibrations,
    main,
    parts_of,
    warm_up,
)
from envcomplex.sim.dynamics import DynamicsRecorder
from envcomplex.sim.hooks import SimulationStepHook
from envcomplex.sim.rubric import DEFAULT_THRESHOLDS, score_to_level
from envcomplex.sim.scenario import ScenarioRandomization, ScenarioRanges
from envs.options import EnvOptionError, EnvOptions


def dial(levels=(3,), ranges=None, **kwargs) -> ComplexityDial:
    return ComplexityDial(
        ScenarioRandomization(gym.make("highway-fast-v0"), ranges), levels, **kwargs
    )


def test_episodes_start_at_the_asked_level_and_a_seed_repeats_them() -> None:
    env = dial((3, 4))
    seen = set()
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        d = info["dial"]
        assert d["target"] in (3, 4) and d["hit"] and d["level"] == d["target"]
        assert score_to_level(d["score"]) == d["level"] and 1 <= d["tries"] <= env.max_tries
        assert obs in env.observation_space
        again, info_again = env.reset(seed=seed)
        np.testing.assert_array_equal(obs, again)
        assert info_again["dial"] == d and info_again["scenario"] == info["scenario"]
        seen.add(d["target"])
    assert seen == {3, 4}  # each episode draws its level among the asked


def test_the_warm_up_is_the_rubrics_window_and_no_part_of_the_episode() -> None:
    env = ScenarioRandomization(gym.make("highway-fast-v0"))
    env.reset(seed=5)
    base = env.unwrapped
    ego, before = base.vehicle, base.vehicle.position.copy()
    hook = SimulationStepHook(env, lambda e, dt: None)
    result = warm_up(env)
    assert hook.steps == 0 and base.time == 0 and base.steps == 0  # no hook, no clock
    assert base.vehicle is ego and ego in base.road.vehicles and not ego.crashed
    assert ego.position[0] - before[0] > 40  # 4 s of driving at highway speeds
    assert ego.speed in ego.target_speeds or ego.target_speed in ego.target_speeds
    assert result.level == score_to_level(result.score) and not result.crashed
    hook.remove()
    # the same seed and warm-up give the same window; the episode then steps as usual
    env.reset(seed=5)
    assert warm_up(env) == result
    _, _, terminated, truncated, _ = env.step(1)
    assert base.time == 1 and not truncated


def test_the_hooks_start_from_the_warmed_up_scene() -> None:
    env = dial((2,))
    seen = []
    hook = SimulationStepHook(
        env, lambda e, dt: None, lambda e: seen.append(e.vehicle.position.copy())
    )
    recorder = DynamicsRecorder(env)
    env.reset(seed=1)
    ego = env.unwrapped.vehicle
    np.testing.assert_array_equal(seen[-1], ego.position)  # on_reset ran after the warm-up
    assert hook.steps == 0 and len(recorder) == 0
    v0 = ego.speed
    assert ego.target_speed <= v0 or ego.target_speed == min(ego.target_speeds)
    env.step(1)
    assert hook.steps == 5 and len(recorder) == 5
    _, v, _, _ = recorder.samples[0]
    assert abs(v - v0) < 6  # one 0.2 s step on from the warmed-up speed
    hook.remove()
    recorder.close()


def test_env_checkers_pass_and_gym_make_takes_the_option() -> None:
    env = gym.make("ComplexityHighway-v0", levels=[2, 0], classifier=None)  # cheap levels
    assert env.spec.kwargs["levels"] == [2, 0]
    assert env.get_wrapper_attr("levels") == (0, 2)
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(gym.make("ComplexityHighway-v0", levels=[0], classifier=None))
    plain = gym.make("ComplexityHighway-v0", classifier=None)
    assert not plain.has_wrapper_attr("levels")


def test_a_level_the_calibration_never_saw_is_refused_with_the_levels_it_saw() -> None:
    calibrations = load_calibrations()
    merge = calibrations["merge-v1"]
    never = [k for k in range(5) if merge.levels[k] == 0]
    assert never, "the shipped calibration reaches every level on merge-v1: pick another case"
    with pytest.raises(ValueError, match=rf"level {never[-1]} cannot be reached in merge-v1") as e:
        gym.make("ComplexityMerge-v0", levels=[never[-1]], classifier=None)
    assert "reachable: 0" in str(e.value)
    seen = Calibration(
        "highway-fast-v0",
        (Part((0.7, 2.0), 2, (5, 5, 0, 0, 0), 0),),
        ScenarioRanges(lanes_count=(2,)),
        DEFAULT_THRESHOLDS,
    )
    env = ScenarioRandomization(gym.make("highway-fast-v0"), ScenarioRanges(lanes_count=(2,)))
    with pytest.raises(ValueError, match="reachable: 0, 1"):
        ComplexityDial(env, (2,), calibration=seen)


@pytest.mark.parametrize("levels", [(5,), (), (1, 1), ("a",), (True,), (-1, 2), 3, (1.5,)])
def test_bad_levels_are_named(levels) -> None:
    with pytest.raises(ValueError, match="levels must be distinct levels in 0..4"):
        check_levels(levels)
    with pytest.raises(EnvOptionError) as e:
        EnvOptions(levels=levels)
    assert e.value.option == "levels"


def test_a_miss_keeps_the_nearest_try_and_says_so() -> None:
    sparse = ScenarioRanges(vehicles_density=(0.7, 0.75), vehicles_count=(5, 5), lanes_count=(4,))
    env = dial((4,), ranges=sparse, max_tries=3)
    assert env.calibration is None  # not the calibrated ranges: plain rejection
    _, info = env.reset(seed=0)
    d = info["dial"]
    assert not d["hit"] and d["level"] < 4 and d["tries"] == 3
    assert env.unwrapped.time == 0 and not env.unwrapped.vehicle.crashed
    _, again = env.reset(seed=0)
    assert again["dial"] == d
    with pytest.raises(ValueError, match="max_tries"):
        dial((4,), max_tries=0)
    with pytest.raises(TypeError, match="ScenarioRandomization"):
        ComplexityDial(gym.make("highway-fast-v0"), (1,))


def test_parts_favour_where_the_level_happens() -> None:
    ranges = ScenarioRanges()
    parts = parts_of(ranges, highway=True)
    assert len(parts) == (4 + 2) * len(ranges.lanes_count)  # quarters of 0.7..2.0, 2..2.5, 2.5..3
    assert parts[0].density == (0.7, pytest.approx(1.025)) and parts[-1].density == (2.5, 3.0)
    assert parts_of(ranges, highway=False)[0].ranges(ranges) == ranges
    sparse = Part((0.7, 1.0), 2, (9, 1, 0, 0, 0), 0)
    dense = Part((2.0, 3.0), 2, (0, 1, 3, 3, 3), 2)
    c = Calibration("highway-fast-v0", (sparse, dense), ranges, DEFAULT_THRESHOLDS)
    assert c.weights(4).sum() == pytest.approx(1) and c.weights(4)[1] > 0.9
    assert c.weights(0)[0] > 0.9
    assert c.hit_rate(4) == pytest.approx(c.weights(4)[1] * 3 / 12 + c.weights(4)[0] * 0)
    assert c.applies_to(replace(ranges, condition_probs=(1, 0, 0)), DEFAULT_THRESHOLDS)
    assert not c.applies_to(replace(ranges, lanes_count=(2,)), DEFAULT_THRESHOLDS)
    assert not c.applies_to(ranges, [t * 0.8 for t in DEFAULT_THRESHOLDS])
    assert Calibration.from_dict(json.loads(json.dumps(c.to_dict()))) == c


def test_the_shipped_calibration_is_what_its_command_makes(tmp_path) -> None:
    data = json.loads(CALIBRATION_PATH.read_text())
    assert data["command"].startswith("python -m envcomplex.sim.dial")
    for c in load_calibrations().values():
        tries = sum(sum(p.levels) + p.crashed for p in c.parts)
        assert tries >= data["tries"] and c.applies_to(ScenarioRanges(), DEFAULT_THRESHOLDS)
    # the command on a small budget; a bad env id is one error line and exit 2
    out = tmp_path / "dial.json"
    assert main(["--envs", "merge-v1", "--tries", "2", "--out", str(out)]) == 0
    small = load_calibrations(out)["merge-v1"]
    assert sum(small.parts[0].levels) + small.parts[0].crashed == 2
    assert main(["--envs", "Nowhere-v0", "--out", str(out)]) == 2


def test_calibrate_counts_each_try_once() -> None:
    c = calibrate("roundabout-v1", tries=3, seed=1)
    assert len(c.parts) == 1 and sum(c.parts[0].levels) + c.parts[0].crashed == 3
    assert c == calibrate("roundabout-v1", tries=3, seed=1)
