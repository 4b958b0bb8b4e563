"""The "simulated volunteer": a complexity level 0..4 for each window of simulated driving.

BDD100K's labels came from people watching the videos (the paper's Table III); in the
simulator a documented rubric stands in for them. The volunteers watched the dashcam, so
the rubric judges what the dashcam shows, exactly: the simulator's ground truth of every
object the camera sees (the oracle's boxes, :class:`~envcomplex.sim.oracle.OracleDetector`:
visible extents, occluded objects removed) in the window's 12 keyframes, and whether the
ego has crashed. In each keyframe :func:`keyframe_view` measures

- ``traffic``: the objects in view, each box counted in proportion to its height up to one
  whole object at 1/36 of the image height (10 px at 360 px: a car nearer than about 75 m),
  so that a car growing out of the distance enters the count smoothly;
- ``coverage``: the share of the image their boxes cover (overlaps summed), which grows
  with the number of objects and, quadratically, with their nearness.

:func:`window_features` reduces a window of keyframes to four numbers (the dataset maker
stores them per segment, so a dataset can be relabelled without driving it again):
``traffic`` and ``coverage`` averaged over the keyframes, ``approach``, the mean growth of
the coverage from one keyframe to the next where it grows (traffic closing in: the ego
catching up, a vehicle cutting in, braking ahead), and ``crashed``. The score is

    score = traffic / 3 + coverage / 0.03 + approach / 0.002 + 2 * crashed,

three terms of about the same spread on the shipped dataset (standard deviations 0.5, 1.0
and 1.8; ``approach`` has the long tail that makes the rare levels 3 and 4), and
:func:`score_to_level` cuts it at four thresholds. :func:`calibrate_thresholds` places them
so that the levels of a dataset follow the paper's Table II (32.8 / 44.8 / 18.6 / 3.2 /
0.5 %); the dataset maker calibrates on its own segments and records the thresholds.

Why these measurements (measured on the 7,833 segments of the shipped dataset):

- An earlier rubric scored the simulator's full state: gaps, time-to-collision, relative
  speeds, lane changes and hard braking of every vehicle in the field of view. Occluded
  vehicles, which no detector reports, and other vehicles' hard braking, which 3
  keyframes a second barely show, made up most of its variance; ComplexityNet reached
  77 % 5-fold accuracy on it.
- The network sees a keyframe only as a heat map at 128x72, which rounds every box out to
  whole cells of 5 px. Scored from those rounded boxes instead of the exact ones, a rubric
  built on per-keyframe extremes (the nearest vehicle's size, its largest growth) kept only
  77 % of its levels; this one, built on means over the keyframes, keeps 96.8 %. That is the
  ceiling of any classifier on heat maps, and why the rubric measures means.
- The weather and the light are not in the score, although the volunteers saw them: with
  the oracle detector (the boxes are the same by day and by night) a condition term could
  not be learnt at all; it made 29 % of the levels unpredictable. The condition still
  matters where it should: to a pixel detector, whose detections it degrades.
- The ego's own dynamics enter through what they do to the view (braking opens the
  coverage, catching up closes it) and through a crash; the network's dynamics branch
  sees them directly.

What this is not: people's judgement. The rubric rewards what it measures (objects in view,
their nearness, traffic closing in, crashes); it knows nothing of pedestrians, signs or road
works, which highway-env does not simulate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

TABLE_II_FREQUENCIES = (0.3284, 0.4483, 0.1859, 0.0323, 0.0052)  # paper, levels 0..4
# The thresholds of the shipped classifier's labels: calibrated to Table II on the 7,833
# segments of its dataset (`python -m envcomplex.sim.make_dataset --videos 786 --seed 0`,
# DIR/rubric.json). Other datasets calibrate their own; `python -m envcomplex.sim.rubric`
# calibrates on quick simulated windows.
DEFAULT_THRESHOLDS = (2.0008, 5.4237, 9.0623, 13.5495)

WHOLE_OBJECT_HEIGHT = 1 / 36  # of the image height: a box this tall counts as one object
TRAFFIC_UNIT = 3.0  # objects
COVERAGE_UNIT = 0.03  # share of the image
APPROACH_UNIT = 0.002  # share of the image per keyframe
CRASH_POINTS = 2.0


@dataclass(frozen=True)
class KeyframeView:
    """What the rubric measures in one keyframe (see the module docstring)."""

    traffic: float  # objects in view, counted by their height
    coverage: float  # share of the image their boxes cover


def keyframe_view(boxes: np.ndarray, image_size: tuple[int, int]) -> KeyframeView:
    """Measure one keyframe from the oracle's ``(N, 4)`` boxes ``[x1, y1, x2, y2]`` in the
    pixels of an image of ``image_size = (width, height)``."""
    width, height = image_size
    if width <= 0 or height <= 0:
        raise ValueError(f"image_size must be positive, got {image_size}")
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    w = np.clip(b[:, 2] - b[:, 0], 0, None)
    h = np.clip(b[:, 3] - b[:, 1], 0, None)
    return KeyframeView(
        traffic=float(np.clip(h / (height * WHOLE_OBJECT_HEIGHT), 0, 1).sum()),
        coverage=float((w * h).sum() / (width * height)),
    )


def window_features(views: Sequence[KeyframeView], crashed: bool) -> dict[str, float]:
    """The four numbers a window of keyframes is scored by (see the module docstring)."""
    if not views:
        raise ValueError("window_features needs at least one keyframe")
    coverage = np.array([v.coverage for v in views])
    growth = np.clip(np.diff(coverage), 0, None)
    return {
        "traffic": float(np.mean([v.traffic for v in views])),
        "coverage": float(coverage.mean()),
        "approach": float(growth.mean()) if len(growth) else 0.0,
        "crashed": float(bool(crashed)),
    }


FEATURE_NAMES = tuple(window_features([KeyframeView(0.0, 0.0)], False))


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
        f["traffic"] / TRAFFIC_UNIT
        + f["coverage"] / COVERAGE_UNIT
        + f["approach"] / APPROACH_UNIT
        + CRASH_POINTS * bool(f["crashed"])
    )


def window_score(views: Sequence[KeyframeView], crashed: bool) -> float:
    """The rubric's score of a window of keyframes (see the module docstring)."""
    return features_score(window_features(views, crashed))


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
    "KeyframeView",
    "calibrate_thresholds",
    "features_score",
    "keyframe_view",
    "score_to_level",
    "simulate_window_scores",
    "window_features",
    "window_score",
]


if __name__ == "__main__":
    main()
