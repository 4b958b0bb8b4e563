"""Build the ``Complexity*`` environments: highway-env + scenario randomisation + complexity."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envcomplex.sim.scenario import ScenarioRandomization, ScenarioRanges
from envcomplex.wrappers import ComplexityObservation

# Named rewards: highway-env config overrides, the same for every variant of a study.
REWARDS: dict[str, dict[str, Any]] = {
    "highway": {},  # highway-env's own: collision -1, high speed 0.4, right lane 0.1, in [0, 1]
    # A crash priced like 3 s of the best driving, after normalisation to [0, 1]: the other
    # terms keep their ratio, so speed still pays; only a crash costs more than before.
    "crash-averse": {"collision_reward": -3.0},
    # Speed paid from a standstill, not only from 20 m/s: with the "full-range" speeds an ego
    # that slows below 20 m/s otherwise earns nothing for speed, so 10 and 19 m/s pay alike.
    "speed-from-zero": {"reward_speed_range": [0.0, 30.0]},
}

# Named target speeds of the ego's DiscreteMetaAction (FASTER / SLOWER step between them) [m/s].
SPEEDS: dict[str, tuple[float, ...] | None] = {
    "highway": None,  # highway-env's own: 20, 25, 30; no slower than 20 m/s, even in a jam
    # down to a standstill, so that the ego can stay behind a jam that its lane cannot leave
    "full-range": (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0),
}

WRAPPER_KWARGS = (
    "classifier",
    "detector",
    "feature",
    "keyframe_hz",
    "window_s",
    "flatten",
    "image_size",
    "rubric_thresholds",
    "torch_threads",
)


def make_complexity_env(
    base_id: str,
    scenario: dict[str, Any] | ScenarioRanges | None = None,
    config: dict[str, Any] | None = None,
    render_mode: str | None = None,
    vehicles_observed: int | None = None,
    reward: str = "highway",
    speeds: str = "highway",
    **kwargs: Any,
) -> gym.Env:
    """``base_id`` with per-episode scenarios and the complexity observation.

    Args:
        base_id: the highway-env id (``highway-fast-v0``, ``merge-v1``, ``roundabout-v1``).
        scenario: ranges of the scenario randomisation (see ``ScenarioRanges``); unknown keys
            raise ``TypeError``.
        config: highway-env config overrides for the base env.
        render_mode: passed to the base env (``"rgb_array"`` for its top-down view).
        vehicles_observed: the nearest N vehicles (the ego included) in the kinematics
            observation; None keeps highway-env's 5. The complexity the wrapper computes
            still sees everything in the camera's view.
        reward: a name of :data:`REWARDS` (``"highway"``: highway-env's own).
        speeds: a name of :data:`SPEEDS`, the ego's target speeds (``"highway"``: highway-env's
            20, 25 and 30 m/s; ``"full-range"``: 0 to 30 m/s by 5).
        **kwargs: arguments of :class:`ComplexityObservation` (``classifier``, ``detector``,
            ``feature``, ``keyframe_hz``, ``window_s``, ``flatten``, ``image_size``,
            ``rubric_thresholds``, ``torch_threads``); any other raises ``TypeError`` naming it.
    """
    unknown = sorted(set(kwargs) - set(WRAPPER_KWARGS))
    if unknown:
        raise TypeError(
            f"unknown argument(s) for {base_id} with complexity: {', '.join(unknown)}; "
            f"known: scenario, config, render_mode, vehicles_observed, reward, speeds, "
            f"{', '.join(WRAPPER_KWARGS)}"
        )
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {sorted(REWARDS)}, got {reward!r}")
    if speeds not in SPEEDS:
        raise ValueError(f"speeds must be one of {sorted(SPEEDS)}, got {speeds!r}")
    if vehicles_observed is not None and (
        isinstance(vehicles_observed, bool)
        or not isinstance(vehicles_observed, int)
        or vehicles_observed < 1
    ):
        raise ValueError(f"vehicles_observed must be an int >= 1, got {vehicles_observed!r}")
    import highway_env  # noqa: F401  (registers the base ids)

    ranges = (
        scenario
        if isinstance(scenario, ScenarioRanges)
        else ScenarioRanges.from_dict(scenario or {})
    )
    overrides = {**REWARDS[reward], **(config or {})}
    if vehicles_observed is not None:
        observation = dict(overrides.get("observation", {"type": "Kinematics"}))
        overrides["observation"] = {**observation, "vehicles_count": vehicles_observed}
    target_speeds = SPEEDS[speeds]
    if target_speeds is not None:
        action = dict(overrides.get("action", {"type": "DiscreteMetaAction"}))
        overrides["action"] = {**action, "target_speeds": list(target_speeds)}
    base = gym.make(base_id, render_mode=render_mode, config=overrides)
    return ComplexityObservation(ScenarioRandomization(base, ranges), **kwargs)


__all__ = ["REWARDS", "SPEEDS", "WRAPPER_KWARGS", "make_complexity_env"]
