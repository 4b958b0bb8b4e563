"""Tests of envcomplex.labels.log: durable appends, undo, torn lines, concurrent writers."""

from __future__ import annotations

import json
import threading

import pytest

from envcomplex.labels.log import VolunteerLog, check_volunteer, volunteers


def test_undo_cancels_the_latest_answer_and_then_the_one_before(tmp_path) -> None:
    log = VolunteerLog(tmp_path, "ann")
    log.append({"event": "label", "segment": "v@0", "level": 1, "driving": 1})
    log.append({"event": "label", "segment": "v@4", "level": 3, "driving": 0})
    log.append({"event": "skip", "segment": "v@8"})
    assert log.state().labels == {"v@0": (1, 1), "v@4": (3, 0)}
    assert log.state().skipped == {"v@8"}
    log.append({"event": "undo"})
    log.append({"event": "undo"})
    state = log.state()
    assert state.labels == {"v@0": (1, 1)} and state.skipped == set()
    log.append({"event": "label", "segment": "v@0", "level": 2, "driving": 1})  # relabel
    assert log.state().labels == {"v@0": (2, 1)}
    lines = log.path.read_text().splitlines()
    assert [json.loads(x)["event"] for x in lines] == [
        "label", "label", "skip", "undo", "undo", "label",
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("event", "message"),
    [
        ({"event": "label", "segment": "v@0", "level": 5, "driving": 1}, "level must be"),
        ({"event": "label", "segment": "v@0", "level": -1, "driving": 1}, "level must be"),
        ({"event": "label", "segment": "v@0", "level": "2", "driving": 1}, "level must be"),
        ({"event": "label", "segment": "v@0", "level": True, "driving": 1}, "level must be"),
        ({"event": "label", "segment": "v@0", "level": 2, "driving": 2}, "driving must be"),
        ({"event": "label", "segment": 3, "level": 2, "driving": 1}, "segment must be"),
        ({"event": "erase"}, "event must be"),
        ({}, "event must be"),
    ],
)
def test_bad_events_are_refused_and_nothing_is_written(tmp_path, event, message) -> None:
    log = VolunteerLog(tmp_path, "ann")
    with pytest.raises(ValueError, match=message):
        log.append(event)
    assert not log.path.exists()


def test_a_torn_last_line_is_skipped_and_the_next_answer_starts_a_new_line(tmp_path) -> None:
    log = VolunteerLog(tmp_path, "ann")
    log.append({"event": "label", "segment": "v@0", "level": 1, "driving": 1})
    with log.path.open("ab") as f:
        f.write(b'{"event":"label","segment":"v@4","le')  # a crash mid-write
    assert log.state().labels == {"v@0": (1, 1)} and log.state().torn == 1
    log.append({"event": "label", "segment": "v@8", "level": 0, "driving": 0})
    state = log.state()
    assert state.labels == {"v@0": (1, 1), "v@8": (0, 0)} and state.torn == 1


@pytest.mark.parametrize("name", ["", "../x", "a/b", "-x", "a b", "x" * 41, None, 3])
def test_volunteer_names_are_checked(tmp_path, name) -> None:
    with pytest.raises(ValueError, match="volunteer name"):
        check_volunteer(name)
    with pytest.raises(ValueError, match="volunteer name"):
        VolunteerLog(tmp_path, name)


def test_concurrent_appends_lose_nothing(tmp_path) -> None:
    n_threads, per_thread = 8, 50

    def work(t: int) -> None:
        log = VolunteerLog(tmp_path, "ann")  # one object per "tab"
        for i in range(per_thread):
            log.append({"event": "label", "segment": f"v{t}@{i}", "level": i % 5, "driving": 1})

    threads = [threading.Thread(target=work, args=(t,)) for t in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    state = VolunteerLog(tmp_path, "ann").state()
    assert len(state.labels) == n_threads * per_thread and state.torn == 0
    assert volunteers(tmp_path) == ["ann"]
