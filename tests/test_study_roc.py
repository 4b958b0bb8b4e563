"""Tests of envcomplex.study.roc: ROC AUC, its episode bootstrap, and the labelled windows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envcomplex.study.roc import bootstrap_aucs, label_windows, roc_auc

# -- AUC ----------------------------------------------------------------------------------------


def test_auc_of_separated_reversed_and_tied_scores() -> None:
    labels = [0, 0, 1, 1]
    assert roc_auc([0.1, 0.2, 0.8, 0.9], labels) == 1.0
    assert roc_auc([0.9, 0.8, 0.2, 0.1], labels) == 0.0
    assert roc_auc([3, 3, 3, 3], labels) == 0.5
    # positives 1, 2 against negatives 0, 1: pairs 1-0, 2-0, 2-1 win, 1-1 ties: 3.5 / 4
    assert roc_auc([0, 1, 1, 2], labels) == pytest.approx(0.875)
    assert math.isnan(roc_auc([1, 2], [0, 0]))


def test_auc_agrees_with_sklearn_and_weights_count_as_copies() -> None:
    from sklearn.metrics import roc_auc_score

    rng = np.random.default_rng(0)
    scores = rng.integers(0, 6, 300).astype(float)  # many ties
    labels = rng.random(300) < 0.2 + 0.1 * scores
    assert roc_auc(scores, labels) == pytest.approx(roc_auc_score(labels, scores))
    copies = rng.integers(0, 4, 300)
    assert roc_auc(scores, labels, copies) == pytest.approx(
        roc_auc(np.repeat(scores, copies), np.repeat(labels, copies))
    )


def test_auc_rejects_nan_scores_and_unequal_lengths() -> None:
    with pytest.raises(ValueError, match="NaN"):
        roc_auc([0.1, math.nan], [0, 1])
    with pytest.raises(ValueError, match="equal"):
        roc_auc([0.1, 0.2, 0.3], [0, 1])


# -- the bootstrap resamples episodes -----------------------------------------------------------


def _episodes_data(n_episodes: int, shift: float, seed: int = 0):
    """Each episode: 5 negative windows ~ N(0, 1) and, in every third, 2 positive ones
    ~ N(shift, 1): the AUC is Phi(shift / sqrt 2)."""
    rng = np.random.default_rng(seed)
    scores, labels, episodes = [], [], []
    for e in range(n_episodes):
        n_pos = 2 if e % 3 == 0 else 0
        scores += list(rng.normal(0, 1, 5)) + list(rng.normal(shift, 1, n_pos))
        labels += [False] * 5 + [True] * n_pos
        episodes += [e] * (5 + n_pos)
    return np.array(scores), np.array(labels), np.array(episodes)


def test_bootstrap_covers_the_known_auc_and_counts_what_it_used() -> None:
    scores, labels, episodes = _episodes_data(300, shift=1.0)
    a = bootstrap_aucs({"s": scores}, labels, episodes, n_boot=500)["s"]
    expected = 0.5 * (1 + math.erf(1.0 / 2))  # Phi(1 / sqrt 2)
    assert a.low < expected < a.high
    assert a.low < a.auc < a.high and a.high - a.low < 0.1
    assert (a.n_pos, a.n_neg, a.n_episodes, a.n_crash_episodes) == (200, 1500, 300, 100)
    assert a.n_boot == 500 and a.readable


def test_bootstrap_of_separated_scores_is_one_and_of_few_crashes_not_readable() -> None:
    scores = np.array([0.0, 0.1, 0.9, 0.2, 0.3, 0.8])
    labels = np.array([0, 0, 1, 0, 0, 1], bool)
    a = bootstrap_aucs({"s": scores}, labels, [0, 0, 0, 1, 1, 1], n_boot=200)["s"]
    assert (a.auc, a.low, a.high) == (1.0, 1.0, 1.0)
    assert a.n_crash_episodes == 2 and not a.readable
    assert a.n_boot == 200  # every replicate holds a positive and a negative here
    one_crash = bootstrap_aucs({"s": scores}, labels & (np.arange(6) < 3), [0, 0, 0, 1, 1, 1], 200)
    assert one_crash["s"].n_boot < 200  # replicates without the crashed episode have no AUC


def test_copying_windows_within_episodes_leaves_the_interval_as_it_is() -> None:
    """The unit is the episode: more correlated windows of the same episodes add nothing."""
    scores, labels, episodes = _episodes_data(60, shift=0.5)
    once = bootstrap_aucs({"s": scores}, labels, episodes, n_boot=300)["s"]
    thrice = bootstrap_aucs(
        {"s": np.repeat(scores, 3)}, np.repeat(labels, 3), np.repeat(episodes, 3), n_boot=300
    )["s"]
    assert (thrice.auc, thrice.low, thrice.high) == pytest.approx((once.auc, once.low, once.high))
    assert thrice.n_pos == 3 * once.n_pos and thrice.n_crash_episodes == once.n_crash_episodes


# -- windows and labels -------------------------------------------------------------------------


def test_windows_holding_the_crash_are_left_out_and_labels_follow_the_horizon() -> None:
    # 10 steps, crash during step 8, windows full from step 4
    steps, labels = label_windows(10, 8, 4, 2)
    assert steps.tolist() == [4, 5, 6, 7]  # the window ending at 8 holds the crash
    assert labels.tolist() == [False, False, True, True]  # 8 - t <= 2
    steps, labels = label_windows(10, 8, 4, 4)
    assert steps.tolist() == [4, 5, 6, 7] and labels.all()
    steps, labels = label_windows(10, 3, 4, 2)  # crashed before the first full window
    assert len(steps) == 0


def test_windows_without_a_crash_need_their_whole_horizon_seen() -> None:
    steps, labels = label_windows(10, None, 4, 2)
    assert steps.tolist() == [4, 5, 6, 7, 8] and not labels.any()
    assert label_windows(10, None, 4, 4)[0].tolist() == [4, 5, 6]


def test_label_windows_rejects_bad_steps() -> None:
    with pytest.raises(ValueError, match="crash_step"):
        label_windows(10, 11, 4, 2)
    with pytest.raises(ValueError, match="horizon_steps"):
        label_windows(10, None, 4, 0)


def test_differences_to_the_reference_are_paired() -> None:
    scores, labels, episodes = _episodes_data(120, shift=1.5)
    noise = np.random.default_rng(1).normal(size=len(scores))
    table = bootstrap_aucs(
        {"signal": scores, "noise": noise}, labels, episodes, n_boot=300, reference="noise"
    )
    assert (table["noise"].diff, table["noise"].diff_low, table["noise"].diff_high) == (0, 0, 0)
    signal = table["signal"]
    assert signal.diff == pytest.approx(signal.auc - table["noise"].auc)
    assert 0 < signal.diff_low < signal.diff < signal.diff_high
    with pytest.raises(ValueError, match="reference"):
        bootstrap_aucs({"s": scores}, labels, episodes, n_boot=10, reference="other")
