"""The original YOLOv3 through OpenCV's DNN module (backend ``darknet``).

The user supplies the network: ``yolov3.cfg``, ``yolov3.weights`` and the class names
(``coco.names``, one per line); nothing is downloaded. Frames go through the network in
batches of ``batch_size`` (one 4 s segment's 12 keyframes by default), resized to
``input_size`` square, or with ``keep_aspect`` to ``input_size`` on the frame's longer side
and its other side scaled alike, rounded up to a multiple of 32 (416x256 for a 16:9 frame:
Darknet's letterbox keeps the aspect ratio the same way, but pads the rest of the square,
and the network's time grows with the padded pixels). No padding either way, so the
network's relative boxes map straight back to each frame's pixels. A box is kept when its best class score (objectness times class
probability, as OpenCV's YOLO layer reports it) reaches ``conf_threshold``; then
non-maximum suppression per class at ``nms_threshold`` IoU. ``classes`` filters the
classes kept (``"road"`` by default: road users, traffic control and animals, see
:mod:`envcomplex.detection.classes`; ``"all"``; or a comma-separated list), and the
boxes' categories are the canonical spellings (``motorbike`` comes out ``motorcycle``).

``make_detector("yolov3-tiny")`` is the original Darknet YOLOv3-tiny (COCO), with its files
from the cache that ``python -m envcomplex.detection.fetch yolov3-tiny`` fills (or from
``model_dir=``), Darknet's own detection threshold 0.25 and ``keep_aspect``. The paper's
full YOLOv3 is the same backend given its files::

    python -m envcomplex.prepare ... --detector darknet --detector-arg cfg=yolov3.cfg \\
        --detector-arg weights=yolov3.weights --detector-arg names=coco.names
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from envcomplex.detection.base import Detection
from envcomplex.detection.classes import canonical_class, parse_class_filter
from envcomplex.detection.fetch import model_files


@dataclass(frozen=True)
class DarknetConfig:
    """Arguments of the ``darknet`` backend (strings from the command line are converted).

    Attributes:
        cfg, weights, names: the Darknet network description, its weights, the class names.
        conf_threshold: minimum class score of a box, in ``[0, 1]``.
        nms_threshold: IoU above which the weaker of two same-class boxes is dropped.
        input_size: network input side [px], a multiple of 32 (416 for YOLOv3); the longer
            side when ``keep_aspect``.
        keep_aspect: scale the frame's shorter side like its longer one, rounded up to a
            multiple of 32, instead of stretching the frame to a square.
        batch_size: frames per forward pass.
        classes: ``"road"``, ``"all"`` or comma-separated class names to keep.
    """

    cfg: str
    weights: str
    names: str
    conf_threshold: float = 0.5
    nms_threshold: float = 0.4
    input_size: int = 416
    keep_aspect: bool = False
    batch_size: int = 12
    classes: str = "road"

    def __post_init__(self) -> None:
        parse_class_filter(self.classes)  # a bad value fails here
        object.__setattr__(self, "keep_aspect", _as_bool("keep_aspect", self.keep_aspect))
        for name, kind in (
            ("conf_threshold", float),
            ("nms_threshold", float),
            ("input_size", int),
            ("batch_size", int),
        ):
            value = getattr(self, name)
            try:
                object.__setattr__(self, name, kind(value))
            except (TypeError, ValueError):
                raise ValueError(f"darknet {name} must be {kind.__name__}, got {value!r}") from None
        for name in ("cfg", "weights", "names"):
            path = Path(getattr(self, name))
            if not path.is_file():
                raise ValueError(f"darknet {name}: no such file {path}")
            object.__setattr__(self, name, str(path))
        if not (0 <= self.conf_threshold <= 1 and 0 <= self.nms_threshold <= 1):
            raise ValueError(
                f"darknet thresholds must lie in [0, 1], got conf {self.conf_threshold}, "
                f"nms {self.nms_threshold}"
            )
        if self.input_size < 32 or self.input_size % 32 or self.batch_size < 1:
            raise ValueError(
                f"darknet input_size must be a multiple of 32 and batch_size >= 1, got "
                f"{self.input_size}, {self.batch_size}"
            )

    def network_size(self, width: int, height: int) -> tuple[int, int]:
        """The network input ``(width, height)`` [px] for a ``width`` x ``height`` frame."""
        side = self.input_size
        if not self.keep_aspect:
            return side, side
        if width >= height:
            return side, -(-side * height // (32 * width)) * 32  # rounded up
        return -(-side * width // (32 * height)) * 32, side

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> DarknetConfig:
        """Build from keyword arguments, rejecting unknown keys by name."""
        known = [f.name for f in fields(cls)]
        unknown = [k for k in kwargs if k not in known]
        if unknown:
            raise TypeError(f"unknown darknet argument(s) {unknown}; known: {', '.join(known)}")
        missing = [k for k in ("cfg", "weights", "names") if k not in kwargs]
        if missing:
            raise TypeError(f"darknet needs argument(s) {missing} (paths to the user's files)")
        return cls(**kwargs)


def _as_bool(name: str, value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"darknet {name} must be true or false, got {value!r}")


class DarknetDetector:
    """YOLOv3 (or any Darknet YOLO) run with ``cv2.dnn``; see the module docstring.

    Example:
        >>> det = DarknetDetector(cfg="yolov3.cfg", weights="yolov3.weights",
        ...                       names="coco.names")  # doctest: +SKIP
        >>> [len(d) for d in det.detect(frames)]  # doctest: +SKIP
        [7, 5, 6]
    """

    needs_pixels = True

    def __init__(self, **kwargs: Any) -> None:
        self.config = DarknetConfig.from_kwargs(kwargs)
        self.names = [
            line.strip()
            for line in Path(self.config.names).read_text().splitlines()
            if line.strip()
        ]
        if not self.names:
            raise ValueError(f"darknet names: {self.config.names} lists no class")
        try:
            self.net = cv2.dnn.readNetFromDarknet(self.config.cfg, self.config.weights)
        except cv2.error as e:
            raise ValueError(
                f"OpenCV cannot load the Darknet network {self.config.cfg} with "
                f"{self.config.weights}: {e}"
            ) from None
        self.outputs = list(self.net.getUnconnectedOutLayersNames())
        self.categories = [canonical_class(n) for n in self.names]
        keep = parse_class_filter(self.config.classes)
        self._kept_class = np.array([keep is None or c in keep for c in self.categories])
        self.description = f"darknet {Path(self.config.weights).name} ({self.settings})"

    @property
    def settings(self) -> str:
        """What the boxes depend on besides the network, in words."""
        c = self.config
        shape = f"{c.input_size}, aspect kept" if c.keep_aspect else str(c.input_size)
        return f"conf {c.conf_threshold:g}, input {shape}, classes {c.classes}"

    def _forward(self, frames: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Rows ``(R, 5 + C)`` of each frame: relative cx, cy, w, h, objectness, scores."""
        height, width = frames[0].shape[:2]
        size = self.config.network_size(width, height)
        blob = cv2.dnn.blobFromImages(list(frames), 1 / 255.0, size, swapRB=True, crop=False)
        self.net.setInput(blob)
        outs = self.net.forward(self.outputs)
        per_layer = [o.reshape(len(frames), -1, o.shape[-1]) for o in outs]  # (B, R, 5 + C)
        rows = [np.concatenate([o[b] for o in per_layer]) for b in range(len(frames))]
        if rows and rows[0].shape[1] - 5 != len(self.names):
            raise ValueError(
                f"the network predicts {rows[0].shape[1] - 5} classes but "
                f"{self.config.names} lists {len(self.names)}"
            )
        return rows

    def _select(self, rows: np.ndarray, width: int, height: int) -> Detection:
        scores = rows[:, 5:]
        cls = scores.argmax(axis=1)
        conf = scores[np.arange(len(rows)), cls]
        keep = (conf >= max(self.config.conf_threshold, 1e-6)) & self._kept_class[cls]
        rows, cls, conf = rows[keep], cls[keep], conf[keep]
        if not len(rows):
            return Detection.empty()
        cx, cy = rows[:, 0] * width, rows[:, 1] * height
        half_w, half_h = rows[:, 2] * width / 2, rows[:, 3] * height / 2
        boxes = np.stack([cx - half_w, cy - half_h, cx + half_w, cy + half_h], axis=1)
        boxes = np.clip(boxes, 0, [width, height, width, height])  # before NMS: IoU as kept
        rects = np.column_stack([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]]).astype(np.float64)
        picked = cv2.dnn.NMSBoxesBatched(
            rects.tolist(),
            conf.astype(float).tolist(),
            cls.astype(int).tolist(),
            self.config.conf_threshold,
            self.config.nms_threshold,
        )
        picked = np.asarray(picked, dtype=np.int64).reshape(-1)
        picked = picked[np.argsort(-conf[picked], kind="stable")]
        boxes = boxes[picked]
        return Detection(boxes, [self.categories[c] for c in cls[picked]], conf[picked])

    def detect(self, frames: Sequence[np.ndarray]) -> list[Detection]:
        """One :class:`Detection` per BGR frame, boxes in that frame's pixels."""
        out: list[Detection] = []
        step = self.config.batch_size
        for i in range(0, len(frames), step):
            batch = frames[i : i + step]
            shapes = [frame.shape[:2] for frame in batch]
            # one network size per forward pass: a batch of mixed shapes goes frame by frame
            groups = [batch] if len(set(shapes)) == 1 else [[frame] for frame in batch]
            for group in groups:
                for frame, rows in zip(group, self._forward(group)):
                    out.append(self._select(rows, frame.shape[1], frame.shape[0]))
        return out


# Darknet's own -thresh; the frame's aspect kept (416x256 for 16:9), as Darknet's letterbox
# keeps it, without the padding: 20 % less time per keyframe for about as many boxes
YOLOV3_TINY_DEFAULTS: dict[str, Any] = {"conf_threshold": 0.25, "keep_aspect": True}


def yolov3_tiny(model_dir: str | None = None, **kwargs: Any) -> DarknetDetector:
    """The original Darknet YOLOv3-tiny (COCO) from the cache (or ``model_dir``).

    Other keyword arguments are :class:`DarknetConfig`'s (``conf_threshold``, ``classes``,
    ...). Raises :class:`~envcomplex.detection.fetch.FetchError` naming the missing files
    and the command that fetches them.
    """
    for key in ("cfg", "weights", "names"):
        if key in kwargs:
            raise TypeError(f"yolov3-tiny brings its own {key}; use the darknet backend for others")
    files = model_files("yolov3-tiny", model_dir)
    detector = DarknetDetector(
        cfg=str(files["yolov3-tiny.cfg"]),
        weights=str(files["yolov3-tiny.weights"]),
        names=str(files["coco.names"]),
        **{**YOLOV3_TINY_DEFAULTS, **kwargs},
    )
    detector.description = f"yolov3-tiny (Darknet, COCO; {detector.settings})"
    return detector


__all__ = ["YOLOV3_TINY_DEFAULTS", "DarknetConfig", "DarknetDetector", "yolov3_tiny"]
