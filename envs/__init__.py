"""Gymnasium ids of envcomplex: highway-env with the predicted complexity attached.

Importing this package registers them::

    import envs, gymnasium as gym
    env = gym.make("ComplexityHighway-v0", detector="oracle")

or, without the import, ``gym.make("envs:ComplexityHighway-v0")``.

- ``ComplexityHighway-v0``: ``highway-fast-v0`` (5 Hz simulation, 1 Hz policy) with
  per-episode traffic density, vehicle count, lane count, share of aggressive drivers and
  camera condition drawn from the reset seed.
- ``ComplexityMerge-v0``: ``merge-v1`` (a fixed road: aggressive share and condition vary).
- ``ComplexityRoundabout-v0``: ``roundabout-v1`` (likewise).
"""

from gymnasium.envs.registration import register

ENV_IDS = {
    "ComplexityHighway-v0": "highway-fast-v0",
    "ComplexityMerge-v0": "merge-v1",
    "ComplexityRoundabout-v0": "roundabout-v1",
}

for _id, _base in ENV_IDS.items():
    register(id=_id, entry_point="envs.factory:make_complexity_env", kwargs={"base_id": _base})

__all__ = ["ENV_IDS"]
