"""The shipped classifier: what it is, where it came from, and that the env uses it."""

from __future__ import annotations

import argparse
import json
import shlex
from dataclasses import fields

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from envcomplex.model import WEIGHTS_DIR, ComplexityConfig, ComplexityNet
from envcomplex.sim.rubric import DEFAULT_THRESHOLDS, FEATURE_NAMES
from envcomplex.train import TrainConfig, add_train_arguments, model_overrides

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


@pytest.mark.parametrize("step", ["envcomplex.evaluate", "envcomplex.train"])
def test_complexity_sim_commands_give_the_shipped_configs(step: str) -> None:
    """The documented evaluate and train commands, parsed as the commands parse them, ask
    for the very training config and network config that the weights were made with."""
    meta = json.loads(META.read_text())
    (command,) = [c for c in meta["commands"] if f"-m {step} " in c]
    argv = shlex.split(command)[3:]
    parser = argparse.ArgumentParser(exit_on_error=False)
    for flag in ("--data", "--out", "--folds", "--workers"):
        parser.add_argument(flag)
    add_train_arguments(parser)
    args, unknown = parser.parse_known_args(argv)
    assert unknown == []
    tc = TrainConfig.from_dict({f.name: getattr(args, f.name) for f in fields(TrainConfig)})
    assert tc == TrainConfig.from_dict(meta["train_config"])
    config = ComplexityConfig.from_dict(meta["config"])
    overrides = model_overrides(args.model_config)
    assert {k: getattr(config, k) for k in overrides} == overrides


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
