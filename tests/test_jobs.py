"""Tests of envcomplex.jobs: a job's settings record and the resume rule."""

from __future__ import annotations

import pytest

from envcomplex.cli import UsageError
from envcomplex.jobs import check_resume, differences, file_sha256, settings_record


def test_a_record_survives_a_round_trip_through_json() -> None:
    record = settings_record({"size": (128, 72), "args": {"b": 1, "a": "x"}, "sign": -1.0})
    assert record == {"args": {"a": "x", "b": 1}, "sign": -1.0, "size": [128, 72]}
    assert differences(record, {"size": (128, 72), "args": {"a": "x", "b": 1}, "sign": -1.0}) == []


def test_every_difference_is_named_with_both_values() -> None:
    before = {"accel_sign": -1.0, "rate_hz": 10.0, "detector": "none"}
    now = {"accel_sign": 1.0, "rate_hz": 10.0, "detector": "none", "classes": "road"}
    assert differences(before, now) == [
        "accel_sign -1.0 (now 1.0)",
        'classes (not recorded) (now "road")',
    ]
    with pytest.raises(UsageError) as caught:
        check_resume(before, now, "runs/store", "use another --out")
    message = str(caught.value)
    assert message.startswith("runs/store was made with other settings: accel_sign -1.0")
    assert message.endswith("; use another --out") and "\n" not in message
    check_resume(None, now, "runs/new", "")  # a new folder: nothing to compare
    check_resume(now, dict(now), "runs/same", "")


def test_long_values_are_shortened_and_files_hashed(tmp_path) -> None:
    (tmp_path / "a.csv").write_text("video,start_s\n")
    digest = file_sha256(tmp_path / "a.csv")
    assert len(digest) == 64
    (text,) = differences({"labels_sha256": digest}, {"labels_sha256": "0" * 64})
    assert text.startswith(f'labels_sha256 "{digest[:40]}') and len(text) < 200
