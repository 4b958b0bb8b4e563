"""The variants of a comparison: what each agent sees besides the base kinematics.

- ``baseline``: the kinematics only.
- ``complexity``: the kinematics and the complexity the shipped classifier predicts.
- ``oracle``: the kinematics and the rubric's true level as a one-hot (the upper bound).
- ``noise``: the kinematics and a random feature of the same shape (the control for input
  size: a gain of ``complexity`` over ``baseline`` that ``noise`` also shows is not real).

Every variant's observation is a Dict with ``"kinematics"`` and, except ``baseline``,
``"complexity"`` (``Box(0, 1, (5,), float32)``), so one features extractor serves them all.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from envcomplex.data.labels import N_LEVELS
from envcomplex.wrappers import COMPLEXITY_SPACE

if TYPE_CHECKING:
    from envs.options import EnvOptions

VARIANTS = ("baseline", "complexity", "oracle", "noise")


class VariantObservation(gym.Wrapper):
    """Shape an environment's observation for one variant.

    The wrapped env's observation is either a Box (a plain highway-env env: only
    ``baseline`` and ``noise`` are possible) or a Dict with ``"kinematics"`` and
    ``"complexity"`` whose ``info`` carries ``"complexity_true"`` (ComplexityHighway-v0).

    Example:
        >>> import highway_env  # noqa: F401
        >>> env = VariantObservation(gym.make("highway-fast-v0"), "noise", seed=0)
        >>> obs, info = env.reset(seed=42)
        >>> obs["kinematics"].shape, obs["complexity"].shape
        ((5, 5), (5,))
    """

    def __init__(self, env: gym.Env, variant: str, seed: int = 0) -> None:
        super().__init__(env)
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        space = env.observation_space
        if isinstance(space, gym.spaces.Dict):
            if "kinematics" not in space.spaces:
                raise ValueError(f"a Dict observation needs a 'kinematics' key, got {space}")
            kinematics = space["kinematics"]
            self._has_complexity = "complexity" in space.spaces
        elif isinstance(space, gym.spaces.Box):
            kinematics, self._has_complexity = space, False
        else:
            raise TypeError(f"VariantObservation needs a Box or Dict observation, got {space}")
        provides_truth = isinstance(space, gym.spaces.Dict)  # ComplexityObservation's info
        if (variant == "complexity" and not self._has_complexity) or (
            variant == "oracle" and not provides_truth
        ):
            raise ValueError(
                f"variant {variant!r} needs an environment that predicts complexity "
                f"(ComplexityHighway-v0 and friends); {env.spec.id if env.spec else env} "
                "has no 'complexity' observation"
            )
        self.variant = variant
        self._rng = np.random.default_rng(seed)
        spaces: dict[str, gym.Space] = {"kinematics": kinematics}
        if variant != "baseline":
            spaces["complexity"] = COMPLEXITY_SPACE
        self.observation_space = gym.spaces.Dict(spaces)

    def _shape(self, obs: Any, info: dict[str, Any]) -> dict[str, np.ndarray]:
        kinematics = obs["kinematics"] if isinstance(obs, dict) else obs
        out = {
            "kinematics": np.asarray(kinematics, dtype=self.observation_space["kinematics"].dtype)
        }
        if self.variant == "complexity":
            out["complexity"] = np.asarray(obs["complexity"], dtype=np.float32)
        elif self.variant == "oracle":
            if "complexity_true" not in info:
                raise ValueError(
                    "variant 'oracle' needs info['complexity_true'] (the rubric's level) "
                    "from ComplexityObservation; this env's info has none"
                )
            level = int(info["complexity_true"])
            out["complexity"] = np.eye(N_LEVELS, dtype=np.float32)[level]
        elif self.variant == "noise":
            out["complexity"] = self._rng.dirichlet(np.ones(N_LEVELS)).astype(np.float32)
        return out

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return self._shape(obs, info), info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._shape(obs, info), reward, terminated, truncated, info


def make_variant_env(
    env_id: str, variant: str, seed: int = 0, options: EnvOptions | None = None
) -> gym.Env:
    """``gym.make(env_id, **options.to_kwargs())`` wrapped for ``variant``.

    ``envs`` is imported first so that the ``Complexity*`` ids are registered. On those,
    every variant but ``complexity`` runs without perception (``classifier=None``): the
    rubric's truth, which ``oracle`` needs, comes without it, and the others need neither.
    Other envs take no ``options``.
    """
    import highway_env  # noqa: F401  (registers highway-env's ids)

    import envs  # noqa: F401  (registers ours)
    from envs.options import EnvOptions

    if env_id not in envs.ENV_IDS:
        if options is not None:
            raise ValueError(f"env options apply to the Complexity* envs, not {env_id!r}")
        return VariantObservation(gym.make(env_id), variant, seed=seed)
    options = options or EnvOptions()
    if variant != "complexity":
        options = replace(options, classifier=None)  # only the complexity agent perceives
    env = gym.make(env_id, **options.to_kwargs())
    return VariantObservation(env, variant, seed=seed)


__all__ = ["COMPLEXITY_SPACE", "VARIANTS", "VariantObservation", "make_variant_env"]
