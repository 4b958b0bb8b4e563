"""Build the ``Complexity*`` environments: highway-env + scenario randomisation + complexity."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym

from envcomplex.sim.dial import ComplexityDial
from envcomplex.sim.fast import FastSimulation
from envcomplex.sim.rubric import DEFAULT_THRESHOLDS
from envcomplex.sim.scenario import ScenarioRandomization, ScenarioRanges
from envcomplex.wrappers import ComplexityObservation
from envs.options import OPTION_NAMES, REWARDS, SPEEDS, EnvOptions

# ComplexityObservation's arguments besides those of EnvOptions (detector, classifier, feature)
WRAPPER_KWARGS = (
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

    ``gym.make("ComplexityHighway-v0", **EnvOptions(...).to_kwargs())`` passes the options
    here as plain keyword arguments, which become one :class:`envs.options.EnvOptions` again
    (checked there, each error naming its option).

    Args:
        base_id: the highway-env id (``highway-fast-v0``, ``merge-v1``, ``roundabout-v1``).
        scenario: ranges of the scenario randomisation (see ``ScenarioRanges``); unknown keys
            raise ``TypeError``.
        config: highway-env config overrides for the base env.
        render_mode: passed to the base env (``"rgb_array"`` for its top-down view).
        **kwargs: the fields of :class:`~envs.options.EnvOptions` (``detector``,
            ``classifier``, ``feature``, ``vehicles_observed``, ``reward``, ``speeds``,
            ``conditions``, ``levels``: the complexity dial) and the other arguments of
            :class:`ComplexityObservation` (``keyframe_hz``, ``window_s``, ``flatten``, ``image_size``,
            ``rubric_thresholds``, ``torch_threads``); any other raises ``TypeError`` naming it.
            The complexity the wrapper computes sees everything in the camera's view,
            however few vehicles the kinematics observe.
    """
    unknown = sorted(set(kwargs) - set(OPTION_NAMES) - set(WRAPPER_KWARGS))
    if unknown:
        raise TypeError(
            f"unknown argument(s) for {base_id} with complexity: {', '.join(unknown)}; "
            f"known: scenario, config, render_mode, {', '.join(OPTION_NAMES)}, "
            f"{', '.join(WRAPPER_KWARGS)}"
        )
    options = EnvOptions.from_kwargs({k: v for k, v in kwargs.items() if k in OPTION_NAMES})
    wrapper = {k: v for k, v in kwargs.items() if k in WRAPPER_KWARGS}
    import highway_env  # noqa: F401  (registers the base ids)

    ranges = (
        scenario
        if isinstance(scenario, ScenarioRanges)
        else ScenarioRanges.from_dict(scenario or {})
    )
    if options.conditions is not None:
        ranges = replace(ranges, condition_probs=options.conditions)
    base = gym.make(base_id, render_mode=render_mode, config=options.highway_config(config))
    base = FastSimulation(base)  # the same episodes, its neighbour search and observation faster
    env: gym.Env = ScenarioRandomization(base, ranges)
    if options.levels is not None:
        thresholds = wrapper.get("rubric_thresholds", DEFAULT_THRESHOLDS)
        env = ComplexityDial(env, options.levels, thresholds=thresholds)
    return ComplexityObservation(
        env,
        classifier=options.classifier,
        detector=options.detector,
        feature=options.feature,
        **wrapper,
    )


__all__ = ["REWARDS", "SPEEDS", "WRAPPER_KWARGS", "make_complexity_env"]
