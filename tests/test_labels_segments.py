"""Tests of envcomplex.labels.segments: each volunteer's order, pre-ordering by entropy."""

from __future__ import annotations

import math

import pytest

from envcomplex.labels.segments import entropy_by_segment, shared_ids, volunteer_order


def test_shared_segments_come_first_for_every_volunteer() -> None:
    ids = [f"v{i}@0" for i in range(40)]
    orders = {name: volunteer_order(ids, name, 7, 0.25) for name in ("ann", "bob", "cid")}
    heads = [set(order[:10]) for order in orders.values()]
    assert heads[0] == heads[1] == heads[2]
    assert orders["ann"] != orders["bob"] and sorted(orders["ann"]) == sorted(ids)
    assert orders["ann"] == volunteer_order(ids, "ann", 7, 0.25)  # seeded
    scores = {sid: float(i) for i, sid in enumerate(ids)}  # the last is the most uncertain
    ranked = volunteer_order(ids, "ann", 7, 0.25, scores)
    rest = [s for s in ranked if s not in heads[0]]
    assert ranked[:10] == orders["ann"][:10] and rest == sorted(rest, key=lambda s: -scores[s])


def test_entropy_is_read_from_predicts_segments_csv(tmp_path) -> None:
    folder = tmp_path / "predict" / "clip-a"
    folder.mkdir(parents=True)
    (folder / "segments.csv").write_text(
        "start_s,end_s,level,p0,p1,p2,p3,p4,expected_level\n"
        "0,4,1,0,1,0,0,0,1.0\n"
        "4,8,2,0.2,0.2,0.2,0.2,0.2,2.0\n"
    )
    scores = entropy_by_segment(tmp_path / "predict")
    assert scores["clip-a@0"] == pytest.approx(0.0, abs=1e-9)
    assert scores["clip-a@4"] == pytest.approx(math.log(5))
    (folder / "segments.csv").write_text("start_s,end_s,p0\n0,4,1\n")
    with pytest.raises(ValueError, match=r"segments\.csv: missing column\(s\) \['p1'"):
        entropy_by_segment(tmp_path / "predict")


def test_shared_share_is_checked_and_rounds_up() -> None:
    ids = [f"v@{4 * i}" for i in range(10)]
    assert len(shared_ids(ids, 0.01, 0)) == 1 and shared_ids(ids, 0.0, 0) == []
    assert shared_ids(ids, 1.0, 3) == ids
    with pytest.raises(ValueError, match="shared share must be in"):
        shared_ids(ids, 1.5, 0)
