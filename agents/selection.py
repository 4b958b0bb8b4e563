"""Keep the best policy of a training run, chosen on validation scenarios.

A DQN agent's last policy is not its best: its held-out crash rate swings from seed to
seed with the last few thousand updates. :class:`SelectBest` plays the deterministic policy
on fixed validation scenarios every ``every`` environment steps, keeps a copy of the policy
with the highest mean validation return, and :meth:`SelectBest.restore` puts it back after
training. The validation scenarios (seeds from ``VALIDATION_SEED_OFFSET``) are neither the
training ones nor the held-out ones of :func:`agents.eval_seeds`, so the choice never sees
the episodes the agent is scored on.

    >>> import highway_env  # noqa: F401
    >>> from stable_baselines3 import DQN
    >>> val_env = gym.make("highway-fast-v0")  # made before the run is seeded
    >>> env = gym.make("highway-fast-v0")
    >>> model = DQN("MlpPolicy", env, learning_starts=16, buffer_size=1000, seed=0)
    >>> select = SelectBest(val_env, every=32, n_episodes=1)  # the study's: 2000 and 20
    >>> _ = model.learn(64, callback=select)
    >>> select.history["timesteps"], select.best_timesteps in (32, 64)
    ([32, 64], True)
    >>> select.restore(model)  # the policy kept, in place of the last

The validation env is the caller's and plays nothing but validation episodes, so training
(its env, replay buffer and random streams) runs exactly as without the callback, provided
the validation env is made before the run is seeded (making an env may draw from the
global random streams), as ``benchmarks.compare_agents`` does.
"""

from __future__ import annotations

import copy
import time
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from agents.episodes import eval_seeds, evaluate

VALIDATION_SEED_OFFSET = 2_000_000  # neither training nor held-out (1_000_000 + k)


class SelectBest(BaseCallback):
    """Every ``every`` environment steps, score the policy on ``n_episodes`` validation
    scenarios and keep it if its mean return is the best so far (ties keep the earlier)."""

    def __init__(self, val_env: gym.Env, every: int, n_episodes: int) -> None:
        super().__init__()
        if every < 1 or n_episodes < 1:
            raise ValueError(f"every and n_episodes must be >= 1, got {every}, {n_episodes}")
        self.val_env = val_env
        self.every = every
        self.seeds = eval_seeds(n_episodes, offset=VALIDATION_SEED_OFFSET)
        self.history: dict[str, list] = {"timesteps": [], "val_return": [], "val_crash_rate": []}
        self.seconds = 0.0  # spent playing validation episodes
        self.best_timesteps: int | None = None
        self._best_return = -np.inf
        self._best_state: dict[str, Any] | None = None

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            self.score(self.model)
        return True

    def score(self, model: BaseAlgorithm) -> float:
        """Play the validation scenarios with ``model``; keep its policy if it is the best."""
        start = time.perf_counter()
        episodes = evaluate(model, self.val_env, self.seeds)
        mean_return = float(np.mean([e.episode_return for e in episodes]))
        self.history["timesteps"].append(int(model.num_timesteps))
        self.history["val_return"].append(mean_return)
        self.history["val_crash_rate"].append(float(np.mean([e.crashed for e in episodes])))
        if mean_return > self._best_return:
            self._best_return = mean_return
            self.best_timesteps = int(model.num_timesteps)
            self._best_state = copy.deepcopy(model.policy.state_dict())
        self.seconds += time.perf_counter() - start
        return mean_return

    def restore(self, model: BaseAlgorithm) -> None:
        """Load the best policy kept into ``model``; an error if none was scored."""
        if self._best_state is None:
            raise RuntimeError(
                f"no policy was scored: training ran fewer than every={self.every} steps"
            )
        model.policy.load_state_dict(self._best_state)

    def to_dict(self) -> dict[str, Any]:
        """What the selection saw: each checkpoint's validation figures and the one kept."""
        return {**self.history, "chosen_timesteps": self.best_timesteps, "seconds": self.seconds}


__all__ = ["VALIDATION_SEED_OFFSET", "SelectBest"]
