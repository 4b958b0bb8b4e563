"""Tests of envcomplex.labels.log: durable appends, undo, torn lines, concurrent writers."""

from __future__ import annotations

import json
import threading

import pytest

from envcomplex.labels.log import VolunteerLog, normalise_log_names, volunteer_name, volunteers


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


@pytest.mark.parametrize(
    "name", ["", "../x", "a/b", "-x", "a b", "x" * 41, None, 3, "zed\nx", "ann\x00", " "]
)
def test_volunteer_names_are_checked(tmp_path, name) -> None:
    with pytest.raises(ValueError, match="volunteer name"):
        volunteer_name(name)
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


@pytest.mark.parametrize(
    ("given", "name"),
    [
        ("Dave", "dave"),
        ("  dave ", "dave"),
        ("zed\n", "zed"),
        ("ＡＮＮ", "ann"),
        ("a.b-c_1", "a.b-c_1"),
    ],
)
def test_names_are_normalised_in_one_place(tmp_path, given, name) -> None:
    assert volunteer_name(given) == name
    log = VolunteerLog(tmp_path, given)
    assert log.volunteer == name and log.path.name == f"{name}.jsonl"


def test_an_undo_with_a_tab_cancels_that_tabs_answer_only(tmp_path) -> None:
    log = VolunteerLog(tmp_path, "ann")
    log.append({"event": "label", "segment": "v@0", "level": 1, "driving": 1, "tab": "A"})
    log.append({"event": "label", "segment": "v@4", "level": 2, "driving": 1, "tab": "B"})
    log.append({"event": "undo", "tab": "A"})  # A's label, not B's later one
    assert log.state().labels == {"v@4": (2, 1)}
    log.append({"event": "undo", "tab": "A"})  # A has nothing left: nothing changes
    assert log.state().labels == {"v@4": (2, 1)}
    assert log.state().latest("A") is None and log.state().latest("B")["segment"] == "v@4"
    log.append({"event": "label", "segment": "v@4", "level": 4, "driving": 1, "tab": "B",
                "change": True})  # fmt: skip
    assert log.state().labels == {"v@4": (4, 1)}
    log.append({"event": "undo", "tab": "B"})  # undoing a change brings the old answer back
    assert log.state().labels == {"v@4": (2, 1)}
    with pytest.raises(ValueError, match="tab must be"):
        log.append({"event": "undo", "tab": "../x"})


def test_reading_picks_up_only_what_was_appended(tmp_path) -> None:
    log = VolunteerLog(tmp_path, "ann")
    for k in range(3):
        log.append({"event": "label", "segment": f"v@{4 * k}", "level": k, "driving": 1})
    assert len(log.events()[0]) == 3
    other = VolunteerLog(tmp_path, "ann")  # another object, another process's appends
    with log.path.open("ab") as f:
        f.write(b'{"event":"skip","segment":"v@12","t":1}\n{"event":"label","seg')
    assert [e["event"] for e in other.events()[0]] == ["label"] * 3 + ["skip"]
    with log.path.open("ab") as f:  # the torn line ends: it is read, and is not an event
        f.write(b"\n")
    assert other.events() == (other.events()[0], 1) and len(other.events()[0]) == 4


def test_mixed_case_logs_are_renamed_and_clashes_refused(tmp_path) -> None:
    (tmp_path / "Dave.jsonl").write_text('{"event":"skip","segment":"v@0","t":1}\n')
    assert normalise_log_names(tmp_path) == ["Dave.jsonl -> dave.jsonl"]
    assert volunteers(tmp_path) == ["dave"] and VolunteerLog(tmp_path, "DAVE").state().skipped == {
        "v@0"
    }
    (tmp_path / "DAVE.jsonl").write_text("")
    with pytest.raises(ValueError, match="one volunteer's logs"):
        normalise_log_names(tmp_path)
