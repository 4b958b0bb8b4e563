"""Append-only answer logs, one JSON-lines file per volunteer, and volunteers' names.

Every answer is one line, appended under a lock (a process-wide one per file, and
``flock`` against other processes), flushed and fsync'd before the request returns, so a
crash, a closed tab or two tabs at once lose nothing. Nothing is ever rewritten: an undo
is an event of its own. A torn last line (a crash mid-write) is ignored on reading; the
next append starts on a fresh line.

Events: ``{"event": "label", "segment", "level" 0..4, "driving" 0|1}``,
``{"event": "skip", "segment"}`` and ``{"event": "undo"}``, each with ``"t"`` (Unix time
[s]) and, from the page, ``"tab"``: the browser tab that gave it. An undo with a tab cancels
that tab's latest label or skip not yet undone (so one tab never undoes another's answer);
one without cancels the latest of all. A label of a segment already labelled is a change of
answer (``"change": true``, from the volunteer's list of answers). :meth:`VolunteerLog.state`
replays them, reading only what was appended since it last did.

:func:`volunteer_name` is the one place a name is checked, for the page and the API alike:
case and surrounding whitespace do not count (``" Dave"`` is ``dave``).
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import threading
import time
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envcomplex.labels.levels import N_LEVELS

VOLUNTEER_RE = re.compile(r"[a-z0-9][a-z0-9_.-]{0,39}")
TAB_RE = re.compile(r"[A-Za-z0-9_-]{1,40}")
_LOCKS: dict[Path, threading.Lock] = {}
_LOCKS_GUARD = threading.Lock()


def volunteer_name(name: object) -> str:
    """The normalised name: Unicode NFKC, surrounding whitespace stripped, lower case.

    Raises:
        ValueError: not 1-40 letters, digits, ``_``, ``.`` or ``-`` starting with a letter or
            digit once normalised (the message shows the value given).
    """
    if isinstance(name, str):
        normal = unicodedata.normalize("NFKC", name).strip().lower()
        if VOLUNTEER_RE.fullmatch(normal):
            return normal
    raise ValueError(
        "volunteer name must be 1-40 letters, digits, '_', '.' or '-' starting with a "
        f"letter or digit (case and surrounding spaces do not count), got {name!r}"
    )


def check_tab(tab: object) -> str | None:
    """``tab`` if it is None or a valid tab id (1-40 of letters, digits, ``_-``).

    Raises:
        ValueError: naming the bad value.
    """
    if tab is None or (isinstance(tab, str) and TAB_RE.fullmatch(tab)):
        return tab
    raise ValueError(f"tab must be 1-40 letters, digits, '_' or '-', got {tab!r}")


@dataclass
class LogState:
    """What a volunteer's log says now.

    Attributes:
        labels: segment id -> ``(level, driving)``, the latest label not undone.
        skipped: segments skipped (and not labelled since).
        history: the events still in effect, oldest first (what undo walks back).
        torn: lines that could not be read (a torn last line after a crash).
        events: how many events the log holds; ``first_t``, ``last_t`` their times.
    """

    labels: dict[str, tuple[int, int]] = field(default_factory=dict)
    skipped: set[str] = field(default_factory=set)
    history: list[dict[str, Any]] = field(default_factory=list)
    torn: int = 0
    events: int = 0
    first_t: float | None = None
    last_t: float | None = None

    def latest(self, tab: str | None) -> dict[str, Any] | None:
        """The answer an undo from ``tab`` would cancel (any tab's for None), or None."""
        for event in reversed(self.history):
            if tab is None or event.get("tab") == tab:
                return event
        return None

    def label_times(self) -> list[float]:
        """When each label still in effect was given [Unix s]."""
        return [float(e["t"]) for e in self.history if e["event"] == "label" and "t" in e]


def replay(events: list[dict[str, Any]]) -> LogState:
    """The :class:`LogState` of ``events`` (undos applied)."""
    state = LogState(events=len(events))
    for event in events:
        kind = event.get("event")
        if kind == "undo":
            target = state.latest(event.get("tab"))
            if target is not None:
                state.history.remove(target)
        elif kind in ("label", "skip"):
            state.history.append(event)
    for event in state.history:
        sid = event["segment"]
        if event["event"] == "label":
            state.labels[sid] = (int(event["level"]), int(event["driving"]))
            state.skipped.discard(sid)
        else:
            state.skipped.add(sid)
            state.labels.pop(sid, None)
    times = [float(e["t"]) for e in events if isinstance(e.get("t"), (int, float))]
    state.first_t, state.last_t = (min(times), max(times)) if times else (None, None)
    return state


@dataclass
class _Reader:
    """The events of one file read so far, and where reading stopped (a line's end)."""

    offset: int = 0
    events: list[dict[str, Any]] = field(default_factory=list)
    bad: int = 0
    inode: int | None = None


_READERS: dict[Path, _Reader] = {}


class VolunteerLog:
    """The log of one volunteer, ``<folder>/<name>.jsonl`` (the name normalised)."""

    def __init__(self, folder: str | os.PathLike[str], volunteer: str) -> None:
        self.volunteer = volunteer_name(volunteer)
        self.path = Path(folder) / f"{self.volunteer}.jsonl"
        with _LOCKS_GUARD:
            key = self.path.resolve()
            self._lock = _LOCKS.setdefault(key, threading.Lock())
            self._reader = _READERS.setdefault(key, _Reader())

    def append(self, event: dict[str, Any]) -> dict[str, Any]:
        """Check ``event``, stamp it, write it durably; returns what was written.

        Raises:
            ValueError: an unknown event, a label with a bad level or driving flag, a bad
                segment id or tab.
        """
        kind = event.get("event")
        if kind not in ("label", "skip", "undo"):
            raise ValueError(f"event must be 'label', 'skip' or 'undo', got {kind!r}")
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
        tab = check_tab(event.get("tab"))
        keep = {"label": ("segment", "level", "driving"), "skip": ("segment",), "undo": ()}
        record = {"event": kind, **{k: event[k] for k in keep[kind]}}
        if tab is not None:
            record["tab"] = tab
        if kind == "label" and event.get("change") is True:
            record["change"] = True
        record["t"] = round(time.time(), 3)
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
        """The readable events, and how many lines were not (torn or foreign).

        Reads only the bytes appended since the last call; a last line without its newline
        (torn, or being written) counts as unreadable until it has one, and is read then.
        """
        with self._lock:
            reader = self._reader
            try:
                stat = self.path.stat()
            except FileNotFoundError:
                reader.offset, reader.events, reader.bad = 0, [], 0
                return [], 0
            size = stat.st_size
            if size < reader.offset or stat.st_ino != reader.inode:  # another file: read anew
                reader.offset, reader.events, reader.bad = 0, [], 0
                reader.inode = stat.st_ino
            if size > reader.offset:
                with open(self.path, "rb") as f:
                    f.seek(reader.offset)
                    chunk = f.read(size - reader.offset)
                end = chunk.rfind(b"\n") + 1
                for line in chunk[:end].split(b"\n"):
                    if not line.strip():
                        continue
                    try:
                        event = json.loads(line)
                    except (json.JSONDecodeError, UnicodeDecodeError):
                        reader.bad += 1
                        continue
                    if isinstance(event, dict):
                        reader.events.append(event)
                    else:
                        reader.bad += 1
                reader.offset += end
            tail = size > reader.offset  # a line without its newline: torn, or being written
            return list(reader.events), reader.bad + int(tail)

    def state(self) -> LogState:
        """Replay the log (undos applied)."""
        events, bad = self.events()
        state = replay(events)
        state.torn = bad
        return state


def volunteers(folder: str | os.PathLike[str]) -> list[str]:
    """The volunteers with a log in ``folder``, sorted."""
    return sorted(p.stem for p in Path(folder).glob("*.jsonl") if VOLUNTEER_RE.fullmatch(p.stem))


def normalise_log_names(folder: str | os.PathLike[str]) -> list[str]:
    """Rename logs whose file name is not its normalised volunteer name (``Dave.jsonl`` ->
    ``dave.jsonl``); returns ``"old -> new"`` for each.

    Raises:
        ValueError: two logs that normalise to one name (both named), or a name that cannot.
    """
    folder = Path(folder)
    renamed = []
    for path in sorted(folder.glob("*.jsonl")):
        name = volunteer_name(path.stem)
        if name == path.stem:
            continue
        target = path.with_name(f"{name}.jsonl")
        if target.exists():
            raise ValueError(f"{path} and {target} are one volunteer's logs; merge them by hand")
        os.rename(path, target)
        renamed.append(f"{path.name} -> {target.name}")
    return renamed


__all__ = [
    "LogState",
    "VolunteerLog",
    "check_tab",
    "normalise_log_names",
    "replay",
    "volunteer_name",
    "volunteers",
]
