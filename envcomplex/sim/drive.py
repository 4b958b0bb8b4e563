"""One simulated drive for the dataset: a randomised scenario, an ego driver, the ego's track.

:func:`drive` resets a highway-env environment under :class:`ScenarioRandomization` (the
scenario from the seed), puts one of three drivers at the wheel and simulates ``seconds``,
calling ``on_state(env, k)`` at the reset (``k = 0``) and after every simulation step ``k``:

- ``idm``: highway-env's IDM + MOBIL model drives the ego like the other traffic;
- ``random``: a meta-action every second (mostly IDLE; lane changes, faster, slower);
- ``scripted``: every 4..9 s an event: a lane change left or right, a hard braking
  (-4..-6 m/s² for 1..2.5 s, then back to speed at 2 m/s²) or a stop (-3 m/s² to
  standstill, 4..10 s still, then away at 2 m/s²), so that the dataset has manoeuvres,
  hard braking and standing cars (``driving = 0``) whatever the traffic does.

The random and scripted drivers change lanes only into free gaps and keep a 1.2 s headway
to the vehicle ahead (highway-env's MDP ego, left alone, drives into slower traffic).

A crash ends the ego's drive: the clip is cut at the end of the 4 s segment that holds the
crash plus ``crash_aftermath_s`` (so the crash is seen, and labelled), which leaves a
shorter clip, as BDD100K has its 20 s clips. An ego that leaves the road (merge and
roundabout roads end) ends the clip at the last whole segment before. A drive shorter than
one segment raises :class:`DriveError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from envcomplex.sim.dynamics import DynamicsRecorder
from envcomplex.sim.hooks import SimulationStepHook
from envcomplex.sim.phone import Track
from envcomplex.sim.scenario import ScenarioRandomization

EGO_KINDS = ("idm", "random", "scripted")
STANDSTILL_MPS = 0.5  # a segment whose median ego speed is lower is "stop" (driving 0)
_IDLE, _LEFT, _RIGHT = 1, 0, 2  # highway-env's DiscreteMetaAction indices
_RANDOM_ACTION_P = (0.08, 0.64, 0.08, 0.1, 0.1)  # LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER
_SCRIPT_EVENTS = ("lane_left", "lane_right", "hard_brake", "stop")
_SCRIPT_EVENT_P = (0.3, 0.3, 0.28, 0.12)
_RESUME_MS2 = 2.0  # acceleration back to cruising speed [m/s²]
_BRAKE_MS2 = -3.0  # deceleration to a lower cruising speed [m/s²]
_HEADWAY_S = 1.2  # time gap the random and scripted drivers keep to the leader [s]


class DriveError(RuntimeError):
    """A drive that gives no usable clip (e.g. it crashed or left the road too soon)."""


@dataclass(frozen=True)
class DriveConfig:
    """One drive: where, how long, who drives, at which simulation rate."""

    env_id: str = "highway-fast-v0"
    seconds: float = 40.0  # [s]
    sim_hz: int = 15  # simulation steps per second [Hz]
    ego: str = "idm"
    seed: int = 0
    segment_s: float = 4.0  # [s]
    crash_aftermath_s: float = 1.0  # [s]

    def __post_init__(self) -> None:
        if self.ego not in EGO_KINDS:
            raise ValueError(f"ego must be one of {EGO_KINDS}, got {self.ego!r}")
        if not self.seconds >= self.segment_s > 0:
            raise ValueError(
                f"need seconds >= segment_s > 0, got {self.seconds} and {self.segment_s}"
            )
        if isinstance(self.sim_hz, bool) or not isinstance(self.sim_hz, int) or self.sim_hz < 1:
            raise ValueError(f"sim_hz must be a positive int, got {self.sim_hz!r}")


def crashed_by(crash_s: float | None, end_s: float) -> bool:
    """Whether an ego that crashed at ``crash_s`` (None: never) has crashed by ``end_s``."""
    return crash_s is not None and crash_s <= end_s + 1e-9


@dataclass(frozen=True)
class Segment:
    """One segment of a drive: whether the ego moved, and whether it has crashed by the end
    (a crashed ego stays crashed: the wreck is in view through the aftermath)."""

    start_s: float
    end_s: float
    driving: int
    crashed: bool


@dataclass
class Drive:
    """What a drive gave: the track and how it ended."""

    config: DriveConfig
    scenario: dict[str, Any]
    track: Track
    duration_s: float  # the clip's length [s]
    end_reason: str  # "complete", "crash" or "off road"
    crash_s: float | None
    events: list[tuple[float, str]] = field(default_factory=list)  # the scripted events

    def segments(self) -> list[Segment]:
        """The driving and crash flags of every whole segment of the clip."""
        per = int(round(self.config.segment_s * self.config.sim_hz))
        out = []
        for j in range(int(round(self.duration_s / self.config.segment_s))):
            start_s, end_s = j * self.config.segment_s, (j + 1) * self.config.segment_s
            speeds = self.track.speed_mps[j * per + 1 : (j + 1) * per + 1]
            out.append(
                Segment(
                    start_s,
                    end_s,
                    int(float(np.median(speeds)) >= STANDSTILL_MPS),
                    crashed_by(self.crash_s, end_s),
                )
            )
        return out


class _Driver:
    """The random and scripted drivers: meta-actions for lane changes, a speed profile.

    Both drive like careful people where highway-env's MDP ego would not: a lane change is
    made only into a free gap, and the target speed is capped to keep a headway of
    ``_HEADWAY_S`` to the vehicle ahead (highway-env's MDP ego otherwise runs into slower
    traffic). Crashes then mostly come from other vehicles' manoeuvres and hard braking.
    """

    def __init__(self, kind: str, rng: np.random.Generator, seconds: float, ego: Any) -> None:
        self.kind, self.rng = kind, rng
        self.speeds = np.asarray(getattr(ego, "target_speeds", [ego.target_speed]), float)
        self.cruise = float(ego.target_speed)
        self.events: list[tuple[float, str, float, float]] = []  # (t, kind, a, duration)
        t = rng.uniform(2.0, 5.0)
        while kind == "scripted" and t < seconds:
            event = str(rng.choice(_SCRIPT_EVENTS, p=_SCRIPT_EVENT_P))
            if event == "hard_brake":
                self.events.append((t, event, rng.uniform(-6.0, -4.0), rng.uniform(1.0, 2.5)))
            elif event == "stop":
                self.events.append((t, event, -3.0, rng.uniform(4.0, 10.0)))
            else:
                self.events.append((t, event, 0.0, 0.0))
            t += rng.uniform(4.0, 9.0) + (12.0 if event == "stop" else 0.0)
        self._next = 0
        self.mode, self._until, self._accel, self._hold = "cruise", 0.0, 0.0, 0.0

    def _wish(self, t: float) -> str:
        if self.kind == "random":
            names = ("lane_left", "idle", "lane_right", "faster", "slower")
            return names[int(self.rng.choice(5, p=_RANDOM_ACTION_P))]
        wish = "idle"
        while self._next < len(self.events) and self.events[self._next][0] <= t + 1e-9:
            _, wish, self._accel, duration = self.events[self._next]
            self._next += 1
            self._until, self._hold = t + duration, duration
        return wish

    def action(self, t: float, ego: Any) -> int:
        """The meta-action for the env at policy time ``t`` (IDLE, LANE_LEFT or LANE_RIGHT)."""
        wish = self._wish(t)
        if self.mode != "cruise":
            return _IDLE  # one manoeuvre at a time
        if wish in ("faster", "slower"):
            k = int(np.argmin(np.abs(self.speeds - self.cruise))) + (1 if wish == "faster" else -1)
            self.cruise = float(self.speeds[int(np.clip(k, 0, len(self.speeds) - 1))])
        elif wish in ("hard_brake", "stop"):
            self.mode = "brake" if wish == "hard_brake" else "stop"
        elif wish in ("lane_left", "lane_right"):
            _, _, lane = ego.lane_index
            side = -1 if wish == "lane_left" else 1  # highway-env numbers lanes left to right
            target = (ego.lane_index[0], ego.lane_index[1], lane + side)
            lanes = len(ego.road.network.graph[target[0]][target[1]])
            if 0 <= lane + side < lanes and _gap_is_free(ego, target):
                return _LEFT if side < 0 else _RIGHT
        return _IDLE

    def after_step(self, t: float, ego: Any) -> None:
        """Set the ego's target speed for the next simulation step."""
        gain = float(ego.KP_A)  # the speed controller: a = KP_A (target - speed)
        speed = float(ego.speed)
        accel = float(np.clip(gain * (self.cruise - speed), _BRAKE_MS2, _RESUME_MS2))
        if self.mode == "brake":
            accel = self._accel
            if t >= self._until:
                self.mode = "resume"
        elif self.mode == "stop":
            accel = self._accel
            if speed <= 0.05:
                self.mode, self._until = "hold", t + self._hold
        elif self.mode == "hold":
            accel = -gain * speed
            if t >= self._until:
                self.mode = "resume"
        if self.mode == "resume":
            accel = min(_RESUME_MS2, gain * (self.cruise - speed))
            if speed >= self.cruise - 0.1:
                self.mode = "cruise"
        front, _ = ego.road.neighbour_vehicles(ego, ego.lane_index)
        if front is not None:  # IDM's interaction term: keep the headway, brake at most 6 m/s²
            gap = max(ego.lane_distance_to(front) - (ego.LENGTH + front.LENGTH) / 2, 0.5)
            closing = speed - float(front.speed)
            wanted = 5.0 + _HEADWAY_S * speed + speed * closing / (2 * math.sqrt(3.0 * 5.0))
            if wanted > 0:
                accel = min(accel, max(_RESUME_MS2 * (1 - (wanted / gap) ** 2), -6.0))
        ego.target_speed = max(speed + accel / gain, 0.0)


def _gap_is_free(ego: Any, lane_index: tuple) -> bool:
    """No vehicle within a safe distance ahead or behind in ``lane_index``."""
    front, rear = ego.road.neighbour_vehicles(ego, lane_index)
    for other, ahead in ((front, True), (rear, False)):
        if other is None:
            continue
        gap = abs(ego.lane_distance_to(other)) - (ego.LENGTH + other.LENGTH) / 2
        closing = (ego.speed - other.speed) if ahead else (other.speed - ego.speed)
        if gap < 8.0 + max(closing, 0.0) * 2.0:
            return False
    return True


def make_env(env_id: str, sim_hz: int, seconds: float) -> ScenarioRandomization:
    """``env_id`` at ``sim_hz``, a 1 Hz policy, long enough for ``seconds``, randomised."""
    import highway_env  # noqa: F401  (registers the ids)

    config = {"simulation_frequency": sim_hz, "policy_frequency": 1, "duration": seconds + 10}
    return ScenarioRandomization(gym.make(env_id, config=config))


def make_idm_ego(env: gym.Env) -> Any:
    from highway_env.vehicle.behavior import IDMVehicle

    base = env.unwrapped
    ego = IDMVehicle.create_from(base.vehicle)
    base.road.vehicles[base.road.vehicles.index(base.vehicle)] = ego
    base.controlled_vehicles[0] = ego  # road.act() then drives it like every other vehicle
    return ego


def _step_watcher(
    config: DriveConfig,
    states: list[tuple[float, ...]],
    status: dict[str, Any],
    script: _Driver | None,
    on_state: Callable[[gym.Env, int], None] | None,
    env: gym.Env,
) -> Callable[[Any, float], None]:
    """What runs after every simulation step: the ego's state appended to ``states``, the
    script told, ``status`` updated (a crash ends the clip after the aftermath, rounded up
    to whole segments; leaving the road stops it at the last whole segment) and
    ``on_state`` called for a state inside the clip."""
    dt = 1.0 / config.sim_hz

    def after_step(sim_env: Any, step_dt: float) -> None:
        k = len(states)
        t = k * dt
        v = sim_env.vehicle
        states.append((t, *map(float, v.position), float(v.heading), float(v.speed)))
        if script is not None:
            script.after_step(t, v)
        if v.crashed and status["crash_s"] is None:
            status["crash_s"], status["reason"] = t, "crash"
            seg = config.segment_s
            cut = seg * math.ceil((t + config.crash_aftermath_s) / seg - 1e-9)
            status["end_s"] = min(status["end_s"], cut)
        if not v.on_road and not status["stop"]:
            status["reason"], status["stop"] = "off road", True
            status["end_s"] = min(
                status["end_s"], config.segment_s * math.floor(t / config.segment_s)
            )
        if on_state is not None and t < status["end_s"] - 1e-9 and not status["stop"]:
            on_state(env, k)

    return after_step


def _track(states: list[tuple[float, ...]], dynamics: np.ndarray) -> Track:
    """The :class:`Track` of ``(t, x, y, heading, speed)`` states and each step's dynamics."""
    arr = np.array(states)
    return Track(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4], dynamics)


def drive(
    config: DriveConfig,
    on_state: Callable[[gym.Env, int], None] | None = None,
    env: ScenarioRandomization | None = None,
) -> Drive:
    """Simulate one drive (see the module docstring); ``env`` may be reused between drives.

    Raises:
        DriveError: the clip would be shorter than one segment.
    """
    own_env = env is None
    env = env or make_env(config.env_id, config.sim_hz, config.seconds)
    rng = np.random.default_rng([config.seed, 0xD21E])
    try:
        _, info = env.reset(seed=config.seed)
        base = env.unwrapped
        if config.ego == "idm":
            make_idm_ego(env)
        script = (
            None if config.ego == "idm" else _Driver(config.ego, rng, config.seconds, base.vehicle)
        )
        dt = 1.0 / config.sim_hz
        recorder = DynamicsRecorder(env)
        ego = base.vehicle
        states = [(0.0, *map(float, ego.position), float(ego.heading), float(ego.speed))]
        status = {"end_s": config.seconds, "reason": "complete", "crash_s": None, "stop": False}
        after_step = _step_watcher(config, states, status, script, on_state, env)
        hook = SimulationStepHook(env, after_step)
        if on_state is not None:
            on_state(env, 0)
        try:
            while len(states) - 1 < round(status["end_s"] * config.sim_hz) and not status["stop"]:
                t = (len(states) - 1) * dt
                action = _IDLE if script is None else script.action(t, base.vehicle)
                env.step(action)
        finally:
            hook.remove()
            recorder.close()
        duration_s = float(status["end_s"])
        if duration_s < config.segment_s - 1e-9:
            raise DriveError(
                f"the drive ended ({status['reason']}) at {len(states) * dt:.1f} s, before one "
                f"{config.segment_s:g} s segment"
            )
        k_end = int(round(duration_s * config.sim_hz))
        track = _track(states[: k_end + 1], recorder.samples[:k_end])
        return Drive(
            config=config,
            scenario=dict(info["scenario"]),
            track=track,
            duration_s=duration_s,
            end_reason=status["reason"],
            crash_s=status["crash_s"],
            events=[(e[0], e[1]) for e in script.events] if script else [],
        )
    finally:
        if own_env:
            env.close()


__all__ = [
    "EGO_KINDS",
    "Drive",
    "DriveConfig",
    "DriveError",
    "Segment",
    "crashed_by",
    "drive",
    "make_env",
    "make_idm_ego",
]
