"""Statistics a reviewer accepts for RL comparisons: bootstrap intervals and paired tests.

Training seeds are the unit of replication: episodes of one trained agent are correlated,
so intervals come from a two-level (hierarchical) bootstrap that resamples seeds and then
episodes within each seed. Differences between variants are paired by (seed, evaluation
scenario): every variant is trained with the same seeds and evaluated on the same
held-out scenario seeds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np


@dataclass(frozen=True)
class Interval:
    """A mean with a bootstrap confidence interval."""

    mean: float
    low: float
    high: float
    n_seeds: int
    n_values: int
    level: float = 0.95

    def excludes_zero(self) -> bool:
        return self.low > 0 or self.high < 0

    def to_dict(self) -> dict[str, float | int]:
        return {
            "mean": self.mean,
            "ci_low": self.low,
            "ci_high": self.high,
            "n_seeds": self.n_seeds,
            "n_values": self.n_values,
            "level": self.level,
        }

    def __str__(self) -> str:
        return f"{self.mean:.3f} [{self.low:.3f}, {self.high:.3f}]"


def _groups(values_by_seed: Sequence[Sequence[float]]) -> list[np.ndarray]:
    groups = [np.asarray(v, dtype=np.float64) for v in values_by_seed]
    groups = [g[np.isfinite(g)] for g in groups]
    return [g for g in groups if len(g)]


def bootstrap_ci(
    values_by_seed: Sequence[Sequence[float]],
    level: float = 0.95,
    n_boot: int = 4000,
    seed: int = 0,
) -> Interval:
    """Mean of all values and its hierarchical-bootstrap percentile interval.

    Args:
        values_by_seed: one sequence of per-episode values for each training seed. NaNs
            are dropped; seeds with no values are ignored.
        level: confidence level of the interval.
        n_boot: bootstrap replicates.
        seed: seed of the resampling, so the same data give the same interval.

    Returns:
        An :class:`Interval`; NaN bounds when there are no values. With one seed only the
        episodes are resampled, which understates the uncertainty: report the seed count.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    groups = _groups(values_by_seed)
    n_values = sum(len(g) for g in groups)
    if not groups:
        return Interval(math.nan, math.nan, math.nan, 0, 0, level)
    mean = float(np.mean(np.concatenate(groups)))
    rng = np.random.default_rng(seed)
    means = np.empty(n_boot)
    for b in range(n_boot):
        picked = rng.integers(0, len(groups), len(groups)) if len(groups) > 1 else [0]
        sample = [groups[k][rng.integers(0, len(groups[k]), len(groups[k]))] for k in picked]
        means[b] = np.mean(np.concatenate(sample))
    alpha = (1 - level) / 2
    low, high = np.quantile(means, [alpha, 1 - alpha])
    return Interval(mean, float(low), float(high), len(groups), n_values, level)


def sign_flip_p_value(
    seed_differences: Sequence[float], n_perm: int = 20000, seed: int = 0
) -> float:
    """Two-sided p-value of a paired sign-flip (permutation) test on per-seed differences.

    Under the null hypothesis that the variants do not differ, each seed's mean difference
    is as likely to be negative as positive. Exact for up to 16 seeds, Monte Carlo above.
    """
    d = np.asarray([v for v in seed_differences if np.isfinite(v)], dtype=np.float64)
    if len(d) == 0:
        return math.nan
    observed = abs(d.mean())
    if len(d) <= 16:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=len(d))))
    else:
        signs = np.random.default_rng(seed).choice((1.0, -1.0), size=(n_perm, len(d)))
    flipped = np.abs((signs * d).mean(axis=1))
    return float(np.mean(flipped >= observed - 1e-12))


def smallest_sign_flip_p(n_seeds: int) -> float:
    """The smallest two-sided p-value the exact sign-flip test can give with ``n_seeds``
    paired seeds (all differences of one sign): ``2 / 2**n``, 0.0625 for 5 seeds."""
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be >= 1, got {n_seeds}")
    return min(1.0, 2.0 / 2**n_seeds)


def detectable_difference(interval: Interval, power: float = 0.8) -> float:
    """The smallest true difference that a study as noisy as ``interval`` would find with
    ``power``, two-sided at the interval's level (normal approximation: the interval's
    half-width gives the standard error, and the effect must clear it by ``z_power`` more
    standard errors). NaN when the interval is."""
    if not 0 < power < 1:
        raise ValueError(f"power must be in (0, 1), got {power}")
    z_level = NormalDist().inv_cdf(1 - (1 - interval.level) / 2)
    se = (interval.high - interval.low) / (2 * z_level)
    return float((z_level + NormalDist().inv_cdf(power)) * se)


__all__ = [
    "Interval",
    "bootstrap_ci",
    "detectable_difference",
    "sign_flip_p_value",
    "smallest_sign_flip_p",
]
