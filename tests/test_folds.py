"""Tests of envcomplex.folds: grouped, stratified, every class kept in training."""

from __future__ import annotations

import numpy as np
import pytest

from envcomplex.folds import grouped_holdout, grouped_stratified_folds


def skewed(n_videos: int = 60, clips: int = 10, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Paper-like skew: class 4 in a handful of videos only."""
    rng = np.random.default_rng(seed)
    labels = rng.choice(4, (n_videos, clips), p=[0.33, 0.45, 0.19, 0.03])
    labels[[3, 17, 40], 2] = 4  # three videos hold the rarest class
    groups = np.repeat([f"video-{v}" for v in range(n_videos)], clips)
    return labels.reshape(-1), groups


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_folds_never_share_a_video_and_keep_every_class_in_training(seed) -> None:
    labels, groups = skewed(seed=seed)
    splits = grouped_stratified_folds(labels, groups, 5, seed=seed)
    assert len(splits) == 5
    tested = np.concatenate([test for _, test in splits])
    assert sorted(tested.tolist()) == list(range(len(labels)))  # each sample tested once
    for train, test in splits:
        assert not set(groups[train]) & set(groups[test])
        assert set(labels[train]) == set(range(5))
        assert len(np.intersect1d(train, test)) == 0 and len(train) + len(test) == len(labels)
    assert (
        grouped_stratified_folds(labels, groups, 5, seed=seed)[0][1].tolist()
        == splits[0][1].tolist()
    )


def test_a_class_in_one_video_only_is_refused_by_name() -> None:
    labels, groups = skewed()
    labels[labels == 4] = 0
    labels[25] = 4  # one video, one clip
    with pytest.raises(ValueError, match=r"class\(es\) \[4\].*\{4: 1\} video"):
        grouped_stratified_folds(labels, groups, 5, seed=0)


def test_bad_arguments() -> None:
    labels, groups = skewed()
    labels, groups = labels[:40], groups[:40]  # 4 videos
    with pytest.raises(ValueError, match="at least 5 groups"):
        grouped_stratified_folds(labels, groups, 5, seed=0)
    with pytest.raises(ValueError, match="n_folds must be an int >= 2"):
        grouped_stratified_folds(labels, groups, 1, seed=0)
    with pytest.raises(ValueError, match="one length"):
        grouped_stratified_folds(labels[:-1], groups, 2, seed=0)
    with pytest.raises(ValueError, match="fraction"):
        grouped_holdout(labels, groups, 0.6, seed=0)


def test_holdout_is_grouped_and_about_the_right_size() -> None:
    labels, groups = skewed()
    train, val = grouped_holdout(labels, groups, 0.2, seed=0)
    assert not set(groups[train]) & set(groups[val])
    assert 0.1 < len(val) / len(labels) < 0.3
    assert set(labels[train]) == set(range(5))
