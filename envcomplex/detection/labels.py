"""Ground-truth boxes from files instead of a network (backend ``labels``).

One JSON file per video, ``<boxes_dir>/<video>.json``, in a Scalabel-like layout::

    {"name": "01b0505f-5f564e84",
     "frames": [{"index": 115,
                 "labels": [{"category": "car",
                             "box2d": {"x1": 10.0, "y1": 20.0, "x2": 50.0, "y2": 60.0},
                             "score": 1.0}]}]}

``index`` is the frame number in the video (0-based, at its frame rate), boxes are in
pixels of the decoded frame, ``score`` is optional (1), and labels without ``box2d``
(lanes, drivable areas) are ignored. ``prepare --detector labels`` reads
``BDD_ROOT/boxes`` unless ``--detector-arg boxes_dir=...`` says otherwise; the simulator's
dataset maker writes these files, so that no detector has to run. A keyframe absent from a
file is an error (``missing="error"``) or a frame without objects (``missing="empty"``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from envcomplex.detection.base import Detection


class BoxFileError(ValueError):
    """A box file is missing or malformed; the message names the file and the field."""


@runtime_checkable
class IndexedDetector(Protocol):
    """A detector that looks boxes up by video and frame index instead of by pixels."""

    needs_pixels: bool

    def detect_at(self, video: str, frame_indices: Sequence[int]) -> list[Detection]:
        """One ``Detection`` per frame index of ``video``."""
        ...


def _box(label: Any, where: str) -> tuple[list[float], str, float] | None:
    if not isinstance(label, dict):
        raise BoxFileError(f"{where}: expected an object, got {label!r}")
    if "box2d" not in label:
        return None
    category = label.get("category")
    if not isinstance(category, str) or not category:
        raise BoxFileError(f"{where}.category: expected a non-empty string, got {category!r}")
    box = label["box2d"]
    try:
        coords = [float(box[k]) for k in ("x1", "y1", "x2", "y2")]
    except (TypeError, KeyError, ValueError):
        raise BoxFileError(f"{where}.box2d: expected numbers x1, y1, x2, y2, got {box!r}") from None
    if not np.isfinite(coords).all() or coords[2] < coords[0] or coords[3] < coords[1]:
        raise BoxFileError(f"{where}.box2d: needs finite x1 <= x2 and y1 <= y2, got {coords}")
    score = label.get("score", 1.0)
    if isinstance(score, bool) or not isinstance(score, (int, float)) or not 0 <= score <= 1:
        raise BoxFileError(f"{where}.score: expected a number in [0, 1], got {score!r}")
    return coords, category, float(score)


def read_box_file(path: str | Path, video: str | None = None) -> dict[int, Detection]:
    """The detections of every frame in a box file, by frame index.

    Raises:
        BoxFileError: missing file, bad JSON, a wrong ``name``, or a malformed field.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BoxFileError(f"{path}: no box file for this video") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise BoxFileError(f"{path}: cannot read: {e}") from None
    if not isinstance(data, dict) or not isinstance(data.get("frames"), list):
        raise BoxFileError(f"{path}: field 'frames': expected a list")
    if video is not None and data.get("name", video) != video:
        raise BoxFileError(f"{path}: field 'name' is {data.get('name')!r}, expected {video!r}")
    frames: dict[int, Detection] = {}
    for i, frame in enumerate(data["frames"]):
        where = f"{path}: frames[{i}]"
        index = frame.get("index") if isinstance(frame, dict) else None
        if isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise BoxFileError(f"{where}.index: expected an int >= 0, got {index!r}")
        if index in frames:
            raise BoxFileError(f"{where}.index: frame {index} is listed twice")
        labels = frame.get("labels", [])
        if not isinstance(labels, list):
            raise BoxFileError(f"{where}.labels: expected a list")
        found = [_box(label, f"{where}.labels[{j}]") for j, label in enumerate(labels)]
        found = [f for f in found if f is not None]
        frames[index] = Detection(
            np.array([f[0] for f in found], dtype=np.float32).reshape(-1, 4),
            [f[1] for f in found],
            np.array([f[2] for f in found], dtype=np.float32),
        )
    return frames


class LabelsDetector:
    """Boxes read from ``<boxes_dir>/<video>.json`` (format in the module docstring)."""

    needs_pixels = False

    def __init__(self, boxes_dir: str | Path, missing: str = "error") -> None:
        if missing not in ("error", "empty"):
            raise ValueError(f"labels missing must be 'error' or 'empty', got {missing!r}")
        self.boxes_dir = Path(boxes_dir)
        if not self.boxes_dir.is_dir():
            raise ValueError(f"labels boxes_dir: no such folder {self.boxes_dir}")
        self.missing = missing
        self._cached: tuple[str, dict[int, Detection]] | None = None

    def detect(self, frames: Sequence[np.ndarray]) -> list[Detection]:
        raise TypeError("the labels detector looks boxes up by frame index: call detect_at")

    def detect_at(self, video: str, frame_indices: Sequence[int]) -> list[Detection]:
        if self._cached is None or self._cached[0] != video:
            self._cached = (video, read_box_file(self.boxes_dir / f"{video}.json", video))
        frames = self._cached[1]
        out = []
        for index in frame_indices:
            found = frames.get(int(index))
            if found is None:
                if self.missing == "error":
                    raise BoxFileError(
                        f"{self.boxes_dir / f'{video}.json'}: no entry for frame {int(index)}"
                    )
                found = Detection.empty()
            out.append(found)
        return out


__all__ = ["BoxFileError", "IndexedDetector", "LabelsDetector", "read_box_file"]
