"""One way to run a long job: a settings record, a plan of items, failures, exit codes.

A long command writes its results into one output folder and, rerun on that folder, goes
on where it stopped. That is only safe when everything that shapes a result is the same as
before, so a job records those settings once (:func:`settings_record`: plain JSON values)
and a resume compares them (:func:`check_resume`): any difference is refused with one
``error:`` line (a :class:`~envcomplex.cli.UsageError`) that names each differing key with
both values, before any work starts. Settings that do not shape a result (workers,
progress bars, which videos to do now) are not recorded.

:class:`Job` is that rule with the rest of a long command's bookkeeping, the same for
every command that runs on it::

    job = Job(out, "envcomplex.sim.make_dataset", settings, fresh=args.fresh)
    for item in job.plan(items, key=name_of, done=is_done):   # what is left to do
        ...                                                   # write the item atomically
        job.fail(name_of(item), "error", "the last line")    # or list why it failed
    return job.finish()                                       # 0 all done, 1 some failed

- ``OUT/job.json``: the command and its settings, written once (again only with
  ``fresh``);
- ``OUT/skipped.csv``: one row per item, or part of an item, that gave no result:
  ``item, part, outcome, reason, detail``, ``outcome`` ``failed`` (the item broke: an
  error, an unreadable file) or ``skipped`` (the input says so: no label, no dynamics). A
  resume keeps the rows of the items it does not redo and lists the redone ones anew;
- exit codes: 0 when no item failed, 1 when some did, 2 (a ``UsageError`` through
  :func:`envcomplex.cli.run`) for bad input, before any work.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import shutil
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

from envcomplex.cli import UsageError, make_out_dir
from envcomplex.io import atomic_write_json, atomic_write_text

T = TypeVar("T")

NOT_RECORDED = "(not recorded)"


def settings_record(settings: Mapping[str, Any]) -> dict[str, Any]:
    """``settings`` as the JSON values a record holds (tuples become lists, keys sorted),
    so that a setting compares equal to itself after a round trip through a file."""
    return json.loads(json.dumps(dict(settings), sort_keys=True, default=str))


def file_sha256(path: str | os.PathLike[str], chunk: int = 1 << 20) -> str:
    """The SHA-256 of a file's content, hex: what a record holds for an input file, so that
    an edited file counts as another setting and a moved one does not."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def _shown(value: Any) -> str:
    if value is NOT_RECORDED:
        return value
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."


def differences(recorded: Mapping[str, Any], now: Mapping[str, Any]) -> list[str]:
    """``"key: before -> now"`` for every key whose value differs; a key only one side has
    counts as a difference, the other side shown as ``(not recorded)``."""
    now = settings_record(now)
    recorded = settings_record(recorded)
    out = []
    for key in sorted(set(recorded) | set(now)):
        before, after = recorded.get(key, NOT_RECORDED), now.get(key, NOT_RECORDED)
        if before != after:
            out.append(f"{key} {_shown(before)} (now {_shown(after)})")
    return out


def check_resume(
    recorded: Mapping[str, Any] | None,
    now: Mapping[str, Any],
    where: str | os.PathLike[str],
    remedy: str,
) -> None:
    """Refuse to resume ``where`` when its ``recorded`` settings differ from ``now``'s.

    Args:
        recorded: the settings the folder was made with, or None for a new folder.
        now: this run's settings.
        where: the output folder (or file), named in the message.
        remedy: what the user can do instead, e.g. ``"use another --out"``.

    Raises:
        UsageError: one line naming each key that differs, with both values.
    """
    if recorded is None:
        return
    changed = differences(recorded, now)
    if changed:
        raise UsageError(
            f"{Path(where)} was made with other settings: {'; '.join(changed)}; {remedy}"
        )


@dataclass(frozen=True)
class Skipped:
    """One row of ``skipped.csv``: an item, or a part of it, that gave no result, and why.

    Args:
        item: the item's name (a video, a run, a fold).
        reason: a short reason from a fixed set of the command's (``unlabelled``,
            ``error``, ...), for counting.
        detail: the specifics, e.g. an exception's last line.
        part: the part of the item, e.g. a segment ``12-16`` (empty: the whole item).
        outcome: ``failed`` (the item broke) or ``skipped`` (its input says so).
    """

    item: str
    reason: str
    detail: str = ""
    part: str = ""
    outcome: str = "failed"

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {self.outcome!r}")


OUTCOMES = ("failed", "skipped")
SKIPPED_COLUMNS = ("item", "part", "outcome", "reason", "detail")


def read_skipped(path: str | os.PathLike[str]) -> list[Skipped]:
    """The rows of a ``skipped.csv`` (none when there is no file)."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = set(SKIPPED_COLUMNS) - set(reader.fieldnames or ())
        if missing:
            raise UsageError(f"{path}: not a skipped.csv of this version (no {sorted(missing)})")
        return [Skipped(**{k: row[k] for k in SKIPPED_COLUMNS}) for row in reader]


def write_skipped(path: str | os.PathLike[str], rows: Iterable[Skipped]) -> None:
    """Write ``rows`` to ``path`` atomically, sorted by item and part."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, SKIPPED_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in sorted(rows, key=lambda r: (r.item, _part_key(r.part))):
        writer.writerow(asdict(row))
    atomic_write_text(path, buffer.getvalue())


def _part_key(part: str) -> tuple[float, str]:
    head = part.split("-", 1)[0]
    try:
        return float(head), part
    except ValueError:
        return float("-inf"), part


def start_over(out: str | os.PathLike[str], *made_by: str) -> None:
    """Delete ``out`` for a fresh start (``--fresh``): only a folder a job made, one that
    holds ``job.json`` or one of ``made_by`` (the files an older version of the command
    wrote); a missing or empty folder is left as it is (nothing in it to lose).

    Raises:
        UsageError: ``out`` holds other files, which ``--fresh`` must not delete.
    """
    out = Path(out)
    if not out.exists() or (out.is_dir() and not any(out.iterdir())):
        return
    if not out.is_dir() or not any((out / name).exists() for name in (Job.RECORD, *made_by)):
        raise UsageError(
            f"{out} is not a folder this command made (no {Job.RECORD}); --fresh deletes only those"
        )
    shutil.rmtree(out)


class Job:
    """A long command's run in one output folder: its settings, plan, failures and exit code.

    Args:
        out: the output folder (made if missing).
        command: the command's module, recorded (``envcomplex.prepare``).
        settings: everything that shapes a result, as JSON-able values.
        fresh: start over: the record is replaced and every item planned again.
        remedy: what the refusal suggests, e.g. ``"use another --out"``.
        recorded: the settings an older version of the command recorded elsewhere, used
            when the folder has no ``job.json`` yet.
        option: the option naming ``out``, for its error messages.

    Raises:
        UsageError: ``out`` was made with other settings (each key named with both values),
            or is not a folder that can be written.
    """

    RECORD = "job.json"
    SKIPPED = "skipped.csv"

    def __init__(
        self,
        out: str | os.PathLike[str],
        command: str,
        settings: Mapping[str, Any],
        *,
        fresh: bool = False,
        remedy: str = "use another --out",
        recorded: Mapping[str, Any] | None = None,
        option: str = "--out",
    ) -> None:
        self.out = Path(out)
        self.command = command
        self.settings = settings_record(settings)
        self.fresh = fresh
        own = self.recorded()
        if not fresh:
            check_resume(own or recorded, self.settings, self.out, remedy)
        make_out_dir(self.out, option)
        if fresh or own is None:  # written once: again only for a fresh start
            atomic_write_json(
                self.out / self.RECORD, {"command": command, "settings": self.settings}
            )
        self.rows: list[Skipped] = [] if fresh else read_skipped(self.out / self.SKIPPED)

    def recorded(self) -> dict[str, Any] | None:
        """The settings ``job.json`` holds, or None when there is none."""
        return self.read_record(self.out)

    @classmethod
    def read_record(cls, out: str | os.PathLike[str]) -> dict[str, Any] | None:
        """The settings ``out/job.json`` holds, or None when there is none (for a command
        that only reads a folder, and checks it without writing)."""
        path = Path(out) / cls.RECORD
        if not path.is_file():
            return None
        try:
            return dict(json.loads(path.read_text(encoding="utf-8"))["settings"])
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise UsageError(f"{path} is unreadable: {e}; use another --out") from None

    def plan(
        self, items: Iterable[T], key: Callable[[T], str], done: Callable[[T], bool]
    ) -> list[T]:
        """The items still to do, in order (all of them with ``fresh``); the rows an earlier
        run listed for them are dropped, to be listed anew."""
        pending = [item for item in items if self.fresh or not done(item)]
        redone = {key(item) for item in pending}
        self.rows = [row for row in self.rows if row.item not in redone]
        return pending

    def fail(self, item: str, reason: str, detail: str = "", part: str = "") -> None:
        """List ``item`` (or its ``part``) as failed, and save the list."""
        self.add([Skipped(item, reason, detail, part, "failed")])

    def skip(self, item: str, reason: str, detail: str = "", part: str = "") -> None:
        """List ``item`` (or its ``part``) as skipped by its input, and save the list."""
        self.add([Skipped(item, reason, detail, part, "skipped")])

    def add(self, rows: Iterable[Skipped], save: bool = True) -> None:
        """List ``rows``; ``save`` writes ``skipped.csv`` now (else at :meth:`finish`)."""
        self.rows.extend(rows)
        if save:
            self.save()

    def save(self) -> None:
        """Write ``skipped.csv`` atomically."""
        write_skipped(self.out / self.SKIPPED, self.rows)

    def failed(self) -> list[Skipped]:
        """The rows of items that failed, this run's and those kept from earlier runs."""
        return [row for row in self.rows if row.outcome == "failed"]

    def counts(self) -> dict[str, int]:
        """Rows by reason, sorted: what a summary prints."""
        out: dict[str, int] = {}
        for row in self.rows:
            out[row.reason] = out.get(row.reason, 0) + 1
        return dict(sorted(out.items()))

    def progress(self, total: int, desc: str, unit: str, disable: bool = False) -> Any:
        """A progress bar (tqdm) for ``total`` items."""
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit=unit, disable=disable)

    def finish(self) -> int:
        """Save ``skipped.csv`` and give the exit code: 0 when no item failed, else 1."""
        self.save()
        return 1 if self.failed() else 0


__all__ = [
    "NOT_RECORDED",
    "OUTCOMES",
    "SKIPPED_COLUMNS",
    "Job",
    "Skipped",
    "check_resume",
    "differences",
    "file_sha256",
    "read_skipped",
    "settings_record",
    "start_over",
    "write_skipped",
]
