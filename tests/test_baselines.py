"""Tests of envcomplex.baselines: exact thresholds, features, fallback box counts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from envcomplex.baselines import (
    FeatureModel,
    MajorityClass,
    ObjectCountThresholds,
    clip_features,
    estimate_box_count,
)
from envcomplex.data import Sample, SampleWriter, StoreSpec
from envcomplex.data.toy import make_toy_store
from envcomplex.heatmap import heat_maps


def test_thresholds_recover_a_monotone_rule() -> None:
    counts = np.arange(0, 20, dtype=float)
    labels = np.searchsorted([3.5, 8.5, 12.5, 16.5], counts, side="right")
    model = ObjectCountThresholds(5).fit(counts[:, None], labels)
    np.testing.assert_allclose(model.thresholds, [3.5, 8.5, 12.5, 16.5])
    assert (model.predict(counts[:, None]) == labels).all()


@pytest.mark.parametrize("seed", range(4))
def test_thresholds_are_the_best_monotone_fit(seed) -> None:
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 7, 40).astype(float)
    y = np.clip((x / 2 + rng.normal(0, 1, 40)).round(), 0, 2).astype(np.int64)
    w = rng.uniform(0.5, 2.0, 40)
    model = ObjectCountThresholds(3).fit(x[:, None], y, sample_weight=w)
    got = (w * (model.predict(x[:, None]) == y)).sum()
    cuts = np.concatenate([[-np.inf], np.arange(0, 7) + 0.5, [np.inf]])
    best = max(
        (w * (np.searchsorted([a, b], x, side="right") == y)).sum()
        for a, b in itertools.combinations_with_replacement(cuts, 2)
    )
    assert got == pytest.approx(best)


def test_majority_and_feature_models() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 6))
    y = (x[:, 1] > 0).astype(np.int64) + 2 * (x[:, 2] > 0.5)
    assert (MajorityClass(5).fit(x, y).predict(x[:3]) == np.bincount(y).argmax()).all()
    for kind in ("gbm", "logistic"):
        model = FeatureModel(kind, seed=0).fit(x[:200], y[:200])
        assert (model.predict(x[200:]) == y[200:]).mean() > 0.85
    with pytest.raises(ValueError, match="'gbm' or 'logistic'"):
        FeatureModel("forest", seed=0)


def test_clip_features_use_meta_box_counts(tmp_path) -> None:
    spec = StoreSpec(heatmap_shape=(12, 16, 32))
    store = make_toy_store(tmp_path / "s", 3, 4, spec=spec, seed=1)
    features = clip_features(store)
    assert features.values.shape == (12, 6) and features.n_estimated_boxes == 0
    for i in range(len(store)):
        s = store[i]
        assert features.values[i, 0] == pytest.approx(np.mean(s.meta["n_boxes"]))
        assert features.values[i, 1] == pytest.approx(s.heatmaps.sum(), rel=1e-5)
        assert features.values[i, 2] == pytest.approx(s.dynamics[:, 1].mean(), rel=1e-5)
        assert features.values[i, 5] == pytest.approx(np.abs(s.dynamics[:, 3]).max(), rel=1e-5)


def test_box_counts_fall_back_to_a_heat_map_estimate(tmp_path) -> None:
    boxes = [np.array([[0, 0, 100, 100], [400, 300, 600, 500], [900, 100, 1000, 200]], np.float32)]
    heat = heat_maps(boxes * 12, [["car", "person", "car"]] * 12, (1280, 720), (32, 16))
    assert estimate_box_count(heat).tolist() == [3.0] * 12
    spec = StoreSpec(heatmap_shape=(12, 16, 32))
    sample = Sample(heat, np.zeros((40, 4), np.float32), 1, "v", {"video": "v"})
    SampleWriter(tmp_path, spec).write_shard("v", [sample])
    from envcomplex.data import SampleStore

    features = clip_features(SampleStore(tmp_path))
    assert features.n_estimated_boxes == 1 and features.values[0, 0] == 3.0
