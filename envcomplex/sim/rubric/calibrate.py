"""Calibrate the rubric's thresholds on simulated driving: ``python -m envcomplex.sim.rubric``.

:func:`simulate_window_scores` drives randomised highway-env episodes under
:class:`~envcomplex.wrappers.ComplexityObservation` (no classifier: the rubric alone) and
collects the rubric's score of every 4 s window; the command calibrates thresholds to the
paper's Table II on them and prints the thresholds and the level shares. It sits above the
wrapper, so the rubric itself imports no env code.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from envcomplex.cli import ArgumentParser, at_least, check_env_id
from envcomplex.sim.rubric import calibrate_thresholds, score_to_level


def simulate_window_scores(
    n_windows: int, seed: int = 0, env_id: str = "highway-fast-v0", window_s: float = 4.0
) -> np.ndarray:
    """Scores of ``n_windows`` windows of randomised driving, for calibration.

    Each episode (scenario seed = episode number, from ``seed`` on) runs under
    :class:`~envcomplex.wrappers.ComplexityObservation` without a classifier (the rubric
    alone), driven either by highway-env's IDM model (60 %) or by a mostly idle random
    policy (40 %); after every ``window_s`` of driving the rubric's score of the window just
    driven (``info["complexity_true_score"]``) is taken.
    """
    import highway_env  # noqa: F401

    from envcomplex.sim.drive import make_idm_ego
    from envcomplex.sim.scenario import ScenarioRandomization
    from envcomplex.wrappers import ComplexityObservation

    rng = np.random.default_rng(seed)
    env = ComplexityObservation(
        ScenarioRandomization(gym.make(env_id)), classifier=None, window_s=window_s
    )
    per_window = max(int(round(window_s * env.unwrapped.config["policy_frequency"])), 1)
    scores: list[float] = []
    episode = seed
    while len(scores) < n_windows:
        env.reset(seed=episode)
        episode += 1
        idm = rng.random() < 0.6
        if idm:  # road.act() then drives the ego like every other vehicle
            make_idm_ego(env)
        steps, done = 0, False
        while not done and len(scores) < n_windows:
            action = 1 if idm else int(rng.choice(5, p=[0.03, 0.85, 0.03, 0.06, 0.03]))
            _, _, terminated, truncated, info = env.step(action)
            steps += 1
            done = terminated or truncated
            if steps % per_window == 0:
                scores.append(info["complexity_true_score"])
    env.close()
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
