"""Append-only answer logs, one JSON-lines file per volunteer.

Every answer is one line, appended under a lock (a process-wide one per file, and
``flock`` against other processes), flushed and fsync'd before the request returns, so a
crash, a closed tab or two tabs at once lose nothing. Nothing is ever rewritten: an undo
is an event of its own. A torn last line (a crash mid-write) is ignored on reading; the
next append starts on a fresh line.

Events: ``{"event": "label", "segment", "level" 0..4, "driving" 0|1}``,
``{"event": "skip", "segment"}`` and ``{"event": "undo"}`` (which cancels the latest label
or skip not yet undone), each with ``"t"`` (Unix time [s]). :meth:`VolunteerLog.state`
replays them.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envcomplex.labels.levels import N_LEVELS

VOLUNTEER_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,39}$")
_LOCKS: dict[Path, threading.Lock] = {}
_LOCKS_GUARD = threading.Lock()


def check_volunteer(name: object) -> str:
    """``name`` if it is a valid volunteer name (1-40 of letters, digits, ``_.-``).

    Raises:
        ValueError: naming the bad value.
    """
    if not isinstance(name, str) or not VOLUNTEER_RE.match(name):
        raise ValueError(
            f"volunteer name must be 1-40 letters, digits, '_', '.' or '-' starting with a "
            f"letter or digit, got {name!r}"
        )
    return name


@dataclass
class LogState:
    """What a volunteer's log says now.

    Attributes:
        labels: segment id -> ``(level, driving)``, the latest label not undone.
        skipped: segments skipped (and not labelled since).
        history: the events still in effect, oldest first (what undo walks back).
        torn: lines that could not be read (a torn last line after a crash).
    """

    labels: dict[str, tuple[int, int]] = field(default_factory=dict)
    skipped: set[str] = field(default_factory=set)
    history: list[dict[str, Any]] = field(default_factory=list)
    torn: int = 0


def _replay(events: list[dict[str, Any]]) -> LogState:
    state = LogState()
    for event in events:
        if event.get("event") == "undo":
            if state.history:
                state.history.pop()
        elif event.get("event") in ("label", "skip"):
            state.history.append(event)
    for event in state.history:
        sid = event["segment"]
        if event["event"] == "label":
            state.labels[sid] = (int(event["level"]), int(event["driving"]))
            state.skipped.discard(sid)
        else:
            state.skipped.add(sid)
            state.labels.pop(sid, None)
    return state


class VolunteerLog:
    """The log of one volunteer, ``<folder>/<name>.jsonl``."""

    def __init__(self, folder: str | os.PathLike[str], volunteer: str) -> None:
        self.volunteer = check_volunteer(volunteer)
        self.path = Path(folder) / f"{volunteer}.jsonl"
        with _LOCKS_GUARD:
            self._lock = _LOCKS.setdefault(self.path.resolve(), threading.Lock())

    def append(self, event: dict[str, Any]) -> dict[str, Any]:
        """Check ``event``, stamp it, write it durably; returns what was written.

        Raises:
            ValueError: an unknown event, or a label with a bad level or driving flag.
        """
        kind = event.get("event")
        if kind == "label":
            for key, allowed in (("level", range(N_LEVELS)), ("driving", range(2))):
                value = event.get(key)
                if isinstance(value, bool) or not isinstance(value, int) or value not in allowed:
                    raise ValueError(
                        f"{key} must be an integer {allowed.start}..{allowed.stop - 1}, "
                        f"got {value!r}"
                    )
        if kind in ("label", "skip") and not isinstance(event.get("segment"), str):
            raise ValueError(f"segment must be a segment id, got {event.get('segment')!r}")
        if kind not in ("label", "skip", "undo"):
            raise ValueError(f"event must be 'label', 'skip' or 'undo', got {kind!r}")
        keep = {"label": ("segment", "level", "driving"), "skip": ("segment",), "undo": ()}
        record = {"event": kind, **{k: event[k] for k in keep[kind]}, "t": round(time.time(), 3)}
        line = json.dumps(record, separators=(",", ":")) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._lock, open(self.path, "a+b") as f:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX)
            try:
                f.seek(0, os.SEEK_END)
                if f.tell() > 0:  # after a torn line, start on a fresh one
                    f.seek(-1, os.SEEK_END)
                    if f.read(1) != b"\n":
                        f.write(b"\n")
                f.write(line.encode("utf-8"))
                f.flush()
                os.fsync(f.fileno())
            finally:
                fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        return record

    def events(self) -> tuple[list[dict[str, Any]], int]:
        """The readable events, and how many lines were not (torn or foreign)."""
        if not self.path.exists():
            return [], 0
        with self._lock:
            raw = self.path.read_bytes()
        events, bad = [], 0
        for line in raw.split(b"\n"):
            if not line.strip():
                continue
            try:
                event = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                bad += 1
                continue
            if isinstance(event, dict):
                events.append(event)
            else:
                bad += 1
        return events, bad

    def state(self) -> LogState:
        """Replay the log (undos applied)."""
        events, bad = self.events()
        state = _replay(events)
        state.torn = bad
        return state


def volunteers(folder: str | os.PathLike[str]) -> list[str]:
    """The volunteers with a log in ``folder``, sorted."""
    return sorted(p.stem for p in Path(folder).glob("*.jsonl") if VOLUNTEER_RE.match(p.stem))


__all__ = ["LogState", "VolunteerLog", "check_volunteer", "volunteers"]
