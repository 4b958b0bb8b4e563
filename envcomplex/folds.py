"""Stratified k-fold splits grouped by source video, checked to keep every class in training.

A video's clips are alike (same road, weather, driver), so a fold that splits one video
between training and testing overstates accuracy; every split here keeps each group whole.
Classes as rare as the paper's level 4 (0.5 %) can still end up only in a test fold, so
each split is checked, and reshuffled a few times, until every class of the data is in
every training part.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from sklearn.model_selection import StratifiedGroupKFold

Split = tuple[np.ndarray, np.ndarray]  # (train indices, test indices)


def _check_inputs(labels: Sequence[int] | np.ndarray, groups: Sequence[str] | np.ndarray):
    y, g = np.asarray(labels), np.asarray(groups)
    if y.ndim != 1 or g.ndim != 1 or len(y) != len(g):
        raise ValueError(f"labels and groups must be 1-D of one length, got {y.shape}, {g.shape}")
    if len(y) == 0:
        raise ValueError("no samples to split")
    return y.astype(np.int64), g


def _missing_classes(y: np.ndarray, train: np.ndarray) -> list[int]:
    return sorted(set(np.unique(y).tolist()) - set(np.unique(y[train]).tolist()))


def grouped_stratified_folds(
    labels: Sequence[int] | np.ndarray,
    groups: Sequence[str] | np.ndarray,
    n_folds: int,
    seed: int,
    max_tries: int = 50,
) -> list[Split]:
    """``n_folds`` (train, test) index pairs: groups never straddle a split, classes are
    spread as evenly as the groups allow, and every class is in every training part.

    Raises:
        ValueError: fewer groups than folds, or a class so rare (in one video only, say)
            that no shuffle keeps it in every training part; the message names the class.
    """
    y, g = _check_inputs(labels, groups)
    if isinstance(n_folds, bool) or not isinstance(n_folds, int) or n_folds < 2:
        raise ValueError(f"n_folds must be an int >= 2, got {n_folds!r}")
    n_groups = len(np.unique(g))
    if n_groups < n_folds:
        raise ValueError(f"{n_folds} folds need at least {n_folds} groups (videos), got {n_groups}")
    worst: tuple[int, list[int]] = (-1, [])
    for attempt in range(max_tries):
        splitter = StratifiedGroupKFold(n_folds, shuffle=True, random_state=seed + attempt)
        with warnings.catch_warnings():  # rare classes are checked below, not warned about
            warnings.filterwarnings("ignore", "The least populated class", UserWarning)
            folds = list(splitter.split(np.zeros(len(y)), y, g))
        splits = [(np.sort(tr), np.sort(te)) for tr, te in folds]
        missing = sorted({c for tr, _ in splits for c in _missing_classes(y, tr)})
        if not missing:
            return splits
        worst = (attempt, missing)
    counts = {c: len(np.unique(g[y == c])) for c in worst[1]}
    raise ValueError(
        f"no grouped {n_folds}-fold split in {max_tries} shuffles keeps class(es) "
        f"{worst[1]} in every training part; they occur in {counts} video(s)"
    )


def grouped_holdout(
    labels: Sequence[int] | np.ndarray,
    groups: Sequence[str] | np.ndarray,
    fraction: float,
    seed: int,
) -> Split:
    """One grouped, stratified (train, held-out) split with about ``fraction`` held out,
    for early stopping. Every class stays in the training part."""
    if not 0.0 < fraction < 0.5:
        raise ValueError(f"held-out fraction must be in (0, 0.5), got {fraction}")
    y, g = _check_inputs(labels, groups)
    n_folds = max(2, round(1.0 / fraction))
    n_groups = len(np.unique(g))
    if n_groups < 2:
        raise ValueError(f"a grouped hold-out needs at least 2 groups (videos), got {n_groups}")
    return grouped_stratified_folds(y, g, min(n_folds, n_groups), seed)[0]


__all__ = ["Split", "grouped_holdout", "grouped_stratified_folds"]
