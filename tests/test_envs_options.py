"""Tests of envs.options: one typed record of a Complexity* env's options."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.options import REWARDS, SPEEDS, EnvOptionError, EnvOptions


@pytest.mark.parametrize(
    ("field", "bad", "message"),
    [
        ("vehicles_observed", 0, "vehicles_observed must be an int >= 1, got 0"),
        ("vehicles_observed", True, "vehicles_observed must be an int >= 1, got True"),
        ("vehicles_observed", "2", "vehicles_observed must be an int >= 1, got '2'"),
        ("reward", "gentle", "reward must be one of"),
        ("speeds", "fast", "speeds must be one of"),
        ("feature", "logits", "feature must be one of"),
        ("conditions", (0.5, 0.5), "conditions must be 3 probabilities"),
        ("conditions", (0.5, 0.5, 0.5), "conditions must be 3 probabilities"),
        ("conditions", "day", "conditions must be 3 probabilities"),
    ],
)
def test_a_bad_option_is_refused_naming_it(field, bad, message) -> None:
    with pytest.raises(EnvOptionError, match=message) as caught:
        EnvOptions(**{field: bad})
    assert caught.value.option == field and isinstance(caught.value, ValueError)


def test_an_unknown_key_is_refused_naming_it() -> None:
    with pytest.raises(TypeError, match="unknown env option.*vehicle_count"):
        EnvOptions.from_kwargs({"vehicle_count": 2})


# the study's four settings: their run-name suffixes and labels, as in docs/study
STUDY = [
    ({"speeds": "full-range"}, "__speeds-full-range", "vehicles observed 5"),
    (
        {"vehicles_observed": 2, "speeds": "full-range"},
        "__observed2__speeds-full-range",
        "vehicles observed 2",
    ),
    (
        {"reward": "speed-from-zero", "speeds": "full-range"},
        "__reward-speed-from-zero__speeds-full-range",
        "vehicles observed 5, reward speed-from-zero",
    ),
    (
        {"vehicles_observed": 2, "reward": "speed-from-zero", "speeds": "full-range"},
        "__observed2__reward-speed-from-zero__speeds-full-range",
        "vehicles observed 2, reward speed-from-zero",
    ),
]


@pytest.mark.parametrize(("given", "suffix", "label"), STUDY)
def test_the_study_settings_keep_their_names_and_labels(given, suffix, label) -> None:
    options = EnvOptions(**given)
    assert options.run_name() == suffix and options.label() == label
    # a run's env_kwargs as the runs before EnvOptions had them: the perception, then these
    assert options.to_kwargs() == {"detector": "oracle", "classifier": "sim", **given}
    assert EnvOptions.from_kwargs(json.loads(json.dumps(options.to_kwargs()))) == options


def test_the_env_own_options_name_nothing_and_describe_everything() -> None:
    options = EnvOptions()
    assert options.run_name() == "" and options.to_kwargs() == {
        "detector": "oracle",
        "classifier": "sim",
    }
    assert (
        options.description() == "vehicles observed the env's (5), reward highway, speeds highway"
    )
    other = EnvOptions(vehicles_observed=2, feature="level", conditions=(0, 1, 0))
    assert other.run_name() == "__observed2__feature-level__conditions-0-1-0"
    assert other.label() == "vehicles observed 2, feature level, conditions 0-1-0"
    assert other.description().endswith("speeds highway, feature level, conditions 0-1-0")


def test_from_settings_takes_the_options_of_a_summary() -> None:
    settings = {"vehicles_observed": 2, "reward": "speed-from-zero", "seeds": 5, "out": "x"}
    assert EnvOptions.from_settings(settings) == EnvOptions(
        vehicles_observed=2, reward="speed-from-zero"
    )


def test_the_options_reach_the_env_through_gym_make() -> None:
    options = EnvOptions(
        classifier=None, vehicles_observed=2, reward="crash-averse", conditions=(0.0, 0.0, 1.0)
    )
    env = gym.make("ComplexityHighway-v0", **options.to_kwargs())
    env.reset(seed=1)
    assert env.observation_space["kinematics"].shape == (2, 5)
    assert env.unwrapped.config["collision_reward"] == REWARDS["crash-averse"]["collision_reward"]
    assert env.get_wrapper_attr("condition") == "rain"  # the only condition left
    assert env.spec.kwargs["conditions"] == [0.0, 0.0, 1.0]  # plain kwargs, JSON-able
    env.close()
    speeds = gym.make(
        "ComplexityHighway-v0", **EnvOptions(classifier=None, speeds="full-range").to_kwargs()
    )
    speeds.reset(seed=1)
    assert tuple(speeds.unwrapped.vehicle.target_speeds) == SPEEDS["full-range"]
    speeds.close()


def test_make_refuses_an_unknown_argument_naming_it() -> None:
    with pytest.raises(TypeError, match="vehicle_count"):
        gym.make("ComplexityHighway-v0", classifier=None, vehicle_count=3)
