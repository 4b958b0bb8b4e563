"""Build the ``Complexity*`` environments: highway-env + scenario randomisation + complexity."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from envcomplex.sim.scenario import ScenarioRandomization, ScenarioRanges
from envcomplex.wrappers import ComplexityObservation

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
    **kwargs: Any,
) -> gym.Env:
    """``base_id`` with per-episode scenarios and the complexity observation.

    Args:
        base_id: the highway-env id (``highway-fast-v0``, ``merge-v1``, ``roundabout-v1``).
        scenario: ranges of the scenario randomisation (see ``ScenarioRanges``); unknown keys
            raise ``TypeError``.
        config: highway-env config overrides for the base env.
        render_mode: passed to the base env (``"rgb_array"`` for its top-down view).
        **kwargs: arguments of :class:`ComplexityObservation` (``classifier``, ``detector``,
            ``feature``, ``keyframe_hz``, ``window_s``, ``flatten``, ``image_size``,
            ``rubric_thresholds``, ``torch_threads``); any other raises ``TypeError`` naming it.
    """
    unknown = sorted(set(kwargs) - set(WRAPPER_KWARGS))
    if unknown:
        raise TypeError(
            f"unknown argument(s) for {base_id} with complexity: {', '.join(unknown)}; "
            f"known: scenario, config, render_mode, {', '.join(WRAPPER_KWARGS)}"
        )
    import highway_env  # noqa: F401  (registers the base ids)

    ranges = (
        scenario
        if isinstance(scenario, ScenarioRanges)
        else ScenarioRanges.from_dict(scenario or {})
    )
    base = gym.make(base_id, render_mode=render_mode, config=config or {})
    return ComplexityObservation(ScenarioRandomization(base, ranges), **kwargs)


__all__ = ["WRAPPER_KWARGS", "make_complexity_env"]
