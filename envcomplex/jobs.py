"""What a resumable job records about itself, and the rule that keeps a resume from mixing.

A long command writes its results into one output folder and, rerun on that folder, goes
on where it stopped. That is only safe when everything that shapes a result is the same as
before, so a job records those settings once (:func:`settings_record`: plain JSON values)
and a resume compares them (:func:`check_resume`): any difference is refused with one
``error:`` line (a :class:`~envcomplex.cli.UsageError`) that names each differing key with
both values, before any work starts. Settings that do not shape a result (workers,
progress bars, which videos to do now) are not recorded.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from envcomplex.cli import UsageError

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


__all__ = ["NOT_RECORDED", "check_resume", "differences", "file_sha256", "settings_record"]
