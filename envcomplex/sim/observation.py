"""highway-env's kinematics observation without pandas: the same array, bit for bit.

``KinematicObservation.observe`` builds a pandas DataFrame from the vehicles' ``to_dict()``
rows every step, maps and clips its columns, pads it and reads it back: about 8 ms of a
``ComplexityHighway-v0`` step, for a 5 x 5 array. :func:`observe` asks the road for the same
vehicles with the same call, reads the same ``to_dict()`` values into a float64 array and
applies the same linear map (``highway_env.utils.lmap``, the same expression), clip, zero
padding, shuffle and float32 cast; pandas' column arithmetic is numpy's, so every element
rounds the same way. Only the DataFrame is gone (``tests/test_sim_observation.py`` compares
both at every step, for every option the class has).

A call the fast path does not cover is left to highway-env: a road not built yet, and the
first normalised call, which fills in the default feature ranges from the road.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np
from highway_env import utils
from highway_env.envs.common.observation import KinematicObservation


def observe(obs_type: KinematicObservation) -> np.ndarray:
    """``KinematicObservation.observe(obs_type)``, computed without pandas."""
    env = obs_type.env
    if not env.road or (obs_type.normalize and not obs_type.features_range):
        return KinematicObservation.observe(obs_type)
    ego = obs_type.observer_vehicle
    rows = [ego.to_dict()]
    close_vehicles = env.road.close_objects_to(
        ego,
        env.PERCEPTION_DISTANCE,
        count=obs_type.vehicles_count - 1,
        see_behind=obs_type.see_behind,
        sort=obs_type.order == "sorted",
        vehicles_only=not obs_type.include_obstacles,
    )
    if close_vehicles:
        origin = ego if not obs_type.absolute else None
        rows += [
            v.to_dict(origin, observe_intentions=obs_type.observe_intentions)
            for v in close_vehicles[-obs_type.vehicles_count + 1 :]
        ]
    features = list(obs_type.features)
    obs = np.array([[row[f] for f in features] for row in rows], dtype=np.float64)
    if obs_type.normalize:
        for feature, f_range in obs_type.features_range.items():
            if feature in features:
                j = features.index(feature)
                obs[:, j] = utils.lmap(obs[:, j], [f_range[0], f_range[1]], [-1, 1])
                if obs_type.clip:
                    obs[:, j] = np.clip(obs[:, j], -1, 1)
    if obs.shape[0] < obs_type.vehicles_count:
        missing = np.zeros((obs_type.vehicles_count - obs.shape[0], len(features)))
        obs = np.concatenate([obs, missing])
    if obs_type.order == "shuffled":
        env.np_random.shuffle(obs[1:])
    return obs.astype(obs_type.space().dtype)


def speed_up(obs_type: Any) -> None:
    """Make ``obs_type`` (this object only) observe with :func:`observe`, if it is a plain
    :class:`KinematicObservation` (a subclass may observe otherwise, and keeps its own)."""
    if type(obs_type) is KinematicObservation:
        obs_type.observe = types.MethodType(observe, obs_type)


__all__ = ["observe", "speed_up"]
