"""The ego's dynamics in BDD's quantities, ``[a_x, v, a_y, yaw_rate]``, at every simulation step.

highway-env moves vehicles with a kinematic bicycle model (``Vehicle.step``): with steering
``delta`` the slip angle is ``beta = arctan(tan(delta) / 2)``, the reference point moves at
``v`` along the course ``chi = psi + beta``, the heading turns at ``v sin(beta) / (L / 2)``
and the speed changes by the commanded acceleration. It stores neither yaw rate nor lateral
acceleration, so ``DynamicsRecorder`` derives them, after every simulation step, from the
state before and after the step:

* ``yaw_rate = (psi' - psi) / dt`` [rad/s] (exactly ``v sin(beta) / (L / 2)``);
* the acceleration of the reference point, ``d/dt (v [cos chi, sin chi])``, expressed in the
  vehicle's axes as an accelerometer would read it (gravity excluded):
  ``a_x = v_dot cos(beta) - v chi_dot sin(beta)``, ``a_y = v_dot sin(beta) + v chi_dot cos(beta)``
  [m/s²], with ``v_dot = (v' - v) / dt`` and ``chi_dot = (chi' - chi) / dt``;
* ``v`` [m/s], the speed after the step.

Signs follow highway-env's frame: headings turn from ``+x`` towards ``+y``, which its
top-down view draws downwards, so a positive yaw rate and a positive ``a_y`` mean turning to
the vehicle's right (clockwise on screen), as in the SAE convention.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from envcomplex.sim.hooks import SimulationStepHook

DYNAMICS_FIELDS = ("a_x", "v", "a_y", "yaw_rate")  # [m/s², m/s, m/s², rad/s]


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def slip_angle(steering: float) -> float:
    """highway-env's slip angle ``beta = arctan(tan(delta) / 2)`` [rad] of a steering angle."""
    return math.atan(0.5 * math.tan(steering))


class DynamicsRecorder:
    """Records ``[a_x, v, a_y, yaw_rate]`` of ``env``'s ego vehicle after every simulation step.

    The recorder hooks the simulation (``SimulationStepHook``), so it sees all
    ``simulation_frequency / policy_frequency`` steps of a policy step, and it starts afresh
    on every ``env.reset()``.

    Args:
        env: a highway-env environment (wrapped or not).
        max_samples: keep only the last ``max_samples`` (a ring buffer); None keeps all.
        on_sample: called with each new ``(4,)`` float32 sample and the time [s] since reset.

    Example:
        >>> import gymnasium as gym, highway_env
        >>> env = gym.make("highway-fast-v0")
        >>> rec = DynamicsRecorder(env)
        >>> _ = env.reset(seed=42); _ = env.step(1)
        >>> rec.samples.shape  # 5 simulation steps in one policy step of highway-fast-v0
        (5, 4)
    """

    def __init__(
        self,
        env: Any,
        max_samples: int | None = None,
        on_sample: Callable[[np.ndarray, float], None] | None = None,
    ) -> None:
        if max_samples is not None and (
            isinstance(max_samples, bool) or not isinstance(max_samples, int) or max_samples < 1
        ):
            raise ValueError(f"max_samples must be a positive int or None, got {max_samples!r}")
        self._samples: deque[np.ndarray] = deque(maxlen=max_samples)
        self._times: deque[float] = deque(maxlen=max_samples)
        self._on_sample = on_sample
        self._prev: tuple | None = None
        self._ego: Any = None
        self._time_s = 0.0
        self._hook = SimulationStepHook(env, self._after_step, self._after_reset)
        base = getattr(env, "unwrapped", env)
        if getattr(base, "vehicle", None) is not None:
            self._start(base.vehicle)

    @property
    def samples(self) -> np.ndarray:
        """``(T, 4)`` float32 ``[a_x, v, a_y, yaw_rate]``, oldest first."""
        if not self._samples:
            return np.zeros((0, 4), dtype=np.float32)
        return np.stack(self._samples)

    @property
    def times_s(self) -> np.ndarray:
        """``(T,)`` time of each sample since the last reset [s]."""
        return np.array(self._times, dtype=np.float64)

    def __len__(self) -> int:
        return len(self._samples)

    def clear(self) -> None:
        """Drop the samples recorded so far (the state tracking continues)."""
        self._samples.clear()
        self._times.clear()

    def close(self) -> None:
        """Stop recording (the env is restored once its last hook is gone)."""
        self._hook.remove()

    @staticmethod
    def _state(ego: Any) -> tuple[float, float, float]:
        beta = slip_angle(float(ego.action.get("steering", 0.0)))
        return float(ego.heading), float(ego.speed), beta

    def _start(self, ego: Any) -> None:
        self._ego, self._prev = ego, self._state(ego)

    def _after_reset(self, env: Any) -> None:
        self.clear()
        self._time_s = 0.0
        self._start(env.vehicle)

    def _after_step(self, env: Any, dt: float) -> None:
        ego = env.vehicle
        if ego is not self._ego or self._prev is None:
            self._start(ego)  # a new ego: no difference to take yet
            return
        psi0, v0, beta_prev = self._prev
        psi1, v1, _ = self._state(ego)
        beta = slip_angle(float(ego.action.get("steering", 0.0)))  # what this step used
        yaw_rate = _wrap(psi1 - psi0) / dt
        v_dot = (v1 - v0) / dt
        chi_dot = _wrap((psi1 + beta) - (psi0 + beta_prev)) / dt
        a_x = v_dot * math.cos(beta) - v0 * chi_dot * math.sin(beta)
        a_y = v_dot * math.sin(beta) + v0 * chi_dot * math.cos(beta)
        self._prev = (psi1, v1, beta)
        self._time_s += dt
        sample = np.array([a_x, v1, a_y, yaw_rate], dtype=np.float32)
        self._samples.append(sample)
        self._times.append(self._time_s)
        if self._on_sample is not None:
            self._on_sample(sample, self._time_s)


__all__ = ["DYNAMICS_FIELDS", "DynamicsRecorder", "slip_angle"]
