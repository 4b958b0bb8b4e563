"""The shipped classifier: what it is, where it came from, and that the env uses it."""

from __future__ import annotations

import json
import shlex

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from envcomplex import evaluate, train
from envcomplex.model import WEIGHTS_DIR, ComplexityConfig, ComplexityNet
from envcomplex.sim.rubric import DEFAULT_THRESHOLDS, FEATURE_NAMES
from envcomplex.train import TrainConfig, train_config_from_args

META = WEIGHTS_DIR / "complexity-sim.json"


def test_complexity_sim_says_what_it_is_and_how_it_was_made() -> None:
    meta = json.loads(META.read_text())
    assert "NOT trained on BDD100K" in meta["what"] and "rubric" in meta["what"]
    steps = ("envcomplex.sim.make_dataset", "envcomplex.prepare", "envcomplex.train")
    assert all(any(step in c for c in meta["commands"]) for step in steps)
    assert isinstance(meta["seed"], int)
    # the env's rubric cuts levels where the training labels were cut
    assert tuple(meta["rubric_thresholds"]) == pytest.approx(DEFAULT_THRESHOLDS, abs=1e-4)
    assert meta["rubric_features"] == list(FEATURE_NAMES)  # trained on this rubric's labels
    accuracy = meta["evaluation"]["summary"]["ComplexityNet"]["folds"]["accuracy"]["mean"]
    assert 0.0 < accuracy <= 1.0
    assert (WEIGHTS_DIR / "complexity-sim.safetensors").stat().st_size < 10 * 2**20
    assert ComplexityNet.from_pretrained("complexity-sim").config == ComplexityConfig.from_dict(
        meta["config"]
    )


@pytest.mark.parametrize("command", [evaluate, train], ids=["evaluate", "train"])
def test_complexity_sim_commands_give_the_shipped_configs(command) -> None:
    """The documented evaluate and train commands, parsed by the commands' own parsers, ask
    for the training config the weights were made with, and take the network config from
    the shipped file itself."""
    meta = json.loads(META.read_text())
    (line,) = [c for c in meta["commands"] if f"-m {command.__name__} " in c]
    args = command.build_parser().parse_args(shlex.split(line)[3:])
    assert train_config_from_args(args) == TrainConfig.from_dict(meta["train_config"])
    assert args.model_config == META.relative_to(WEIGHTS_DIR.parents[1])


def test_complexity_highway_uses_the_shipped_classifier_by_default(one_thread) -> None:
    env = gym.make("ComplexityHighway-v0")
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, _, terminated, truncated, info = env.step(1)
        if terminated or truncated:
            break
    probs = np.asarray(info["complexity"]["probs"])
    assert probs.sum() == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(obs["complexity"], probs, atol=1e-6)
