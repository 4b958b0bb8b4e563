"""Keyframes: 12 evenly spaced frames of each 4-second segment, in one decoding pass.

Keyframe ``k`` of ``n`` in a segment ``[start_s, end_s)`` is the frame shown at the centre
of the ``k``-th of ``n`` equal parts, ``t = start_s + (k + 0.5) (end_s - start_s) / n``,
that is frame ``floor(t * fps)``. A 4 s segment at 30 fps gives frames 5, 15, ..., 115.

:class:`KeyframeReader` reads a video once from the start: every frame is grabbed (the
codec needs them), but only keyframes are converted to BGR images (``retrieve``), and
decoding stops after the last keyframe needed. Each segment is handed out as soon as its
last keyframe is decoded, so a long video never holds more than one segment of images.
Rotated videos come out upright (OpenCV applies the rotation tag), and the image size is
that of the decoded frames, not the container's header. A video that ends early (short or
truncated) simply yields fewer segments; :attr:`KeyframeReader.frames_read` says where.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

N_KEYFRAMES = 12


class VideoError(ValueError):
    """A video cannot be opened or decoded (the message names the file)."""


def keyframe_times(start_s: float, end_s: float, n: int = N_KEYFRAMES) -> np.ndarray:
    """The ``n`` keyframe times of a segment, in seconds from the video start."""
    if not end_s > start_s or n < 1:
        raise ValueError(f"need end_s > start_s and n >= 1, got {start_s}, {end_s}, {n}")
    return start_s + (np.arange(n) + 0.5) * (end_s - start_s) / n


def keyframe_indices(start_s: float, end_s: float, fps: float, n: int = N_KEYFRAMES) -> np.ndarray:
    """The frame index of each keyframe at ``fps`` frames per second, ``(n,)`` int64."""
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    return np.floor(keyframe_times(start_s, end_s, n) * fps + 1e-6).astype(np.int64)


@dataclass(frozen=True)
class VideoProbe:
    """What a video's header says (frame count and size may be wrong for damaged files)."""

    path: str
    fps: float
    n_frames: int
    width: int
    height: int

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps


def _open(path: Path) -> cv2.VideoCapture:
    if not path.is_file():
        raise VideoError(f"{path}: no such video file")
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        cap.release()
        raise VideoError(f"{path}: OpenCV cannot open it (unreadable or truncated)")
    return cap


def _fps(cap: cv2.VideoCapture, path: Path) -> float:
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    if not (math.isfinite(fps) and 0 < fps < 1000):
        raise VideoError(f"{path}: frame rate {fps!r} in the header is not usable")
    return fps


def probe_video(path: str | os.PathLike[str]) -> VideoProbe:
    """Frame rate, frame count and size from the header, without decoding.

    Raises:
        VideoError: the file is missing, cannot be opened, or has no usable frame rate.
    """
    path = Path(path)
    cap = _open(path)
    try:
        return VideoProbe(
            path=str(path),
            fps=_fps(cap, path),
            n_frames=max(int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), 0),
            width=int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            height=int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
    finally:
        cap.release()


@dataclass(frozen=True)
class SegmentFrames:
    """The keyframes of one segment.

    Attributes:
        index: position of the segment in the ``windows`` given to the reader.
        frame_indices: ``(n,)`` frame index of each keyframe.
        frames: the BGR ``(H, W, 3)`` images, or ``None`` when pixels were not asked for.
        image_size: ``(W, H)`` of the decoded frames.
    """

    index: int
    start_s: float
    end_s: float
    frame_indices: np.ndarray
    frames: list[np.ndarray] | None
    image_size: tuple[int, int]


class KeyframeReader:
    """One decoding pass over a video, handing out the keyframes of many segments.

    Example:
        >>> import tempfile
        >>> from envcomplex.data.synthetic import write_video
        >>> tmp = tempfile.TemporaryDirectory()  # a 9 s, 30 fps test video is made in it
        >>> reader = KeyframeReader(write_video(f"{tmp.name}/clip.mov", 9.0, 30.0, (128, 72)))
        >>> for seg in reader.segments([(0, 4), (4, 8)]):
        ...     len(seg.frames), seg.image_size
        (12, (128, 72))
        (12, (128, 72))
        >>> tmp.cleanup()
    """

    def __init__(self, path: str | os.PathLike[str], n_keyframes: int = N_KEYFRAMES) -> None:
        self.path = Path(path)
        self.n_keyframes = n_keyframes
        self.frames_read = 0  # frames decoded by the last pass
        self.fps = probe_video(self.path).fps

    @property
    def seconds_read(self) -> float:
        """How far the last pass got into the video, in seconds."""
        return self.frames_read / self.fps

    def segments(
        self, windows: Sequence[tuple[float, float]], pixels: bool = True
    ) -> Iterator[SegmentFrames]:
        """Yield each segment of ``windows`` (``(start_s, end_s)`` pairs) once it is decoded.

        Segments come in the order their last keyframe appears; those the video ends before
        are not yielded. ``pixels=False`` decodes without converting keyframes to images
        (for detectors that do not look at them).

        Raises:
            VideoError: the video cannot be opened or not even its first frame decoded.
        """
        wanted: dict[int, list[tuple[int, int]]] = {}  # frame -> [(segment, slot)]
        indices = []
        for s, (start_s, end_s) in enumerate(windows):
            idx = keyframe_indices(start_s, end_s, self.fps, self.n_keyframes)
            indices.append(idx)
            for slot, i in enumerate(idx):
                wanted.setdefault(int(i), []).append((s, slot))
        missing = [len(set(idx.tolist())) for idx in indices]  # distinct frames still needed
        images: dict[int, list[np.ndarray | None]] = {}
        last = max(wanted) if wanted else -1
        self.frames_read = 0
        cap = _open(self.path)
        try:
            if not cap.grab():
                raise VideoError(f"{self.path}: not a single frame can be decoded")
            ok, first = cap.retrieve()
            if not ok or first is None:
                raise VideoError(f"{self.path}: not a single frame can be decoded")
            size = (int(first.shape[1]), int(first.shape[0]))
            frame_no = 0
            while True:
                self.frames_read = frame_no + 1
                if frame_no in wanted:
                    image = first if frame_no == 0 else None
                    if pixels and image is None:
                        ok, image = cap.retrieve()
                        if not ok or image is None:
                            self.frames_read = frame_no
                            return
                    for s, slot in wanted[frame_no]:
                        images.setdefault(s, [None] * self.n_keyframes)[slot] = image
                    for s in {s for s, _ in wanted[frame_no]}:
                        missing[s] -= 1
                        if missing[s] == 0:
                            start_s, end_s = windows[s]
                            yield SegmentFrames(
                                s,
                                float(start_s),
                                float(end_s),
                                indices[s],
                                images.pop(s) if pixels else None,
                                size,
                            )
                            images.pop(s, None)
                if frame_no >= last or not cap.grab():
                    return
                frame_no += 1
        finally:
            cap.release()


__all__ = [
    "N_KEYFRAMES",
    "KeyframeReader",
    "SegmentFrames",
    "VideoError",
    "VideoProbe",
    "keyframe_indices",
    "keyframe_times",
    "probe_video",
]
