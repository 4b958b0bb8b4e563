"""ROC AUC of a risk score, with intervals that resample whole episodes.

- :func:`first_full_step`, :func:`env_timing`: where an env's windows start.
- :func:`label_windows`: which windows of an episode are samples at a horizon, and their
  labels (a crash within the horizon after the window).
- :func:`roc_auc`: Mann-Whitney AUC, ties counting half, optionally weighted.
- :func:`bootstrap_aucs`: every score's AUC with an episode-bootstrap interval, and its
  paired difference to a reference score's (:class:`AucInterval`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

MIN_CRASH_EPISODES = 10  # a cell with fewer crashed episodes has an AUC not to be read


# -- windows and labels ---------------------------------------------------------------------


def first_full_step(window_s: float, policy_hz: float) -> int:
    """The first policy step whose window of ``window_s`` seconds is full (1-based)."""
    return math.ceil(window_s * policy_hz - 1e-9)


def env_timing(env: Any) -> tuple[float, float]:
    """A Complexity* env's ``(policy_hz, window_s)``: policy steps a second, and the seconds
    of traffic each complexity window covers."""
    return float(env.unwrapped.config["policy_frequency"]), float(env.get_wrapper_attr("window_s"))


def label_windows(
    n_steps: int, crash_step: int | None, first_step: int, horizon_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """The policy steps whose window is a sample at one horizon, and their labels.

    Args:
        n_steps: policy steps the episode lasted.
        crash_step: the policy step during which the ego crashed (1-based), None: never.
        first_step: the first step whose window is full.
        horizon_steps: the horizon in policy steps.

    Returns:
        ``(steps, labels)``: the window ending at ``steps[i]`` is positive when the crash
        comes within ``horizon_steps`` after it.
    """
    if horizon_steps < 1 or first_step < 1:
        raise ValueError(
            f"horizon_steps and first_step must be >= 1, got {horizon_steps}, {first_step}"
        )
    if crash_step is not None and not 1 <= crash_step <= n_steps:
        raise ValueError(f"crash_step must be in 1..{n_steps}, got {crash_step}")
    if crash_step is None:
        last = n_steps - horizon_steps  # later windows' futures were not seen
    else:
        last = crash_step - 1  # the window ending at the crash step holds the crash
    steps = np.arange(first_step, last + 1)
    if crash_step is None:
        return steps, np.zeros(len(steps), bool)
    return steps, crash_step - steps <= horizon_steps


# -- ROC AUC and its bootstrap ----------------------------------------------------------------


def _auc_of_ranks(ranks: np.ndarray, labels: np.ndarray, weights: np.ndarray, n: int) -> float:
    pos = np.bincount(ranks, weights * labels, minlength=n)
    neg = np.bincount(ranks, weights * ~labels, minlength=n)
    n_pos, n_neg = pos.sum(), neg.sum()
    if n_pos <= 0 or n_neg <= 0:
        return math.nan
    below = np.cumsum(neg) - neg  # negatives scored lower than each distinct score
    return float((pos * (below + 0.5 * neg)).sum() / (n_pos * n_neg))


def roc_auc(
    scores: Sequence[float], labels: Sequence[bool], weights: Sequence[float] | None = None
) -> float:
    """P(a positive scores higher than a negative), ties counting half (Mann-Whitney U).

    ``weights`` count each sample that many times (the bootstrap's resampled episodes);
    NaN when there are no positives or no negatives.
    """
    s = np.asarray(scores, np.float64)
    y = np.asarray(labels, bool)
    w = np.ones(len(s)) if weights is None else np.asarray(weights, np.float64)
    if s.shape != y.shape or s.shape != w.shape or s.ndim != 1:
        raise ValueError(
            f"scores, labels and weights must be equal 1-d, got {s.shape}, {y.shape}, {w.shape}"
        )
    if np.isnan(s).any():
        raise ValueError("scores must not be NaN")
    unique, ranks = np.unique(s, return_inverse=True)
    return _auc_of_ranks(ranks, y, w, len(unique))


@dataclass(frozen=True)
class AucInterval:
    """A ROC AUC with its episode-bootstrap interval and what it was counted on."""

    auc: float
    low: float
    high: float
    n_pos: int  # positive windows
    n_neg: int  # negative windows
    n_episodes: int
    n_crash_episodes: int  # episodes with a positive window: the independent positives
    n_boot: int  # replicates with both classes (the others have no AUC)
    level: float = 0.95
    diff: float = math.nan  # this AUC less the reference score's, on the same windows
    diff_low: float = math.nan  # and its interval, from the same replicates
    diff_high: float = math.nan

    @property
    def readable(self) -> bool:
        """Whether there are enough crashed episodes for the AUC to mean something."""
        return self.n_crash_episodes >= MIN_CRASH_EPISODES

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "readable": self.readable}


def bootstrap_aucs(
    scores: Mapping[str, Sequence[float]],
    labels: Sequence[bool],
    episodes: Sequence[int],
    n_boot: int = 2000,
    level: float = 0.95,
    seed: int = 0,
    reference: str | None = None,
) -> dict[str, AucInterval]:
    """The AUC of every score, with percentile intervals from resampling whole episodes.

    Every score is resampled with the same replicates, so their intervals are comparable,
    and each score's difference to the ``reference`` score's AUC is a paired one.

    Args:
        scores: name -> one score per window.
        labels: each window's label.
        episodes: each window's episode id (the unit that is resampled).
        n_boot: bootstrap replicates.
        level: the intervals' confidence level.
        seed: seed of the resampling.
        reference: a score of ``scores`` whose AUC every other is compared with.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if reference is not None and reference not in scores:
        raise ValueError(f"reference must be one of the scores {sorted(scores)}, got {reference!r}")
    y = np.asarray(labels, bool)
    groups, group_of = np.unique(np.asarray(episodes), return_inverse=True)
    n_crash = len(np.unique(group_of[y]))
    rng = np.random.default_rng(seed)
    counts = (
        np.stack(
            [
                np.bincount(rng.integers(0, len(groups), len(groups)), minlength=len(groups))
                for _ in range(n_boot)
            ]
        )
        if len(groups)
        else np.zeros((0, 0), int)
    )
    alpha = (1 - level) / 2
    out, replicates = {}, {}
    for name, values in scores.items():
        auc = roc_auc(values, y)
        unique, ranks = np.unique(np.asarray(values, np.float64), return_inverse=True)
        boot = np.array(
            [_auc_of_ranks(ranks, y, c[group_of].astype(float), len(unique)) for c in counts]
        )
        replicates[name] = boot
        boot = boot[np.isfinite(boot)]
        low, high = np.quantile(boot, [alpha, 1 - alpha]) if len(boot) else (math.nan, math.nan)
        out[name] = AucInterval(
            auc,
            float(low),
            float(high),
            int(y.sum()),
            int((~y).sum()),
            len(groups),
            n_crash,
            len(boot),
            level,
        )
    if reference is not None:
        for name, a in out.items():
            d = replicates[name] - replicates[reference]
            d = d[np.isfinite(d)]
            low, high = np.quantile(d, [alpha, 1 - alpha]) if len(d) else (math.nan, math.nan)
            diff = a.auc - out[reference].auc
            out[name] = replace(a, diff=diff, diff_low=float(low), diff_high=float(high))
    return out


__all__ = [
    "MIN_CRASH_EPISODES",
    "AucInterval",
    "bootstrap_aucs",
    "env_timing",
    "first_full_step",
    "label_windows",
    "roc_auc",
]
