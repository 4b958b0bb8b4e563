"""The same highway-env simulation, faster: the same episodes bit for bit.

Two of highway-env's hot spots are done again in plain Python and numpy, each exact:

- the neighbour search behind every IDM and MOBIL decision
  (:mod:`envcomplex.sim.neighbours`, about a third of a ``ComplexityHighway-v0`` step),
- the kinematics observation without pandas (:mod:`envcomplex.sim.observation`, about 8 ms
  of a step).

:class:`FastSimulation` puts both on every reset's road and observation of one env, as
instance attributes, so plain highway-env envs elsewhere in the process are untouched. The
first observation of an episode, made inside ``reset``, is highway-env's own (the same
array). ``tests/test_sim_fast.py`` drives whole episodes with and without it and compares
every observation, reward and info value.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envcomplex.sim import neighbours, observation


class FastSimulation(gym.Wrapper):
    """A highway-env env whose roads search neighbours with
    :func:`~envcomplex.sim.neighbours.neighbour_vehicles` and whose kinematics observation
    skips pandas (:func:`~envcomplex.sim.observation.observe`); it drives exactly as the env
    without.

    Example:
        >>> import highway_env  # noqa: F401
        >>> env = FastSimulation(gym.make("highway-fast-v0"))
        >>> _ = env.reset(seed=0)
        >>> env.unwrapped.road.neighbour_vehicles.__func__ is neighbours.neighbour_vehicles
        True
        >>> env.unwrapped.observation_type.observe.__func__ is observation.observe
        True
    """

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        base = self.env.unwrapped
        neighbours.speed_up(base.road)
        observation.speed_up(base.observation_type)
        return obs, info


__all__ = ["FastSimulation"]
