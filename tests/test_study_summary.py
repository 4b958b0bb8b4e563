"""Tests of envcomplex.study.summary: the figures of a comparison's episodes."""

from __future__ import annotations

from envcomplex.study.summary import crash_kinds


def test_crash_kinds_count_each_variant_and_mark_old_rows() -> None:
    rows = [
        {"variant": "baseline", "crashed": True, "crash_kind": "rear-end"},
        {"variant": "baseline", "crashed": True, "crash_kind": "side"},
        {"variant": "baseline", "crashed": False, "crash_kind": ""},
        {"variant": "oracle", "crashed": True},  # a row written before crash_kind existed
    ]
    got = crash_kinds(rows, ["baseline", "oracle"])
    assert got["baseline"] == {"rear-end": 1, "struck from behind": 0, "side": 1, "other": 0}
    assert got["oracle"]["unknown"] == 1 and sum(got["oracle"].values()) == 1
