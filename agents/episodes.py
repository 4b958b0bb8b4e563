"""Held-out evaluation episodes: an agent played with its deterministic policy on fixed seeds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

EVAL_SEED_OFFSET = 1_000_000  # evaluation scenarios never share a seed with training


def eval_seeds(n_episodes: int, offset: int = EVAL_SEED_OFFSET) -> list[int]:
    """The held-out scenario seeds of ``n_episodes`` evaluation episodes (the same for all)."""
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    return [offset + k for k in range(n_episodes)]


@dataclass(frozen=True)
class EpisodeResult:
    """What one evaluation episode measured."""

    scenario_seed: int
    episode_return: float
    length: int  # [policy steps]
    crashed: bool
    mean_speed: float  # [m/s]
    distance: float  # [m] travelled by the ego
    lane_changes: int
    mean_complexity_predicted: float  # expected level, NaN where the env predicts none
    mean_complexity_true: float  # rubric level, NaN where the env has none
    crash_kind: str = ""  # one of CRASH_KINDS when crashed, else ""

    def to_dict(self) -> dict:
        return asdict(self)


CRASH_KINDS = ("rear-end", "struck from behind", "side", "other")


def crash_kind(env: gym.Env) -> str:
    """How the ego's crash happened, from the crashed vehicle nearest to it, in the ego
    lane's frame: ``rear-end`` (the ego ran into the vehicle ahead in its lane), ``struck
    from behind``, ``side`` (the two were in different lanes: a lane change, theirs or the
    ego's) or ``other`` (no crashed vehicle: an obstacle or the road's edge)."""
    road = env.unwrapped.road
    ego = env.unwrapped.vehicle
    others = [v for v in road.vehicles + road.objects if v is not ego and v.crashed]
    if not others:
        return "other"
    hit = min(others, key=lambda v: float(np.linalg.norm(v.position - ego.position)))
    lane = road.network.get_lane(ego.lane_index)
    s_ego, lat_ego = lane.local_coordinates(ego.position)
    s_hit, lat_hit = lane.local_coordinates(hit.position)
    if abs(lat_hit - lat_ego) >= (ego.WIDTH + hit.WIDTH) / 2:
        return "side"
    return "rear-end" if s_hit > s_ego else "struck from behind"


def _lane_changes(before: tuple | None, after: tuple | None) -> int:
    if before is None or after is None:
        return 0
    same_road = tuple(before[:2]) == tuple(after[:2])
    return int(same_road and before[2] != after[2])


def run_episode(model: BaseAlgorithm, env: gym.Env, scenario_seed: int) -> EpisodeResult:
    """Play one episode from ``env.reset(seed=scenario_seed)`` with the deterministic policy."""
    obs, info = env.reset(seed=scenario_seed)
    ego = env.unwrapped.vehicle
    position = np.array(ego.position, dtype=np.float64)
    lane = getattr(ego, "lane_index", None)
    total, steps, lane_changes, distance = 0.0, 0, 0, 0.0
    speeds, predicted, true = [], [], []
    crashed = False
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        total += float(reward)
        steps += 1
        ego = env.unwrapped.vehicle
        new_position = np.array(ego.position, dtype=np.float64)
        distance += float(np.linalg.norm(new_position - position))
        position = new_position
        new_lane = getattr(ego, "lane_index", None)
        lane_changes += _lane_changes(lane, new_lane)
        lane = new_lane
        speeds.append(float(info.get("speed", ego.speed)))
        crashed = crashed or bool(info.get("crashed", ego.crashed))
        if "complexity" in info:
            predicted.append(float(info["complexity"]["expected"]))
        if "complexity_true" in info:
            true.append(float(info["complexity_true"]))
    return EpisodeResult(
        scenario_seed=scenario_seed,
        episode_return=total,
        length=steps,
        crashed=crashed,
        mean_speed=float(np.mean(speeds)) if speeds else math.nan,
        distance=distance,
        lane_changes=lane_changes,
        mean_complexity_predicted=float(np.mean(predicted)) if predicted else math.nan,
        mean_complexity_true=float(np.mean(true)) if true else math.nan,
        crash_kind=crash_kind(env) if crashed else "",
    )


def evaluate(model: BaseAlgorithm, env: gym.Env, seeds: Sequence[int]) -> list[EpisodeResult]:
    """One :class:`EpisodeResult` per scenario seed."""
    return [run_episode(model, env, s) for s in seeds]


__all__ = [
    "CRASH_KINDS",
    "EVAL_SEED_OFFSET",
    "EpisodeResult",
    "crash_kind",
    "eval_seeds",
    "evaluate",
    "run_episode",
]
