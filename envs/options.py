"""The options of a ``Complexity*`` environment as one typed record: :class:`EnvOptions`.

- :data:`REWARDS`, :data:`SPEEDS`: the named rewards and target speeds an option picks.
- :class:`EnvOptions`: perception (detector, classifier, feature), what the agent observes
  and is paid (vehicles observed, reward, speeds), the camera conditions and the complexity
  dial's levels (:mod:`envcomplex.sim.dial`); checked once,
  when it is made, with errors naming the option (:class:`EnvOptionError`).
- ``to_kwargs()`` gives ``gym.make``'s keyword arguments, so a registered id keeps plain,
  JSON-able kwargs (``env.spec.kwargs``, a run's ``env_kwargs``); ``from_kwargs()`` reads
  them back. ``run_name()``, ``label()`` and ``description()`` name the options for run
  folders, the study's settings and report.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from envcomplex.sim.dial import check_levels
from envcomplex.sim.scenario import CONDITIONS, ScenarioRanges
from envcomplex.wrappers import FEATURES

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

DEFAULT_VEHICLES_OBSERVED = 5  # highway-env's Kinematics rows (the ego included)


class EnvOptionError(ValueError):
    """A bad env option; ``option`` names it, ``reason`` says what it must be."""

    def __init__(self, option: str, reason: str) -> None:
        self.option, self.reason = option, reason
        super().__init__(f"{option} {reason}")


@dataclass(frozen=True)
class EnvOptions:
    """What a ``Complexity*`` env is made with, besides its scenario ranges and base config.

    Args:
        detector: a registered detector name (``"oracle"``, ``"yolo"``) or an instance.
        classifier: ComplexityNet weights (a shipped name, a path or a model); None runs
            no perception (the rubric's truth is still in ``info``).
        feature: what the agent gets of the prediction, ``"probs"`` or ``"level"``.
        vehicles_observed: the nearest N vehicles (the ego included) in the kinematics
            observation; None keeps highway-env's 5.
        reward: a name of :data:`REWARDS`.
        speeds: a name of :data:`SPEEDS`, the ego's target speeds.
        conditions: the probabilities of day, night and rain; None keeps the scenario's.
        levels: start each episode in traffic of one of these rubric levels
            (:class:`envcomplex.sim.dial.ComplexityDial`); None: wherever the scenario falls.

    Example:
        >>> options = EnvOptions(vehicles_observed=2, speeds="full-range")
        >>> options.run_name(), options.label()
        ('__observed2__speeds-full-range', 'vehicles observed 2')
        >>> sorted(options.to_kwargs())
        ['classifier', 'detector', 'speeds', 'vehicles_observed']
        >>> EnvOptions.from_kwargs(options.to_kwargs()) == options
        True
    """

    detector: Any = "oracle"
    classifier: Any = "sim"
    feature: str = "probs"
    vehicles_observed: int | None = None
    reward: str = "highway"
    speeds: str = "highway"
    conditions: tuple[float, float, float] | None = None
    levels: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.feature not in FEATURES:
            raise EnvOptionError("feature", f"must be one of {FEATURES}, got {self.feature!r}")
        n = self.vehicles_observed
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
            raise EnvOptionError("vehicles_observed", f"must be an int >= 1, got {n!r}")
        if self.reward not in REWARDS:
            raise EnvOptionError("reward", f"must be one of {sorted(REWARDS)}, got {self.reward!r}")
        if self.speeds not in SPEEDS:
            raise EnvOptionError("speeds", f"must be one of {sorted(SPEEDS)}, got {self.speeds!r}")
        if self.conditions is not None:
            try:
                probs = tuple(float(p) for p in self.conditions)
                ScenarioRanges(condition_probs=probs)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                raise EnvOptionError(
                    "conditions",
                    f"must be {len(CONDITIONS)} probabilities of {CONDITIONS} summing to 1, "
                    f"got {self.conditions!r}",
                ) from None
            object.__setattr__(self, "conditions", probs)  # a list from JSON: a tuple
        if self.levels is not None:
            try:
                object.__setattr__(self, "levels", check_levels(self.levels))
            except (TypeError, ValueError):
                raise EnvOptionError(
                    "levels", f"must be distinct levels in 0..4, got {self.levels!r}"
                ) from None

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any]) -> EnvOptions:
        """The options of ``gym.make``'s kwargs (a run's ``env_kwargs``); an unknown key
        raises ``TypeError`` naming it."""
        unknown = sorted(set(kwargs) - set(OPTION_NAMES))
        if unknown:
            raise TypeError(
                f"unknown env option(s) {', '.join(unknown)}; known: {', '.join(OPTION_NAMES)}"
            )
        return cls(**kwargs)

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> EnvOptions:
        """The options among a command's settings (a ``summary.json``'s), other keys left."""
        return cls(**{k: settings[k] for k in OPTION_NAMES if k in settings})

    def to_kwargs(self) -> dict[str, Any]:
        """``gym.make``'s keyword arguments: the perception always (it decides a run's
        result), the others only where they are not the env's own, so that a run's
        ``env_kwargs``, and so its key and name, are those of the runs made before them."""
        out = {"detector": self.detector, "classifier": self.classifier}
        if self.vehicles_observed is not None:
            out["vehicles_observed"] = self.vehicles_observed
        if self.reward != "highway":
            out["reward"] = self.reward
        if self.speeds != "highway":
            out["speeds"] = self.speeds
        if self.feature != "probs":
            out["feature"] = self.feature
        if self.conditions is not None:
            out["conditions"] = list(self.conditions)
        if self.levels is not None:
            out["levels"] = list(self.levels)
        return out

    def _differences(self) -> list[tuple[str, str]]:
        """(name, value) of the options that are not the env's own, perception left out."""
        named = [
            ("observed", None if self.vehicles_observed is None else str(self.vehicles_observed)),
            ("reward", None if self.reward == "highway" else self.reward),
            ("speeds", None if self.speeds == "highway" else self.speeds),
            ("feature", None if self.feature == "probs" else self.feature),
            ("conditions", None if self.conditions is None else _probs(self.conditions)),
            ("levels", None if self.levels is None else "-".join(map(str, self.levels))),
        ]
        return [(k, v) for k, v in named if v is not None]

    def run_name(self) -> str:
        """The suffix of a run's name, e.g. ``__observed2__reward-speed-from-zero``; ""
        for the env's own options (the detector and classifier name no run)."""
        return "".join(
            f"__{k}{v}" if k == "observed" else f"__{k}-{v}" for k, v in self._differences()
        )

    def label(self) -> str:
        """What sets one setting of the study apart, e.g. ``vehicles observed 2, reward
        speed-from-zero``: the vehicles observed always, the reward, feature and conditions
        where not the env's own; the speeds are left out (every setting of the study has
        the study preset's)."""
        parts = [f"vehicles observed {self.vehicles_observed or DEFAULT_VEHICLES_OBSERVED}"]
        parts += [f"{k} {v}" for k, v in self._differences() if k not in ("observed", "speeds")]
        return ", ".join(parts)

    def description(self) -> str:
        """Every option an agent meets, for report.md: ``vehicles observed the env's (5),
        reward highway, speeds highway`` (feature, conditions and levels where not the env's
        own)."""
        observed = self.vehicles_observed or f"the env's ({DEFAULT_VEHICLES_OBSERVED})"
        parts = [f"vehicles observed {observed}", f"reward {self.reward}", f"speeds {self.speeds}"]
        shown = ("feature", "conditions", "levels")
        parts += [f"{k} {v}" for k, v in self._differences() if k in shown]
        return ", ".join(parts)

    def highway_config(self, config: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """highway-env's config overrides: the reward's, then ``config``, then the observed
        vehicles and the target speeds."""
        overrides = {**REWARDS[self.reward], **(config or {})}
        if self.vehicles_observed is not None:
            observation = dict(overrides.get("observation", {"type": "Kinematics"}))
            overrides["observation"] = {**observation, "vehicles_count": self.vehicles_observed}
        target_speeds = SPEEDS[self.speeds]
        if target_speeds is not None:
            action = dict(overrides.get("action", {"type": "DiscreteMetaAction"}))
            overrides["action"] = {**action, "target_speeds": list(target_speeds)}
        return overrides


def _probs(probs: tuple[float, ...]) -> str:
    return "-".join(f"{p:g}" for p in probs)


OPTION_NAMES = tuple(f.name for f in fields(EnvOptions))

__all__ = [
    "DEFAULT_VEHICLES_OBSERVED",
    "OPTION_NAMES",
    "REWARDS",
    "SPEEDS",
    "EnvOptionError",
    "EnvOptions",
]
