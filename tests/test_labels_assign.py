"""Tests of envcomplex.labels.assign: orders, leases per tab, K per segment, gold."""

from __future__ import annotations

import pytest

import envcomplex.labels.assign as assign
from envcomplex.labels.assign import AnswerRefused, Assigner
from envcomplex.labels.log import LogState
from envcomplex.labels.segments import volunteer_order

IDS = [f"v{k}@0" for k in range(10)]


def _state(labels=(), skipped=()) -> LogState:
    return LogState(labels={s: (1, 1) for s in labels}, skipped=set(skipped))


def test_the_queue_is_the_volunteers_order_with_skips_last() -> None:
    a = Assigner(IDS, shared=0.2)
    order = volunteer_order(IDS, "ann", 0, 0.2)
    assert a.queue("ann", _state(), "t") == order
    state = _state(labels=order[:2], skipped=[order[2]])
    assert a.queue("ann", state, "t") == order[3:] + [order[2]]
    assert a.remaining("ann", state, "t") == 8


def test_two_tabs_never_get_one_segment_and_a_closed_tab_lets_go(monkeypatch) -> None:
    a = Assigner(IDS)
    state = _state()
    one = a.queue("ann", state, "one")[0]
    a.lease("ann", "one", one)
    two = a.queue("ann", state, "two")[0]
    assert (
        two != one and a.holder("ann", one, "two") == "one" and a.holder("ann", one, "one") is None
    )
    with pytest.raises(AnswerRefused, match="open in another of your tabs"):
        a.check_answer("ann", state, {"event": "label", "segment": one, "tab": "two"})
    monkeypatch.setattr(assign, "LEASE_S", -1.0)  # every lease has lapsed
    assert a.queue("ann", state, "two")[0] == one


def test_a_second_label_must_be_a_change_and_early_labels_wait(monkeypatch) -> None:
    a = Assigner(IDS, min_watch_s=4.0)
    state = _state(labels=["v1@0"])
    with pytest.raises(AnswerRefused, match="labelled already"):
        a.check_answer("ann", state, {"event": "label", "segment": "v1@0", "tab": "t"})
    a.check_answer("ann", state, {"event": "label", "segment": "v1@0", "tab": "t", "change": True})
    clock = [1000.0]
    monkeypatch.setattr(assign.time, "time", lambda: clock[0])
    a.lease("ann", "t", "v2@0")
    clock[0] += 2.0
    with pytest.raises(
        AnswerRefused, match=r"watch the segment for 4 s before labelling it \(2.0 s"
    ):
        a.check_answer("ann", state, {"event": "label", "segment": "v2@0", "tab": "t"})
    a.check_answer("ann", state, {"event": "skip", "segment": "v2@0", "tab": "t"})  # skips may
    clock[0] += 1.6  # 3.6 s: within the slack for the way there
    a.check_answer("ann", state, {"event": "label", "segment": "v2@0", "tab": "t"})


def test_k_volunteers_a_segment_counting_labels_and_open_tabs() -> None:
    a = Assigner(IDS, shared=0.0, per_segment=2)
    a.update("ann", _state(labels=IDS[:5]))
    a.update("bob", _state(labels=IDS[:3]))
    queue = a.queue("cid", _state(), "c")
    assert set(queue) == set(IDS[3:])  # v0..v2 have their 2 labels
    a.lease("dan", "d", "v3@0")  # ann labelled it, dan is looking at it: 2 of 2
    assert "v3@0" not in a.queue("cid", _state(), "c")
    assert dict(a.short_of_k())["v4@0"] == 1 and "v0@0" not in dict(a.short_of_k())
    a.update("bob", _state())  # bob's labels undone
    assert a.label_counts()["v0@0"] == 1 and "v0@0" in a.queue("cid", _state(), "c")


def test_gold_comes_after_every_gap_and_only_once() -> None:
    gold = ["v8@0", "v9@0"]
    a = Assigner(IDS, shared=0.0, gold=gold, gold_rate=1 / 3)
    queue = a.queue("ann", _state(), "t")
    assert [k for k, s in enumerate(queue) if s in gold] == [2, 5] and len(queue) == 10
    # answered so far: 2 plain ones; the next is gold
    plain = [s for s in queue if s not in gold]
    state = _state(labels=plain[:2])
    assert a.queue("ann", state, "t")[0] in gold
    state = _state(labels=plain[:2] + gold)
    assert not set(a.queue("ann", state, "t")) & set(gold)
    assert a.queue("bob", _state(), "t") != queue  # another volunteer, another order
