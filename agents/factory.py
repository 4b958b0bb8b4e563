"""Build stable-baselines3 agents from an :class:`AgentConfig`."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm

from agents.config import AgentConfig
from agents.extractor import DictFlattenExtractor


def make_agent(
    env: gym.Env,
    config: AgentConfig,
    seed: int,
    tensorboard_log: str | Path | None = None,
    device: str = "cpu",
) -> BaseAlgorithm:
    """A DQN or PPO agent for ``env`` with ``config``'s hyper-parameters and ``seed``.

    Dict observations go through :class:`DictFlattenExtractor` and then an MLP of
    ``config.net_arch``, so every variant gets the same network apart from its input width.
    """
    dict_obs = isinstance(env.observation_space, gym.spaces.Dict)
    policy = "MultiInputPolicy" if dict_obs else "MlpPolicy"
    policy_kwargs: dict = {"net_arch": list(config.net_arch)}
    if dict_obs:
        policy_kwargs["features_extractor_class"] = DictFlattenExtractor
    common = {
        "policy": policy,
        "env": env,
        "learning_rate": config.learning_rate,
        "gamma": config.gamma,
        "batch_size": config.batch_size,
        "policy_kwargs": policy_kwargs,
        "seed": seed,
        "device": device,
        "tensorboard_log": None if tensorboard_log is None else str(tensorboard_log),
        "verbose": 0,
    }
    if config.algo == "dqn":
        return DQN(
            buffer_size=config.buffer_size,
            learning_starts=config.learning_starts,
            train_freq=config.train_freq,
            gradient_steps=config.gradient_steps,
            target_update_interval=config.target_update_interval,
            exploration_fraction=config.exploration_fraction,
            exploration_final_eps=config.exploration_final_eps,
            **common,
        )
    return PPO(n_steps=config.n_steps, n_epochs=config.n_epochs, ent_coef=config.ent_coef, **common)


__all__ = ["make_agent"]
