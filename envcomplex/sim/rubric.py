"""The "simulated volunteer": a complexity level 0..4 for each window of simulated driving.

BDD100K's labels came from people watching the videos (the paper's Table III); in the
simulator a documented rubric stands in for them, computed from the simulator's ground
truth rather than from pixels. The volunteers watched the dashcam, so the rubric judges
what the dashcam shows: every measurement is of the vehicles *in the camera's view*
(ahead, inside the field of view, half-angle 32° as a 1020 px focal length on a 1280 px
image, and within 80 m), plus the ego's own hard braking and crash, which the video's
motion shows. At every simulation step :class:`SceneObserver` measures, in the ego's frame:

- ``n_in_view``: vehicles in view;
- ``min_gap_m``: the bumper-to-bumper gap to the nearest vehicle in view in the ego's
  corridor (``|lateral offset| < 2.5 m``);
- ``min_ttc_s``: the smallest time-to-collision in that corridor (vehicles closing in);
- ``rel_speed``: the mean |longitudinal speed difference| of vehicles in view within 40 m;
- ``lane_changes``: lane changes of vehicles in view within 50 m since the previous step;
- ``hard_brake_s``: vehicle-seconds of hard braking (deceleration below -3 m/s²) of those
  vehicles and of the ego since the previous step (a time, not a count of steps, so that a
  5 Hz and a 15 Hz simulation of the same braking score the same);
- ``crashed``: the ego has collided.

:func:`window_features` reduces a window of steps to these seven numbers (means of counts
and speeds, worst cases of gaps and TTC, sums of events; the dataset maker stores them per
segment, so a dataset can be relabelled without driving again), and :func:`window_score`
turns them into one score,

    score =  mean(n_in_view) / 8
           + max(clip((20 m - gap) / 20 m, 0, 1))
           + max(clip((5 s - ttc) / 5 s, 0, 1))
           + 0.5 * mean(rel_speed) / (10 m/s)
           + 0.5 * min(lane changes, 4) / 2
           + 0.5 * min(hard braking, 2 s) / (1 s)
           + 2 * crashed,

and :func:`score_to_level` cuts it at four thresholds. :func:`calibrate_thresholds` places
them so that the levels of a dataset follow the paper's Table II (32.8 / 44.8 / 18.6 / 3.2 /
0.5 %); the dataset maker calibrates on its own windows and records the thresholds.

The weather and the light are not in the score, although the volunteers saw them: the
paper's network perceives a scene only through its detections' heat map and the ego's
dynamics, so with the oracle detector (the boxes are the same by day and by night) a
condition term could not be learnt at all. Measured on the first 700 segments of the
shipped dataset, a condition term of 0.4 (rain) and 0.6 (night) made 29 % of the levels
unpredictable from everything else (a 71 % ceiling on accuracy). The condition still
matters where it should: to a pixel detector, whose detections it degrades.

What this is not: people's judgement. The rubric rewards what it measures (traffic, gaps,
closing speeds, manoeuvres, crashes); it knows nothing of pedestrians, signs or road
works, which highway-env does not simulate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

TABLE_II_FREQUENCIES = (0.3284, 0.4483, 0.1859, 0.0323, 0.0052)  # paper, levels 0..4
# The thresholds of the shipped classifier's labels: calibrated to Table II on the 7,833
# segments of its dataset (`python -m envcomplex.sim.make_dataset --videos 786 --seed 0`,
# DIR/rubric.json), which gave 32.85 / 44.82 / 18.59 / 3.23 / 0.51 %. Other datasets
# calibrate their own; `python -m envcomplex.sim.rubric` calibrates on quick simulated windows.
DEFAULT_THRESHOLDS = (0.4284, 0.8175, 2.1452, 3.4683)

VIEW_HALF_ANGLE_RAD = math.atan(640 / 1020)  # about 32°
VIEW_RANGE_M = 80.0
CORRIDOR_HALF_WIDTH_M = 2.5
NEAR_M = 40.0
EVENT_RANGE_M = 50.0
HARD_BRAKE_MS2 = -3.0
MAX_TTC_S = 100.0  # what window_features reports when nothing closes in


@dataclass(frozen=True)
class SceneFrame:
    """What the rubric measures at one simulation step."""

    n_in_view: int
    min_gap_m: float
    min_ttc_s: float
    rel_speed: float  # [m/s]
    lane_changes: int
    hard_brake_s: float  # [vehicle-s]
    crashed: bool

    def to_dict(self) -> dict:
        return asdict(self)


class SceneObserver:
    """Measures :class:`SceneFrame` s step by step; remembers each vehicle's last lane and
    speed to count lane changes and hard braking. Call :meth:`reset` at every episode."""

    def __init__(self) -> None:
        self._last: dict[int, tuple[tuple, float]] = {}

    def reset(self) -> None:
        self._last.clear()

    def observe(self, env: gym.Env, dt: float) -> SceneFrame:
        """Measure the scene of ``env`` now; ``dt`` [s] is the time since the last call."""
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        base = env.unwrapped
        ego = base.vehicle
        others = [v for v in base.road.vehicles if v is not ego]
        lane_changes = hard_brakes = 0  # hard_brakes: vehicles braking hard now
        last = self._last.get(id(ego))
        if last is not None and (ego.speed - last[1]) / dt < HARD_BRAKE_MS2:
            hard_brakes += 1
        memory = {id(ego): (tuple(ego.lane_index), float(ego.speed))}
        if not others:
            self._last = memory
            return SceneFrame(0, math.inf, math.inf, 0.0, 0, hard_brakes * dt, bool(ego.crashed))
        c, s = math.cos(ego.heading), math.sin(ego.heading)
        positions = np.array([v.position for v in others]) - ego.position
        dx = positions[:, 0] * c + positions[:, 1] * s  # (N,) ahead of the ego [m]
        dy = -positions[:, 0] * s + positions[:, 1] * c  # (N,) to its left [m]
        headings = np.array([v.heading for v in others])
        speeds = np.array([v.speed for v in others])
        v_long = speeds * np.cos(headings - ego.heading)  # (N,) along the ego's heading
        distance = np.hypot(dx, dy)
        in_view = (
            (dx > 0) & (dx <= VIEW_RANGE_M) & (np.abs(dy) <= dx * math.tan(VIEW_HALF_ANGLE_RAD) + 1)
        )
        corridor = in_view & (np.abs(dy) < CORRIDOR_HALF_WIDTH_M)
        lengths = np.array([v.LENGTH for v in others])
        gap = dx - (lengths + ego.LENGTH) / 2
        closing = ego.speed - v_long  # [m/s], positive when the ego closes in
        ttc = np.where(
            corridor & (closing > 0.1), np.maximum(gap, 0) / np.maximum(closing, 0.1), np.inf
        )
        near = in_view & (distance < NEAR_M)
        seen = (in_view & (distance < EVENT_RANGE_M)).tolist()
        for v, watched in zip(others, seen):
            lane, speed = tuple(v.lane_index), float(v.speed)
            previous = self._last.get(id(v))
            if previous is not None and watched:
                before = previous[0]
                lane_changes += int(before[:2] == lane[:2] and before[2] != lane[2])
                hard_brakes += int((speed - previous[1]) / dt < HARD_BRAKE_MS2)
            memory[id(v)] = (lane, speed)
        self._last = memory
        return SceneFrame(
            n_in_view=int(in_view.sum()),
            min_gap_m=float(gap[corridor].min()) if corridor.any() else math.inf,
            min_ttc_s=float(ttc.min()),
            rel_speed=float(np.abs(v_long[near] - ego.speed).mean()) if near.any() else 0.0,
            lane_changes=lane_changes,
            hard_brake_s=hard_brakes * dt,
            crashed=bool(ego.crashed),
        )


def window_features(frames: Sequence[SceneFrame]) -> dict[str, float]:
    """The seven numbers a window of frames is scored by (see the module docstring); all
    finite (no vehicle in the corridor: the gap is the view's range and the TTC 100 s),
    so they can be stored as JSON."""
    if not frames:
        raise ValueError("window_features needs at least one frame")
    return {
        "n_in_view": float(np.mean([f.n_in_view for f in frames])),
        "min_gap_m": float(min(min(f.min_gap_m for f in frames), VIEW_RANGE_M)),
        "min_ttc_s": float(min(min(f.min_ttc_s for f in frames), MAX_TTC_S)),
        "rel_speed": float(np.mean([f.rel_speed for f in frames])),
        "lane_changes": float(sum(f.lane_changes for f in frames)),
        "hard_brake_s": float(sum(f.hard_brake_s for f in frames)),
        "crashed": float(any(f.crashed for f in frames)),
    }


FEATURE_NAMES = tuple(window_features([SceneFrame(0, 0.0, 0.0, 0.0, 0, 0.0, False)]))


def features_score(features: Mapping[str, float]) -> float:
    """The rubric's score of a window's :func:`window_features`.

    Raises:
        ValueError: a feature is missing.
    """
    missing = [k for k in FEATURE_NAMES if k not in features]
    if missing:
        raise ValueError(f"rubric features miss {missing}")
    f = features
    return float(
        f["n_in_view"] / 8
        + np.clip((20.0 - f["min_gap_m"]) / 20.0, 0, 1)
        + np.clip((5.0 - f["min_ttc_s"]) / 5.0, 0, 1)
        + 0.5 * f["rel_speed"] / 10.0
        + 0.5 * min(f["lane_changes"], 4) / 2
        + 0.5 * min(f["hard_brake_s"], 2.0)
        + 2.0 * bool(f["crashed"])
    )


def window_score(frames: Sequence[SceneFrame]) -> float:
    """The rubric's score of a window of frames (see the module docstring)."""
    return features_score(window_features(frames))


def score_to_level(score: float, thresholds: Sequence[float] = DEFAULT_THRESHOLDS) -> int:
    """Level 0..4: the number of thresholds the score reaches."""
    t = np.asarray(thresholds, dtype=float)
    if t.shape != (4,) or not np.all(np.diff(t) > 0):
        raise ValueError(f"thresholds must be 4 increasing values, got {list(thresholds)}")
    if not math.isfinite(score):
        raise ValueError(f"score must be finite, got {score}")
    return int(np.searchsorted(t, score, side="right"))


def calibrate_thresholds(
    scores: Sequence[float], frequencies: Sequence[float] = TABLE_II_FREQUENCIES
) -> tuple[float, float, float, float]:
    """Thresholds that split ``scores`` into levels with the given ``frequencies``.

    Each threshold is the quantile at the cumulative frequency of the levels below it, so
    ``score_to_level`` then reproduces the frequencies up to ties.
    """
    s = np.asarray(scores, dtype=float)
    p = np.asarray(frequencies, dtype=float)
    if s.ndim != 1 or len(s) < 20 or not np.isfinite(s).all():
        raise ValueError(f"need at least 20 finite scores to calibrate, got {s.shape}")
    if p.shape != (5,) or (p <= 0).any() or not math.isclose(p.sum(), 1.0, abs_tol=1e-3):
        raise ValueError(f"frequencies must be 5 positive shares summing to 1, got {list(p)}")
    cuts = np.quantile(s, np.cumsum(p)[:4])
    for k in range(1, 4):  # ties in the scores: keep the thresholds strictly increasing
        cuts[k] = max(cuts[k], np.nextafter(cuts[k - 1], math.inf))
    return tuple(float(c) for c in cuts)  # type: ignore[return-value]


def simulate_window_scores(
    n_windows: int, seed: int = 0, env_id: str = "highway-fast-v0", window_s: float = 4.0
) -> np.ndarray:
    """Scores of ``n_windows`` windows of randomised driving, for calibration.

    Each episode (scenario seed = episode number, from ``seed`` on) is driven either by
    highway-env's IDM model (60 %) or by a mostly idle random policy (40 %), one simulation
    step per policy step, and cut into windows of ``window_s``.
    """
    import highway_env  # noqa: F401
    from highway_env.vehicle.behavior import IDMVehicle

    from envcomplex.sim.scenario import ScenarioRandomization

    rng = np.random.default_rng(seed)
    env = ScenarioRandomization(gym.make(env_id))
    sim_hz = env.unwrapped.config["simulation_frequency"]
    env.unwrapped.configure({"policy_frequency": sim_hz})  # one simulation step per step
    per_window = max(int(round(window_s * sim_hz)), 1)
    observer, scores, episode = SceneObserver(), [], seed
    while len(scores) < n_windows:
        _, info = env.reset(seed=episode)
        episode += 1
        observer.reset()
        base = env.unwrapped
        idm = rng.random() < 0.6
        if idm:  # road.act() then drives the ego like every other vehicle
            ego = IDMVehicle.create_from(base.vehicle)
            base.road.vehicles[base.road.vehicles.index(base.vehicle)] = ego
            base.controlled_vehicles[0] = ego
        frames, done = [], False
        while not done and len(scores) < n_windows:
            action = 1 if idm else int(rng.choice(5, p=[0.03, 0.85, 0.03, 0.06, 0.03]))
            _, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            frames.append(observer.observe(env, 1.0 / sim_hz))
            if len(frames) == per_window or done:
                scores.append(window_score(frames))
                frames = []
    env.close()
    return np.asarray(scores)


def main(argv: list[str] | None = None) -> None:
    import argparse

    from tqdm import tqdm

    p = argparse.ArgumentParser(
        prog="python -m envcomplex.sim.rubric",
        description="Calibrate the rubric's thresholds to Table II on simulated windows.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--windows", type=int, default=1500, help="4 s windows to simulate")
    p.add_argument("--seed", type=int, default=0, help="first scenario seed")
    p.add_argument("--env", default="highway-fast-v0", help="highway-env id")
    args = p.parse_args(argv)
    with tqdm(total=1, desc="simulating", bar_format="{desc}: {elapsed}") as bar:
        scores = simulate_window_scores(args.windows, args.seed, args.env)
        bar.update()
    thresholds = calibrate_thresholds(scores)
    shares = np.bincount([score_to_level(x, thresholds) for x in scores], minlength=5)
    print("thresholds:", ", ".join(f"{t:.2f}" for t in thresholds))
    print("level shares:", ", ".join(f"{v / len(scores):.4f}" for v in shares))


__all__ = [
    "DEFAULT_THRESHOLDS",
    "FEATURE_NAMES",
    "TABLE_II_FREQUENCIES",
    "SceneFrame",
    "SceneObserver",
    "calibrate_thresholds",
    "features_score",
    "score_to_level",
    "simulate_window_scores",
    "window_features",
    "window_score",
]


if __name__ == "__main__":
    main()
