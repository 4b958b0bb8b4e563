"""Tests of envcomplex.labels.status: the lead's figures."""

from __future__ import annotations

import pytest

from envcomplex.labels.assign import Assigner
from envcomplex.labels.log import VolunteerLog
from envcomplex.labels.status import campaign_status, labelling_hours


def test_labelling_hours_leave_the_breaks_out() -> None:
    assert labelling_hours([0, 10, 20, 5000, 5030]) == pytest.approx(50 / 3600)
    assert labelling_hours([]) == 0.0


def test_the_status_counts_volunteers_pace_gold_and_what_is_left(tmp_path) -> None:
    ids = [f"v{k}@0" for k in range(6)]
    assigner = Assigner(ids, shared=0.0, per_segment=2)
    for name, levels in (("ann", (0, 1, 2, 3)), ("bob", (0, 1, 4))):
        log = VolunteerLog(tmp_path / "logs", name)
        for sid, level in zip(ids, levels):
            log.append({"event": "label", "segment": sid, "level": level, "driving": 1})
        assigner.update(name, log.state())
    gold = {"v0@0": (0, 1), "v5@0": (2, 1)}
    status = campaign_status(tmp_path, assigner, gold, n_boot=10)
    rows = {v["volunteer"]: v for v in status["volunteers"]}
    assert rows["ann"]["labelled"] == 4 and rows["ann"]["labels_last_hour"] == 4
    assert rows["ann"]["labels_per_hour"] > 100 and rows["ann"]["last_answer_s_ago"] < 60
    assert rows["ann"]["gold"]["segments"] == 1 and rows["ann"]["gold_labelled"] == 1
    assert status["segments_labelled"] == 4 and status["per_segment"] == 2
    assert status["short_of_k"] == 3  # v3 once, v4 and v5 never
    assert status["to_review"] == 1 and status["reviewed"] == 0  # v2: 2 against 4
    assert status["segments_multiply_labelled"] == 3 and len(status["pairs"]) == 1
