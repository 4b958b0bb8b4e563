"""Tests of envcomplex.stats: hierarchical bootstrap and the sign-flip test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envcomplex.stats import bootstrap_ci, sign_flip_p_value


def test_mean_and_interval_of_known_data() -> None:
    rng = np.random.default_rng(0)
    groups = [rng.normal(5.0, 1.0, 50) for _ in range(6)]
    ci = bootstrap_ci(groups)
    assert ci.mean == pytest.approx(np.concatenate(groups).mean())
    assert ci.low < ci.mean < ci.high
    assert ci.low > 4.5 and ci.high < 5.5
    assert (ci.n_seeds, ci.n_values) == (6, 300)
    assert bootstrap_ci(groups) == ci  # same data, same seed: same interval


def test_constant_data_give_a_point_interval() -> None:
    ci = bootstrap_ci([[2.0, 2.0], [2.0]])
    assert (ci.mean, ci.low, ci.high) == (2.0, 2.0, 2.0)
    assert ci.excludes_zero()


def test_seed_level_spread_widens_the_interval() -> None:
    # Same episodes, but seeds that disagree: the hierarchical interval must be wider.
    agree = [[0.9, 1.0, 1.1]] * 4
    disagree = [[0.9, 1.0, 1.1], [2.9, 3.0, 3.1], [-1.1, -1.0, -0.9], [0.9, 1.0, 1.1]]
    a, d = bootstrap_ci(agree), bootstrap_ci(disagree)
    assert (d.high - d.low) > 5 * (a.high - a.low)


def test_nan_values_and_empty_seeds_are_dropped() -> None:
    ci = bootstrap_ci([[1.0, math.nan], [], [3.0]])
    assert (ci.mean, ci.n_seeds, ci.n_values) == (2.0, 2, 2)
    empty = bootstrap_ci([[], [math.nan]])
    assert math.isnan(empty.mean) and empty.n_seeds == 0


def test_bad_level() -> None:
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci([[1.0]], level=1.5)


def test_sign_flip_exact_values() -> None:
    assert sign_flip_p_value([1.0, 1.0, 1.0, 1.0]) == pytest.approx(2 / 16)
    assert sign_flip_p_value([1.0, -1.0]) == pytest.approx(1.0)
    assert sign_flip_p_value([2.0, 2.0]) == pytest.approx(0.5)  # 2 seeds can never reach 0.05
    assert math.isnan(sign_flip_p_value([]))


def test_sign_flip_monte_carlo_for_many_seeds() -> None:
    p = sign_flip_p_value(np.full(20, 0.5) + np.random.default_rng(0).normal(0, 0.1, 20))
    assert p < 0.001


def test_smallest_sign_flip_p_and_detectable_difference() -> None:
    from envcomplex.stats import Interval, detectable_difference, smallest_sign_flip_p

    assert smallest_sign_flip_p(5) == 0.0625 and smallest_sign_flip_p(1) == 1.0
    # a 95 % interval of half-width 1.96 is one standard error: 1.96 + 0.84 of them
    got = detectable_difference(Interval(0.0, -1.96, 1.96, 5, 150))
    assert got == pytest.approx(1.96 + 0.8416, abs=1e-3)
    assert detectable_difference(Interval(0.0, -1.96, 1.96, 5, 150), power=0.5) == pytest.approx(
        1.96, abs=1e-3
    )
    with pytest.raises(ValueError, match="power"):
        detectable_difference(Interval(0.0, -1, 1, 5, 150), power=1.0)
