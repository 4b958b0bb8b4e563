"""Calibrate the rubric's thresholds on simulated driving: ``python -m envcomplex.sim.rubric``.

:func:`simulate_window_scores` drives randomised highway-env episodes and collects the
rubric's score of every 4 s window, measured as ``ComplexityObservation`` measures
``info["complexity_true_score"]`` (:class:`_WindowRubric`, from the same simulator parts:
the oracle's 640x360 boxes in keyframes taken on the simulation's clock); the command
calibrates thresholds to the paper's Table II on them and prints the thresholds and the
level shares. It imports nothing above the simulator.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from envcomplex.cli import ArgumentParser, at_least, check_env_id
from envcomplex.sim.detectors.oracle import OracleDetector
from envcomplex.sim.hooks import SimulationStepHook
from envcomplex.sim.rubric import RubricWindow, calibrate_thresholds, score_to_level

TRUTH_SIZE = (640, 360)  # [px] the frame the rubric's boxes are measured in
IDLE_POLICY = {"LANE_LEFT": 0.03, "IDLE": 0.85, "LANE_RIGHT": 0.03, "FASTER": 0.06, "SLOWER": 0.03}


class _WindowRubric:
    """The rubric's score of the last ``window_s`` of driving of ``env``.

    Keyframes are taken at ``keyframe_hz`` of simulated time from the reset on (the first at
    the reset), each the oracle's boxes at :data:`TRUTH_SIZE`; a window not yet full repeats
    its first keyframe, as the classifier pads. ``ComplexityObservation`` measures
    ``info["complexity_true"]`` the same way.
    """

    def __init__(self, env: gym.Env, keyframe_hz: float = 3.0, window_s: float = 4.0) -> None:
        self.env = env
        self.keyframe_hz = float(keyframe_hz)
        self._oracle = OracleDetector(*TRUTH_SIZE)
        self._window = RubricWindow(int(round(self.keyframe_hz * float(window_s))), TRUTH_SIZE)
        self._pending: list[Any] = []  # the oracle's snapshots not yet measured
        self._t_s = self._next_keyframe_s = 0.0
        self._hook = SimulationStepHook(env, self._after_simulation_step)

    def _after_simulation_step(self, env: Any, dt: float) -> None:
        self._t_s += dt
        while self._t_s >= self._next_keyframe_s - 1e-9:
            self._take_keyframe()

    def _take_keyframe(self) -> None:
        self._pending.append(self._oracle.snapshot(self.env))
        self._next_keyframe_s += 1.0 / self.keyframe_hz

    def reset(self, seed: int) -> None:
        """Reset ``env`` with ``seed`` and take the first keyframe."""
        self._window.clear()
        self._pending.clear()
        self._t_s, self._next_keyframe_s = 0.0, 0.0
        self.env.reset(seed=seed)
        self._take_keyframe()

    def score(self) -> float:
        """The rubric's score of the window that ends now."""
        snapshots, self._pending = self._pending, []
        self._window.extend(d.boxes for d in self._oracle.detect_snapshots(snapshots))
        return self._window.score(crashed=bool(self.env.unwrapped.vehicle.crashed))

    def close(self) -> None:
        self._hook.remove()
        self.env.close()


def simulate_window_scores(
    n_windows: int, seed: int = 0, env_id: str = "highway-fast-v0", window_s: float = 4.0
) -> np.ndarray:
    """Scores of ``n_windows`` windows of randomised driving, for calibration.

    Each episode (scenario seed = episode number, from ``seed`` on) is driven either by
    highway-env's IDM model (60 %) or by a mostly idle random policy (40 %,
    :data:`IDLE_POLICY`); after every ``window_s`` of driving the rubric's score of the
    window just driven is taken.
    """
    import highway_env  # noqa: F401

    from envcomplex.sim.drive import make_idm_ego
    from envcomplex.sim.scenario import ScenarioRandomization

    rng = np.random.default_rng(seed)
    rubric = _WindowRubric(ScenarioRandomization(gym.make(env_id)), window_s=window_s)
    env = rubric.env
    actions = env.unwrapped.action_type.actions_indexes
    idle_actions = [actions[name] for name in IDLE_POLICY]
    idle_p = list(IDLE_POLICY.values())
    per_window = max(int(round(window_s * env.unwrapped.config["policy_frequency"])), 1)
    scores: list[float] = []
    episode = seed
    while len(scores) < n_windows:
        rubric.reset(seed=episode)
        episode += 1
        idm = rng.random() < 0.6
        if idm:  # road.act() then drives the ego like every other vehicle
            make_idm_ego(env)
        steps, done = 0, False
        while not done and len(scores) < n_windows:
            action = actions["IDLE"] if idm else int(rng.choice(idle_actions, p=idle_p))
            _, _, terminated, truncated, _ = env.step(action)
            steps += 1
            done = terminated or truncated
            if steps % per_window == 0:
                scores.append(rubric.score())
    rubric.close()
    return np.asarray(scores)


def main(argv: list[str] | None = None) -> None:

    from tqdm import tqdm

    p = ArgumentParser(
        prog="python -m envcomplex.sim.rubric",
        description="Calibrate the rubric's thresholds to Table II on simulated windows.",
    )
    p.add_argument("--windows", type=at_least(20), default=1500, help="4 s windows to simulate")
    p.add_argument("--seed", type=int, default=0, help="first scenario seed")
    p.add_argument("--env", default="highway-fast-v0", help="highway-env id")
    args = p.parse_args(argv)
    check_env_id(args.env)
    with tqdm(total=1, desc="simulating", bar_format="{desc}: {elapsed}") as bar:
        scores = simulate_window_scores(args.windows, args.seed, args.env)
        bar.update()
    thresholds = calibrate_thresholds(scores)
    shares = np.bincount([score_to_level(x, thresholds) for x in scores], minlength=5)
    print("thresholds:", ", ".join(f"{t:.2f}" for t in thresholds))
    print("level shares:", ", ".join(f"{v / len(scores):.4f}" for v in shares))


__all__ = ["main", "simulate_window_scores"]
