"""Tests of envcomplex.data.toy: labels follow the stated rule, the store resumes."""

from __future__ import annotations

import numpy as np
import pytest

from envcomplex.data import StoreSpec
from envcomplex.data.toy import main, make_toy_store

SPEC = StoreSpec(heatmap_shape=(12, 16, 32))


def test_toy_labels_follow_objects_and_speed(tmp_path) -> None:
    store = make_toy_store(tmp_path / "s", 20, 5, spec=SPEC, class_shares=(0.2,) * 5, seed=0)
    assert len(store) == 100 and set(store.labels) == set(range(5))
    for i in range(len(store)):
        s = store[i]
        boxes, fast = np.mean(s.meta["n_boxes"]), s.dynamics[:, 1].mean() > 15
        objects = 0 if boxes <= 1 else 1 if boxes <= 4 else 2
        assert s.label == min(4, objects + 2 * fast) or (s.label == 2 and objects == 0 and fast)
        assert s.group == s.meta["video"]


def test_toy_store_resumes_and_is_seeded(tmp_path) -> None:
    a = make_toy_store(tmp_path / "a", 3, 2, spec=SPEC, seed=4)
    make_toy_store(tmp_path / "b", 2, 2, spec=SPEC, seed=4)
    b = make_toy_store(tmp_path / "b", 3, 2, spec=SPEC, seed=4)  # resumed: adds one video
    assert a.labels.tolist() == b.labels.tolist()
    np.testing.assert_array_equal(a[5].heatmaps, b[5].heatmaps)
    with pytest.raises(ValueError, match="class_shares"):
        make_toy_store(tmp_path / "c", 1, spec=SPEC, class_shares=(1.0, 0.0))


def test_toy_cli(tmp_path, capsys) -> None:
    main(["--out", str(tmp_path / "s"), "--videos", "2", "--clips", "3"])
    assert "6 samples" in capsys.readouterr().out
