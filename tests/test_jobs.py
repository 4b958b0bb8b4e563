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


def test_a_job_records_once_plans_what_is_left_and_lists_failures(tmp_path) -> None:
    from envcomplex.jobs import Job, read_skipped

    out = tmp_path / "run"
    job = Job(out, "envcomplex.example", {"seed": 0, "size": (4, 2)})
    record = (out / "job.json").read_text()
    assert '"command": "envcomplex.example"' in record and '"size": [\n' in record
    items = ["a", "b", "c"]
    assert job.plan(items, key=str, done=lambda item: False) == items
    job.fail("b", "error", "ZeroDivisionError: division by zero")
    job.skip("c", "unlabelled", "no rows", part="4-8")
    assert job.finish() == 1  # some item failed
    (row_b, row_c) = read_skipped(out / "skipped.csv")
    assert (row_b.item, row_b.outcome, row_c.part, row_c.outcome) == (
        "b",
        "failed",
        "4-8",
        "skipped",
    )

    again = Job(out, "envcomplex.example", {"size": [4, 2], "seed": 0})  # the same settings
    assert (out / "job.json").read_text() == record  # written once
    assert again.plan(items, key=str, done=lambda item: item == "a") == ["b", "c"]
    assert again.rows == []  # b and c are redone: their old rows go, to be listed anew
    assert again.finish() == 0 and read_skipped(out / "skipped.csv") == []


def test_a_job_refuses_other_settings_unless_fresh(tmp_path) -> None:
    from envcomplex.jobs import Job

    out = tmp_path / "run"
    Job(out, "envcomplex.example", {"seed": 0}).fail("a", "error")
    with pytest.raises(UsageError, match=r"run was made with other settings: seed 0 \(now 1\)"):
        Job(out, "envcomplex.example", {"seed": 1}, remedy="use another --out or --fresh")
    fresh = Job(out, "envcomplex.example", {"seed": 1}, fresh=True)
    assert fresh.recorded() == {"seed": 1} and fresh.rows == []
    assert fresh.plan(["a"], key=str, done=lambda item: True) == ["a"]  # fresh: all again


def test_a_folder_of_an_older_version_is_checked_against_its_own_record(tmp_path) -> None:
    from envcomplex.jobs import Job

    out = tmp_path / "old"
    out.mkdir()
    with pytest.raises(UsageError, match="rate_hz 10.0 \\(now 5.0\\)"):
        Job(out, "envcomplex.example", {"rate_hz": 5.0}, recorded={"rate_hz": 10.0})
    assert not (out / "job.json").exists()  # nothing written by a refusal
    Job(out, "envcomplex.example", {"rate_hz": 10.0}, recorded={"rate_hz": 10.0})
    assert (out / "job.json").is_file()
    (out / "job.json").write_text("{not json")
    with pytest.raises(UsageError, match="job.json is unreadable"):
        Job(out, "envcomplex.example", {"rate_hz": 10.0})


def test_bad_rows_and_foreign_files_are_named(tmp_path) -> None:
    from envcomplex.jobs import Skipped, read_skipped

    with pytest.raises(ValueError, match="outcome must be one of"):
        Skipped("a", "error", outcome="lost")
    (tmp_path / "skipped.csv").write_text("video,start_s,end_s,reason,detail\n")
    with pytest.raises(UsageError, match="skipped.csv: not a skipped.csv of this version"):
        read_skipped(tmp_path / "skipped.csv")


def test_start_over_deletes_only_a_folder_a_job_made(tmp_path) -> None:
    from envcomplex.jobs import Job, start_over

    start_over(tmp_path / "missing")  # nothing to delete
    (tmp_path / "empty").mkdir()
    start_over(tmp_path / "empty")  # nothing to lose: kept, not refused
    assert (tmp_path / "empty").is_dir()
    Job(tmp_path / "run", "envcomplex.example", {"seed": 0})
    start_over(tmp_path / "run")
    assert not (tmp_path / "run").exists()
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "dataset.json").write_text("{}")
    start_over(tmp_path / "old", "dataset.json")  # an older version's own file marks it
    assert not (tmp_path / "old").exists()
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "thesis.tex").write_text("years of work")
    with pytest.raises(UsageError, match="home is not a folder this command made"):
        start_over(tmp_path / "home", "dataset.json")
    assert (tmp_path / "home" / "thesis.tex").is_file()
