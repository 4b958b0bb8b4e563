"""A features extractor for the Dict observations of the complexity environments."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class DictFlattenExtractor(BaseFeaturesExtractor):
    """Flatten every Box of a Dict observation and concatenate them in key order.

    ``{"kinematics": (V, F), "complexity": (5,)}`` becomes one vector of ``V * F + 5``
    features; the policy's MLP (``net_arch``) sits on top, so variants that differ only in
    the complexity feature differ only in the first layer's input width.

    Example:
        >>> space = gym.spaces.Dict({
        ...     "kinematics": gym.spaces.Box(-1, 1, (5, 5)),
        ...     "complexity": gym.spaces.Box(0, 1, (5,)),
        ... })
        >>> DictFlattenExtractor(space).features_dim
        30
    """

    def __init__(self, observation_space: gym.spaces.Dict) -> None:
        if not isinstance(observation_space, gym.spaces.Dict):
            raise TypeError(
                f"DictFlattenExtractor needs a Dict observation space, got {observation_space}"
            )
        for key, space in observation_space.spaces.items():
            if not isinstance(space, gym.spaces.Box):
                raise TypeError(f"observation {key!r} must be a Box, got {space}")
        self.keys = sorted(observation_space.spaces)
        dim = sum(get_flattened_obs_dim(observation_space[k]) for k in self.keys)  # prod(shape)
        super().__init__(observation_space, features_dim=dim)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return torch.cat([observations[k].flatten(1).float() for k in self.keys], dim=1)


__all__ = ["DictFlattenExtractor"]
