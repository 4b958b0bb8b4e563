"""Pictures of a prediction: ``timeline.png`` and ``annotated.mp4`` (:mod:`envcomplex.predict`).

:func:`plot_timeline` draws the level of every segment, its probabilities and the boxes
per keyframe by Table I group over the video's time; a segment out of the classifier's reach
is hatched grey, with the reason. :func:`write_annotated_video` plays
the video back (at most 960 px wide) with the latest keyframe's boxes and heat map drawn
in, the segment's level written at the top (with ``OUT OF REACH`` and the first reason
where it is), and a timeline bar of all levels at the bottom (out-of-reach segments
crossed) with a cursor at the current frame. The video is MPEG-4 Part 2 (``mp4v``), the one encoder
OpenCV's wheels carry; VLC, mpv and most players show it, some browsers do not.
"""

from __future__ import annotations

import bisect
import os
from pathlib import Path

import cv2
import numpy as np

from envcomplex.detection.classes import OTHER, VEHICLE_OR_CONTROL, VULNERABLE, table_i_group
from envcomplex.heatmap import heat_map, render_overlay
from envcomplex.plotting import pyplot, save_png
from envcomplex.prediction import VideoPrediction
from envcomplex.reach import test_of

LEVEL_BGR = ((76, 175, 80), (59, 235, 255), (0, 193, 255), (34, 87, 255), (54, 67, 244))
GROUP_BGR = {VULNERABLE: (60, 60, 255), VEHICLE_OR_CONTROL: (0, 220, 255), OTHER: (200, 200, 200)}
MAX_WIDTH = 960
_BAR_H = 28
_HEAT_SIZE = (128, 72)


def _rgb(bgr: tuple[int, int, int]) -> tuple[float, float, float]:
    return (bgr[2] / 255, bgr[1] / 255, bgr[0] / 255)


def plot_timeline(
    prediction: VideoPrediction, path: str | os.PathLike[str], simulator: bool = False
) -> Path:
    """Write ``timeline.png``: levels, probabilities and boxes per keyframe over time."""
    plt = pyplot()
    segs = prediction.segments
    fig, axes = plt.subplots(3, 1, figsize=(10, 6.5), sharex=True, dpi=110)
    ax = axes[0]
    for s in segs:
        ax.barh(s.level, s.end_s - s.start_s, left=s.start_s, height=0.8,
                color=_rgb(LEVEL_BGR[s.level]), edgecolor="black", linewidth=0.5)  # fmt: skip
    mids = [(s.start_s + s.end_s) / 2 for s in segs]
    ax.plot(mids, [s.expected_level for s in segs], "k.-", label="expected level")
    outside = [s for s in segs if s.out_of_reach]
    for n, s in enumerate(outside):
        ax.axvspan(s.start_s, s.end_s, facecolor=(0.5, 0.5, 0.5, 0.15), hatch="//",
                   edgecolor=(0.4, 0.4, 0.4), linewidth=0,
                   label="out of the classifier's reach" if n == 0 else None)  # fmt: skip
    ax.set_ylim(-0.6, 4.6)
    ax.set_yticks(range(5))
    ax.set_ylabel("level")
    ax.legend(loc="upper right", fontsize=8)
    if outside:
        reasons = sorted({test_of(r) for s in outside for r in s.out_of_reach})
        ax.text(0.01, 0.97, f"{len(outside)} of {len(segs)} segments out of reach: "
                + "; ".join(reasons), transform=ax.transAxes, fontsize=7, va="top",
                color=(0.3, 0.3, 0.3))  # fmt: skip
    title = f"{Path(prediction.video).name}: predicted complexity per segment"
    if simulator:
        title += "\n(classifier trained in the simulator: not a real-world judgement)"
    ax.set_title(title, fontsize=10)

    ax = axes[1]
    probs = np.array([s.probs for s in segs])  # (S, 5)
    if len(segs):
        edges = np.array([[s.start_s, s.end_s] for s in segs]).reshape(-1)
        stacked = np.repeat(np.cumsum(probs, axis=1), 2, axis=0)  # (2S, 5)
        lower = np.zeros(len(edges))
        for k in range(probs.shape[1]):
            ax.fill_between(edges, lower, stacked[:, k], color=_rgb(LEVEL_BGR[k]),
                            label=f"p{k}", step=None)  # fmt: skip
            lower = stacked[:, k]
    ax.set_ylim(0, 1)
    ax.set_ylabel("probability")
    ax.legend(loc="upper right", fontsize=7, ncol=5)

    ax = axes[2]
    frames = sorted(prediction.keyframes)
    times = np.array(frames) / prediction.fps
    for group in (VULNERABLE, VEHICLE_OR_CONTROL, OTHER):
        counts = [
            sum(table_i_group(c) == group for c in prediction.keyframes[i].categories)
            for i in frames
        ]
        ax.plot(times, counts, ".-", color=_rgb(GROUP_BGR[group]), label=group)
    ax.set_ylabel("boxes per keyframe")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)


def _timeline_bar(prediction: VideoPrediction, width: int) -> np.ndarray:
    bar = np.full((_BAR_H, width, 3), 40, np.uint8)
    span = max(prediction.duration_s, 1e-6)
    for s in prediction.segments:
        x1, x2 = int(s.start_s / span * width), int(np.ceil(s.end_s / span * width))
        cv2.rectangle(bar, (x1, 4), (max(x2 - 1, x1), _BAR_H - 5), LEVEL_BGR[s.level], -1)
        cv2.putText(bar, str(s.level), (x1 + 3, _BAR_H - 9), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 0, 0), 1, cv2.LINE_AA)  # fmt: skip
        if s.out_of_reach:  # crossed: the level is not to be read
            cv2.line(bar, (x1, 4), (max(x2 - 1, x1), _BAR_H - 5), (90, 90, 90), 2)
            cv2.line(bar, (x1, _BAR_H - 5), (max(x2 - 1, x1), 4), (90, 90, 90), 2)
    return bar


def write_annotated_video(
    prediction: VideoPrediction, path: str | os.PathLike[str], simulator: bool = False
) -> Path:
    """Write ``annotated.mp4`` (see the module docstring), atomically."""
    path = Path(path)
    W, H = prediction.image_size
    scale = min(1.0, MAX_WIDTH / W)
    w, h = int(round(W * scale)) // 2 * 2, int(round(H * scale)) // 2 * 2
    bar = _timeline_bar(prediction, w)
    keyframes = sorted(prediction.keyframes)
    starts = [s.start_s for s in prediction.segments]
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(
        str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), prediction.fps, (w, h + _BAR_H)
    )
    if not writer.isOpened():
        raise OSError(f"{tmp}: OpenCV cannot write an mp4v video")
    cap = cv2.VideoCapture(prediction.video, cv2.CAP_FFMPEG)
    font = cv2.FONT_HERSHEY_SIMPLEX
    shown, heat, i = None, None, -1
    try:
        while True:
            ok, frame = cap.read()
            if not ok or frame is None:
                break
            i += 1
            if frame.shape[1] != W or frame.shape[0] != H:
                frame = cv2.resize(frame, (W, H))
            k = bisect.bisect_right(keyframes, i) - 1
            key = keyframes[max(k, 0)] if keyframes else None
            if key is not None and key != shown:
                d = prediction.keyframes[key]
                heat = heat_map(d.boxes, d.categories, (W, H), _HEAT_SIZE)
                shown = key
            small = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
            if heat is not None:
                small = render_overlay(small, heat, alpha=0.4)
                d = prediction.keyframes[shown]
                for box, category in zip(d.boxes * scale, d.categories):
                    x1, y1, x2, y2 = (int(round(v)) for v in box)
                    cv2.rectangle(small, (x1, y1), (x2, y2), GROUP_BGR[table_i_group(category)], 2)
            t = i / prediction.fps
            j = bisect.bisect_right(starts, t) - 1
            if j >= 0 and t < prediction.segments[j].end_s + 1 / prediction.fps:
                s = prediction.segments[j]
                text = f"{t:5.1f} s  level {s.level}  (expected {s.expected_level:.2f})"
                cv2.rectangle(small, (0, 0), (w, 26), (0, 0, 0), -1)
                cv2.putText(small, text, (8, 18), font, 0.55, LEVEL_BGR[s.level], 1, cv2.LINE_AA)
                if s.out_of_reach:
                    cv2.rectangle(small, (0, 26), (w, 46), (60, 60, 60), -1)
                    note = f"OUT OF REACH: {s.out_of_reach[0]}"[: max(w // 8, 20)]
                    cv2.putText(small, note, (8, 41), font, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
            if simulator:
                cv2.putText(small, "simulator-trained classifier: not a real-world judgement",
                            (8, h - 8), font, 0.45, (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
            strip = bar.copy()
            x = int(t / max(prediction.duration_s, 1e-6) * w)
            cv2.line(strip, (x, 0), (x, _BAR_H - 1), (255, 255, 255), 2)
            writer.write(np.concatenate([small, strip], axis=0))
    finally:
        cap.release()
        writer.release()
    os.replace(tmp, path)
    return path


__all__ = ["LEVEL_BGR", "plot_timeline", "write_annotated_video"]
