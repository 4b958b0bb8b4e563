"""Which segment each volunteer's tab sees next: orders, leases, K per segment, gold.

:class:`Assigner` keeps, in memory, what the campaign's logs say (who labelled what) and
which segment each open tab is showing (its *lease*), and answers "what next?" for one tab:

- the volunteer's own order (:func:`~envcomplex.labels.segments.volunteer_order`: shared
  segments first, then the rest in the volunteer's random order or most uncertain first);
- a segment another tab of the same volunteer is showing is left to that tab, so two tabs
  of one name never show one segment;
- with ``per_segment`` K, a segment that K other volunteers have labelled (or are showing)
  is not offered again; the shared ones go to everyone;
- gold segments (a lead's known levels) are mixed in at ``gold_rate``: one after every
  ``round(1 / gold_rate) - 1`` other answers, in the volunteer's own order of them;
- skipped segments come back after all the others.

A lease lasts :data:`LEASE_S` after the tab last did something, so a closed tab releases its
segment. :meth:`Assigner.check_answer` refuses, with the reason, an answer from a stale tab
(the segment is leased to another of the volunteer's tabs), a second label of a segment
not given as a change of answer, and a label before the campaign's minimum watching time.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from envcomplex.labels.log import LogState
from envcomplex.labels.segments import seeded_rng, shared_ids, volunteer_order

LEASE_S = 15 * 60.0  # a tab that did nothing this long has closed [s]
WATCH_SLACK_S = 0.5  # the page counts from its first frame, the server from handing out [s]


class AnswerRefused(ValueError):
    """An answer that would overwrite or cut short; ``status`` is its HTTP code."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass
class Lease:
    """The segment a tab is showing, since when (``shown_at``, Unix s), last seen when."""

    segment: str
    shown_at: float
    seen_at: float


class Assigner:
    """The campaign's assignments (module docstring); thread-safe.

    Args:
        ids: every segment of the campaign that volunteers may get, in catalogue order.
        seed, shared: the campaign seed and shared share (:func:`volunteer_order`).
        per_segment: K, the most volunteers that label one non-shared segment (0: no cap).
        gold: the gold segments' ids (served only as gold, never in the plain order).
        gold_rate: the share of a volunteer's segments that are gold (when there are any).
        uncertainty: segment id -> entropy, for most-uncertain-first orders.
        min_watch_s: the least time [s] a segment is shown before it may be labelled.
    """

    def __init__(
        self,
        ids: Sequence[str],
        *,
        seed: int = 0,
        shared: float = 0.2,
        per_segment: int = 0,
        gold: Sequence[str] = (),
        gold_rate: float = 0.0,
        uncertainty: Mapping[str, float] | None = None,
        min_watch_s: float = 0.0,
    ) -> None:
        gold_set = set(gold)
        self.ids = [s for s in ids if s not in gold_set]
        self.gold = [s for s in ids if s in gold_set]
        self.seed, self.shared, self.per_segment = seed, shared, per_segment
        self.gold_gap = max(1, round(1 / gold_rate)) if gold_rate > 0 and self.gold else 0
        self.uncertainty = uncertainty
        self.min_watch_s = min_watch_s
        self.common = set(shared_ids(self.ids, shared, seed))
        self._orders: dict[str, tuple[list[str], list[str]]] = {}
        self._labelled: dict[str, set[str]] = {}  # volunteer -> segments labelled
        self._counts: Counter[str] = Counter()  # segment -> volunteers who labelled it
        self._leases: dict[str, dict[str, Lease]] = {}  # volunteer -> tab -> lease
        self._lock = threading.RLock()

    # -- what the logs say ---------------------------------------------------------------

    def update(self, volunteer: str, state: LogState) -> None:
        """Take in a volunteer's current log state (after each answer, and at start)."""
        with self._lock:
            now = set(state.labels)
            before = self._labelled.get(volunteer, set())
            self._counts.update(now - before)
            self._counts.subtract(before - now)
            self._labelled[volunteer] = now

    def label_counts(self) -> Counter[str]:
        """Segment id -> how many volunteers labelled it (gold included)."""
        with self._lock:
            return +self._counts

    def short_of_k(self) -> list[tuple[str, int]]:
        """Non-shared segments with fewer than K labels, and their counts (empty without K)."""
        if not self.per_segment:
            return []
        with self._lock:
            return [(s, self._counts[s]) for s in self.ids
                    if s not in self.common and self._counts[s] < self.per_segment]  # fmt: skip

    # -- orders and leases ---------------------------------------------------------------

    def _order(self, volunteer: str) -> tuple[list[str], list[str]]:
        if volunteer not in self._orders:
            plain = volunteer_order(self.ids, volunteer, self.seed, self.shared, self.uncertainty)
            rng = seeded_rng(self.seed, "gold", volunteer)
            gold = [self.gold[i] for i in rng.permutation(len(self.gold))]
            self._orders[volunteer] = (plain, gold)
        return self._orders[volunteer]

    def _live(self, volunteer: str, now: float) -> dict[str, Lease]:
        leases = self._leases.setdefault(volunteer, {})
        for tab in [t for t, lease in leases.items() if now - lease.seen_at > LEASE_S]:
            del leases[tab]
        return leases

    def _taken_by_others(self, volunteer: str, now: float) -> Counter[str]:
        """Segments other volunteers' live tabs are showing (they count towards K)."""
        taken: Counter[str] = Counter()
        for name in list(self._leases):
            if name != volunteer:
                taken.update({lease.segment for lease in self._live(name, now).values()})
        return taken

    def queue(self, volunteer: str, state: LogState, tab: str | None, limit: int | None = None):
        """The segments ``tab`` would see next, in order (at most ``limit``)."""
        with self._lock:
            now = time.time()
            plain, gold = self._order(volunteer)
            others = {lease.segment for t, lease in self._live(volunteer, now).items() if t != tab}
            answered = set(state.labels) | state.skipped
            taken = self._taken_by_others(volunteer, now) if self.per_segment else Counter()
            fresh = [
                s for s in plain
                if s not in answered and s not in others
                and (not self.per_segment or s in self.common
                     or self._counts[s] + taken[s] < self.per_segment)
            ]  # fmt: skip
            golden = [s for s in gold if s not in answered and s not in others]
            out: list[str] = []
            if self.gold_gap:  # gold after every gold_gap - 1 others, counting those done
                done_gold = sum(s in answered for s in gold)
                done_plain = len(answered) - done_gold
                g = p = 0
                while (g < len(golden) or p < len(fresh)) and (limit is None or len(out) < limit):
                    due = done_plain + p >= (done_gold + g + 1) * (self.gold_gap - 1)
                    if g < len(golden) and (due or p >= len(fresh)):
                        out.append(golden[g])
                        g += 1
                    else:
                        out.append(fresh[p])
                        p += 1
            else:
                out = fresh[:limit] if limit is not None else fresh
            if limit is None or len(out) < limit:
                again = [s for s in plain + gold if s in state.skipped and s not in others]
                out += again if limit is None else again[: limit - len(out)]
            return out

    def lease(self, volunteer: str, tab: str | None, segment: str | None) -> None:
        """Record that ``tab`` now shows ``segment`` (None: nothing; the tab keeps no lease)."""
        if tab is None:
            return
        with self._lock:
            now = time.time()
            leases = self._live(volunteer, now)
            if segment is None:
                leases.pop(tab, None)
            elif tab in leases and leases[tab].segment == segment:
                leases[tab].seen_at = now
            else:
                leases[tab] = Lease(segment, now, now)

    def holder(self, volunteer: str, segment: str, tab: str | None) -> str | None:
        """Another live tab of ``volunteer`` showing ``segment``, or None."""
        with self._lock:
            for other, lease in self._live(volunteer, time.time()).items():
                if other != tab and lease.segment == segment:
                    return other
            return None

    def check_answer(self, volunteer: str, state: LogState, body: Mapping) -> None:
        """Refuse an answer that would overwrite silently or come too early.

        Raises:
            AnswerRefused: 409 with the reason.
        """
        event, segment, tab = body.get("event"), body.get("segment"), body.get("tab")
        if event not in ("label", "skip") or not isinstance(segment, str):
            return
        if self.holder(volunteer, segment, tab) is not None:
            raise AnswerRefused(
                409, f"{segment} is open in another of your tabs; this one is stale"
            )
        if event == "label" and segment in state.labels and body.get("change") is not True:
            raise AnswerRefused(
                409, f"{segment} is labelled already (in another tab?); change it from your answers"
            )
        if event == "label" and self.min_watch_s > 0 and tab is not None:
            with self._lock:
                lease = self._leases.get(volunteer, {}).get(tab)
            if lease is not None and lease.segment == segment:
                watched = time.time() - lease.shown_at
                if watched < self.min_watch_s - WATCH_SLACK_S:
                    raise AnswerRefused(
                        409, f"watch the segment for {self.min_watch_s:g} s before labelling it "
                        f"({watched:.1f} s so far)",
                    )  # fmt: skip

    def remaining(self, volunteer: str, state: LogState, tab: str | None) -> int:
        """How many segments ``tab`` has still to answer, skipped ones included."""
        return len(self.queue(volunteer, state, tab))


__all__ = ["LEASE_S", "AnswerRefused", "Assigner", "Lease"]
