"""A callback after every simulation step of a highway-env environment.

highway-env's ``AbstractEnv._simulate`` runs ``simulation_frequency / policy_frequency``
simulation steps per policy step (``road.act()`` then ``road.step(1 / simulation_frequency)``);
a gymnasium wrapper sees only the policy step. ``SimulationStepHook`` reaches inside:

* the current road's ``step`` is replaced, on that road object only, by a callable that runs
  the original and then every registered ``on_step(env, dt_s)``;
* the env's ``_reset`` is wrapped so that the road made by each ``env.reset()`` is hooked too
  (and ``on_reset(env)`` runs once the new scene exists), and ``_simulate`` so that a road
  swapped in by other means is hooked before it is stepped;
* a hooked road fires only while it is the env's current road, so a stale road or a deep copy
  of one (highway-env copies vehicles, and with them their road, to predict trajectories)
  never fires the callbacks.

Several hooks may share one env; ``remove()`` takes one off, and the last one off restores
the env and its road exactly.
"""

from __future__ import annotations

import copy
import types
import weakref
from collections.abc import Callable
from typing import Any

_REGISTRY_ATTR = "_envcomplex_step_hooks"

OnStep = Callable[[Any, float], None]
OnReset = Callable[[Any], None]


class _Registry(list):
    """The hooks of one env; a deep copy of the env starts with none."""

    def __deepcopy__(self, memo: dict) -> _Registry:
        return _Registry()


class _HookedRoadStep:
    """Stands in for ``road.step``: the original step, then the env's hooks."""

    def __init__(self, road: Any, env: Any) -> None:
        self.road = road
        self.env_ref = weakref.ref(env)
        self.original = type(road).step

    def __call__(self, dt: float) -> None:
        self.original(self.road, dt)
        env = self.env_ref()
        if env is None or getattr(env, "road", None) is not self.road:
            return  # a stale road or a copy: not the env's simulation
        for hook in list(env.__dict__.get(_REGISTRY_ATTR, ())):
            hook._fire_step(env, dt)

    def __deepcopy__(self, memo: dict) -> Any:
        road = memo.get(id(self.road))  # the copy of the road being made, if any
        road = road if road is not None else copy.deepcopy(self.road, memo)
        return types.MethodType(type(road).step, road)  # a copy steps like an unhooked road


class _EnvMethod:
    """Stands in for ``env._reset`` / ``env._simulate``; a deep copy of the env gets the plain one."""

    def __init__(self, env: Any, name: str, body: Callable[..., None]) -> None:
        self.env, self.name, self.body = env, name, body

    def __call__(self, *args: Any) -> None:
        self.body(*args)

    def __deepcopy__(self, memo: dict) -> Any:
        env = memo.get(id(self.env))
        env = env if env is not None else copy.deepcopy(self.env, memo)
        return types.MethodType(getattr(type(env), self.name), env)


def _hook_road(env: Any) -> None:
    road = getattr(env, "road", None)
    if road is None:
        return
    step = road.__dict__.get("step")
    if isinstance(step, _HookedRoadStep) and step.road is road and step.env_ref() is env:
        return
    road.step = _HookedRoadStep(road, env)


def _unhook_road(env: Any) -> None:
    road = getattr(env, "road", None)
    if road is not None and isinstance(road.__dict__.get("step"), _HookedRoadStep):
        del road.step


def _install(env: Any) -> list[SimulationStepHook]:
    registry = env.__dict__.get(_REGISTRY_ATTR)
    if isinstance(env.__dict__.get("_reset"), _EnvMethod) and registry is not None:
        return registry
    registry = _Registry()
    setattr(env, _REGISTRY_ATTR, registry)
    cls_reset, cls_simulate = type(env)._reset, type(env)._simulate

    def _reset() -> None:
        cls_reset(env)
        _hook_road(env)
        for hook in list(registry):
            hook._fire_reset(env)

    def _simulate(action: Any = None) -> None:
        _hook_road(env)
        cls_simulate(env, action)

    env._reset = _EnvMethod(env, "_reset", _reset)
    env._simulate = _EnvMethod(env, "_simulate", _simulate)
    _hook_road(env)
    return registry


def _uninstall(env: Any) -> None:
    for attr in ("_reset", "_simulate", _REGISTRY_ATTR):
        env.__dict__.pop(attr, None)
    _unhook_road(env)


class SimulationStepHook:
    """Run ``on_step(env, dt_s)`` after every simulation step of ``env`` (a highway-env env).

    ``env`` may be wrapped; the hook goes on ``env.unwrapped`` and is passed that. It survives
    ``env.reset()`` (which makes a new road); ``on_reset(env)``, if given, runs after each
    reset has built the new scene, before the first step. ``steps`` counts the simulation
    steps since the last reset (or since the hook was made).

    Example:
        >>> import gymnasium as gym, highway_env
        >>> env = gym.make("highway-fast-v0")  # 5 Hz simulation, 1 Hz policy
        >>> hook = SimulationStepHook(env, on_step=lambda env, dt: None)
        >>> _ = env.reset(seed=42); _ = env.step(1); _ = env.step(1)
        >>> hook.steps
        10
        >>> hook.remove()
    """

    def __init__(self, env: Any, on_step: OnStep, on_reset: OnReset | None = None) -> None:
        base = getattr(env, "unwrapped", env)
        for attr in ("_reset", "_simulate", "road", "config"):
            if not hasattr(base, attr):
                raise TypeError(
                    f"SimulationStepHook needs a highway-env AbstractEnv (with {attr!r}), "
                    f"got {type(base).__name__}"
                )
        if not callable(on_step) or (on_reset is not None and not callable(on_reset)):
            raise TypeError("on_step (and on_reset, if given) must be callable")
        self._env_ref = weakref.ref(base)  # the env owns its hooks, not the other way round
        self._on_step, self._on_reset = on_step, on_reset
        self.steps = 0
        _install(base).append(self)

    @property
    def active(self) -> bool:
        """Whether the hook is still registered on a live env."""
        env = self._env_ref()
        return env is not None and self in env.__dict__.get(_REGISTRY_ATTR, ())

    def _fire_step(self, env: Any, dt: float) -> None:
        self.steps += 1
        self._on_step(env, dt)

    def _fire_reset(self, env: Any) -> None:
        self.steps = 0
        if self._on_reset is not None:
            self._on_reset(env)

    def remove(self) -> None:
        """Stop calling back; the last hook removed restores the env and its road."""
        env = self._env_ref()
        if env is None:
            return
        registry = env.__dict__.get(_REGISTRY_ATTR)
        if registry is not None and self in registry:
            registry.remove(self)
            if not registry:
                _uninstall(env)


def fire_reset(env: Any) -> None:
    """Run every hook's ``on_reset`` now, as after a reset: for a wrapper that moves the
    scene on after ``env.reset()`` (the complexity dial's warm-up), so that the hooks start
    from the scene the episode starts in."""
    base = getattr(env, "unwrapped", env)
    for hook in list(base.__dict__.get(_REGISTRY_ATTR, ())):
        hook._fire_reset(base)


def step_unhooked(env: Any, dt: float) -> None:
    """One simulation step of ``env``'s road (``road.act()``, ``road.step(dt)``) that fires
    no hook: traffic moved on before an episode starts (the dial's warm-up) is no part of
    the episode's keyframes or dynamics."""
    road = getattr(env, "unwrapped", env).road
    road.act()
    type(road).step(road, dt)


__all__ = ["OnReset", "OnStep", "SimulationStepHook", "fire_reset", "step_unhooked"]
