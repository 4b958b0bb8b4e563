"""Per-episode scenario randomisation for highway-env: traffic, lanes, drivers, conditions.

A :class:`Scenario` is drawn from :class:`ScenarioRanges` at every ``reset``, from the reset
seed, so the same seed always gives the same scenario: traffic density and vehicle count,
lane count (highway only: merge and roundabout have fixed roads), the share of aggressive
drivers (highway-env's ``AggressiveVehicle`` replaces that share of the IDM vehicles, keeping
their position, speed and lane) and the camera condition (day, night or rain), which only
the dashcam renderer uses.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

from envcomplex.config import reject_unknown_keys

CONDITIONS = ("day", "night", "rain")
_SALT = 0x5CE7  # keeps the scenario stream apart from the env's own use of the seed


@dataclass(frozen=True)
class ScenarioRanges:
    """Where scenarios are drawn from (uniform unless a probability is given)."""

    vehicles_density: tuple[float, float] = (0.7, 2.0)  # highway-env's spacing factor
    vehicles_count: tuple[int, int] = (10, 40)  # other vehicles, highway only
    lanes_count: tuple[int, ...] = (2, 3, 4)  # highway only
    aggressive_share: tuple[float, float] = (0.0, 0.5)
    condition_probs: tuple[float, float, float] = (0.6, 0.2, 0.2)  # day, night, rain

    def __post_init__(self) -> None:
        lo, hi = self.vehicles_density
        if not 0 < lo <= hi:
            raise ValueError(
                f"vehicles_density must be 0 < low <= high, got {self.vehicles_density}"
            )
        lo, hi = self.vehicles_count
        if not 0 <= lo <= hi:
            raise ValueError(f"vehicles_count must be 0 <= low <= high, got {self.vehicles_count}")
        if not self.lanes_count or min(self.lanes_count) < 1:
            raise ValueError(f"lanes_count must be positive lane counts, got {self.lanes_count}")
        lo, hi = self.aggressive_share
        if not 0 <= lo <= hi <= 1:
            raise ValueError(
                f"aggressive_share must be 0 <= low <= high <= 1, got {self.aggressive_share}"
            )
        p = np.asarray(self.condition_probs, dtype=float)
        if len(p) != len(CONDITIONS) or (p < 0).any() or not np.isclose(p.sum(), 1.0):
            raise ValueError(
                f"condition_probs must be {len(CONDITIONS)} probabilities for {CONDITIONS} "
                f"summing to 1, got {self.condition_probs}"
            )

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ScenarioRanges:
        """Build from a dict; an unknown key raises ``TypeError`` naming it."""
        reject_unknown_keys(cls, values, "scenario range")
        return cls(**{k: tuple(v) for k, v in values.items()})


@dataclass(frozen=True)
class Scenario:
    """One episode's scenario; road and traffic fields are None where the env fixes them."""

    vehicles_density: float | None
    vehicles_count: int | None
    lanes_count: int | None
    aggressive_share: float
    condition: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def sample_scenario(rng: np.random.Generator, ranges: ScenarioRanges) -> Scenario:
    """Draw one scenario from ``ranges``."""
    return Scenario(
        vehicles_density=float(rng.uniform(*ranges.vehicles_density)),
        vehicles_count=int(rng.integers(ranges.vehicles_count[0], ranges.vehicles_count[1] + 1)),
        lanes_count=int(rng.choice(ranges.lanes_count)),
        aggressive_share=float(rng.uniform(*ranges.aggressive_share)),
        condition=str(rng.choice(CONDITIONS, p=np.asarray(ranges.condition_probs, float))),
    )


def _is_highway(env: gym.Env) -> bool:
    from highway_env.envs.highway_env import HighwayEnv

    return isinstance(env.unwrapped, HighwayEnv)


def make_aggressive(env: gym.Env, share: float, rng: np.random.Generator) -> int:
    """Replace about ``share`` of the other vehicles by ``AggressiveVehicle``; returns how many."""
    from highway_env.vehicle.behavior import AggressiveVehicle, IDMVehicle

    road = env.unwrapped.road
    controlled = set(map(id, env.unwrapped.controlled_vehicles))
    replaced = 0
    for k, vehicle in enumerate(road.vehicles):
        if id(vehicle) in controlled or not isinstance(vehicle, IDMVehicle):
            continue
        if rng.random() < share:
            aggressive = AggressiveVehicle.create_from(vehicle)
            aggressive.randomize_behavior()
            road.vehicles[k] = aggressive
            replaced += 1
    return replaced


class ScenarioRandomization(gym.Wrapper):
    """Draw a new :class:`Scenario` at every reset, from the reset seed.

    ``info["scenario"]`` (at reset) holds the scenario as a dict; ``self.scenario`` holds it
    for other wrappers (the dashcam reads ``condition``). ``reset(options={"ranges": r})``
    draws this one scenario from the :class:`ScenarioRanges` ``r`` instead (the complexity
    dial narrows the ranges to where its asked level is likely).

    Example:
        >>> import highway_env  # noqa: F401
        >>> env = ScenarioRandomization(gym.make("highway-fast-v0"))
        >>> _, info = env.reset(seed=42)
        >>> sorted(info["scenario"])[:3]
        ['aggressive_share', 'aggressive_vehicles', 'condition']
    """

    def __init__(self, env: gym.Env, ranges: ScenarioRanges | None = None) -> None:
        super().__init__(env)
        self.ranges = ranges or ScenarioRanges()
        self._rng = np.random.default_rng(_SALT)
        self.scenario: Scenario | None = None
        self.n_aggressive = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, _SALT])
        options = dict(options or {})
        ranges = options.pop("ranges", self.ranges)
        if not isinstance(ranges, ScenarioRanges):
            raise TypeError(
                f"options['ranges'] must be ScenarioRanges, got {type(ranges).__name__}"
            )
        self.scenario = sample_scenario(self._rng, ranges)
        if not _is_highway(self.env):  # merge and roundabout build fixed roads and traffic
            self.scenario = replace(
                self.scenario, vehicles_density=None, vehicles_count=None, lanes_count=None
            )
        else:
            options["config"] = {
                **options.get("config", {}),
                "vehicles_density": self.scenario.vehicles_density,
                "vehicles_count": self.scenario.vehicles_count,
                "lanes_count": self.scenario.lanes_count,
            }
        obs, info = self.env.reset(seed=seed, options=options)
        self.n_aggressive = make_aggressive(self.env, self.scenario.aggressive_share, self._rng)
        info["scenario"] = {**self.scenario.to_dict(), "aggressive_vehicles": self.n_aggressive}
        return obs, info


__all__ = [
    "CONDITIONS",
    "Scenario",
    "ScenarioRandomization",
    "ScenarioRanges",
    "make_aggressive",
    "sample_scenario",
]
