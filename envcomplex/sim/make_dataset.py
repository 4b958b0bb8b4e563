"""``python -m envcomplex.sim.make_dataset``: a BDD100K-format dataset made by the simulator.

    python -m envcomplex.sim.make_dataset --videos 800 --out DIR [--workers N] [--backend ray]

Video ``k`` is one drive (:mod:`envcomplex.sim.drive`) with seed ``--seed + k``, written as
BDD100K lays it out, so that ``python -m envcomplex.prepare`` reads it::

    DIR/videos/train/<name>.mov   the dashcam (DashcamRenderer), --fps, cv2 'mp4v'
    DIR/info/train/<name>.json    GPS/IMU of a phone on the dashboard (envcomplex.sim.phone)
    DIR/boxes/<name>.json         the oracle's boxes of every frame (prepare --detector labels)
    DIR/scores/<name>.json        the drive and its segments' rubric features and scores
    DIR/labels.csv                video,start_s,end_s,complexity,driving from the rubric
    DIR/rubric.json, rubric.png   thresholds, level frequencies, the scores' histogram
    DIR/skipped.csv               videos that gave no clip, with the reason (envcomplex.jobs)
    DIR/job.json                  the command and its settings, written once
    DIR/dataset.json              the settings and the number of videos, for readers

Labels are the rubric's (:mod:`envcomplex.sim.rubric`): each 4 s segment is scored on the
oracle's boxes of its 12 keyframes (the frames ``prepare`` takes) and its crash flag, and
the thresholds are calibrated on *all* segments to the paper's Table II, so ``labels.csv``
and ``rubric.json`` are rewritten from the score files at the end of every run.
Each video is made in a temporary folder of its worker (a spawned process or, with
``--backend ray``, a Ray task on any node: docs/cluster.md) and its files are written here.
Resumable: a video whose score file exists is done (written last, every file atomically);
videos that gave no clip are listed and retried; ``--videos`` may grow between runs; a rerun
with other settings is refused, naming each (:class:`envcomplex.jobs.Job`). Exit status 0,
1 when a video failed with an error (or none was made), 2 for bad input. The simulation
rate, the drivers and the phone model: docs/simulator.md ("The simulated dataset").
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import logging
import math
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from envcomplex.cli import (
    ArgumentParser,
    UsageError,
    at_least,
    check_env_id,
    make_out_dir,
    run,
)
from envcomplex.config import reject_unknown_keys
from envcomplex.data.keyframes import keyframe_indices
from envcomplex.detection.base import Detection
from envcomplex.detection.labels import read_box_file
from envcomplex.io import atomic_write_json, atomic_write_text
from envcomplex.jobs import Job, start_over
from envcomplex.parallel import Backend, add_backend_arguments, read_folder, run_tasks, write_folder
from envcomplex.plotting import pyplot, save_png
from envcomplex.sim.camera import parse_frame_size
from envcomplex.sim.drive import (
    EGO_KINDS,
    DriveConfig,
    DriveError,
    Segment,
    crashed_by,
    drive,
    make_env,
)
from envcomplex.sim.phone import BASE_EPOCH_MS, PhoneModel, phone_info
from envcomplex.sim.rubric import (
    DEFAULT_THRESHOLDS,
    TABLE_II_FREQUENCIES,
    calibrate_thresholds,
    features_score,
    keyframe_view,
    score_to_level,
    window_features,
)

log = logging.getLogger(__name__)

MIN_CALIBRATION_SEGMENTS = 20
_SALT_CHOICE, _SALT_PHONE = 0xC401CE, 0xF0E


@dataclass(frozen=True)
class DatasetConfig:
    """What every video of a dataset is made with (``videos`` may grow between runs)."""

    seconds: float = 40.0  # clip length [s]
    fps: int = 30  # video frame rate [Hz]
    width: int = 640  # [px]
    height: int = 360  # [px]
    sim_hz: int = 15  # simulation rate [Hz]
    envs: tuple[str, ...] = ("highway-fast-v0",)
    ego_mix: tuple[float, float, float] = (0.4, 0.3, 0.3)  # idm, random, scripted
    seed: int = 0
    split: str = "train"
    segment_s: float = 4.0  # [s]

    def __post_init__(self) -> None:
        for name in ("fps", "width", "height", "sim_hz"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if min(self.width, self.height) < 16:
            raise ValueError(f"the frame must be at least 16x16 px, got {self.width}x{self.height}")
        if not self.seconds >= self.segment_s > 0:
            raise ValueError(f"seconds must be >= {self.segment_s:g}, got {self.seconds}")
        p = np.asarray(self.ego_mix, dtype=float)
        if p.shape != (len(EGO_KINDS),) or (p < 0).any() or not math.isclose(p.sum(), 1.0):
            raise ValueError(
                f"ego_mix must be {len(EGO_KINDS)} shares for {EGO_KINDS} summing to 1, "
                f"got {self.ego_mix}"
            )
        if not self.envs:
            raise ValueError("envs must name at least one highway-env id")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> DatasetConfig:
        """From ``dataset.json``; an unknown key raises ``TypeError`` naming it."""
        reject_unknown_keys(cls, values, "dataset setting")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def video_name(seed: int, k: int) -> str:
    """The BDD-like stem of video ``k`` of a dataset made with ``seed``."""
    return f"sim{seed:05d}-{k:08x}"


def video_plan(config: DatasetConfig, k: int) -> DriveConfig:
    """The drive of video ``k``: its env and ego drawn from its seed."""
    seed = config.seed + k
    rng = np.random.default_rng([seed, _SALT_CHOICE])
    env_id = str(config.envs[int(rng.integers(len(config.envs)))])
    ego = str(rng.choice(EGO_KINDS, p=np.asarray(config.ego_mix, float)))
    return DriveConfig(env_id, config.seconds, config.sim_hz, ego, seed, config.segment_s)


def frames_of_state(k: int, sim_hz: int, fps: int) -> range:
    """Frame indices that show simulation state ``k`` (``floor(i * sim_hz / fps) == k``)."""
    return range(-(-k * fps // sim_hz), -(-(k + 1) * fps // sim_hz))


def _box_labels(detection: Any) -> list[dict[str, Any]]:
    return [
        {
            "category": category,
            "box2d": dict(zip(("x1", "y1", "x2", "y2"), (round(float(v), 2) for v in box))),
            "score": 1.0,
        }
        for box, category in zip(detection.boxes, detection.categories)
    ]


def score_segments(
    segments: list[Segment], frames: Mapping[int, Detection], fps: int, size: tuple[int, int]
) -> list[dict[str, Any]]:
    """Each segment's rubric features and score, from the boxes (``frames[i]``: the
    detection of frame ``i``, as ``read_box_file`` gives them) of its 12 keyframes, the very
    frames ``envcomplex.prepare`` takes.

    Raises:
        ValueError: a keyframe has no boxes.
    """
    out = []
    for seg in segments:
        indices = keyframe_indices(seg.start_s, seg.end_s, fps).tolist()
        missing = [i for i in indices if i not in frames]
        if missing:
            raise ValueError(
                f"segment {seg.start_s:g}-{seg.end_s:g} s needs frame {missing[-1]}, but only "
                f"{len(frames)} frames have boxes"
            )
        views = [keyframe_view(frames[i].boxes, size) for i in indices]
        features = window_features(views, seg.crashed)
        out.append(
            {
                "start_s": seg.start_s,
                "end_s": seg.end_s,
                "score": features_score(features),
                "driving": seg.driving,
                "features": features,
            }
        )
    return out


def _truncate_video(path: Path, n_frames: int, fps: int, size: tuple[int, int]) -> None:
    """Keep the first ``n_frames`` of ``path`` (re-encoded in place)."""
    cap = cv2.VideoCapture(str(path))
    out_path = path.with_name(f"cut-{path.name}")
    writer = cv2.VideoWriter(str(out_path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    try:
        for _ in range(n_frames):
            ok, frame = cap.read()
            if not ok:
                break
            writer.write(frame)
    finally:
        cap.release()
        writer.release()
    os.replace(out_path, path)


_ENVS: dict[tuple[str, int, float], Any] = {}  # one env per id in each process, reused


def _temp_video(folder: Path, name: str) -> Path:
    """A new empty ``.mov`` file for video ``name`` in ``folder`` (made if needed)."""
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f"{name}.", suffix=".mov", dir=folder)
    os.close(fd)
    return Path(tmp_name)


def _drive_into(writer, plan, config: DatasetConfig, env: Any, size: tuple[int, int]):
    """Drive ``plan`` on ``env``, writing the dashcam frame of each state to ``writer`` as
    often as the video's frame rate repeats it (up to ``config.seconds``); returns the
    drive's result and the box labels of every frame written."""
    from envcomplex.sim.dashcam import DashcamRenderer

    max_frames = int(round(config.seconds * config.fps))
    boxes: list[list[dict[str, Any]]] = []
    renderer: list[DashcamRenderer] = []

    def on_state(env: Any, state: int) -> None:
        indices = [i for i in frames_of_state(state, config.sim_hz, config.fps) if i < max_frames]
        if not indices:
            return
        if not renderer:
            condition = env.get_wrapper_attr("scenario").condition
            renderer.append(DashcamRenderer(*size, condition=condition, seed=plan.seed))
        frame, detection = renderer[0].render_with_objects(env)
        labels = _box_labels(detection)
        for _ in indices:
            writer.write(frame)
            boxes.append(labels)

    return drive(plan, on_state, env=env), boxes


def make_video(config: DatasetConfig, k: int, out: Path, phone: PhoneModel | None = None) -> dict:
    """Drive, draw and write video ``k`` under ``out``; returns its score record.

    Raises:
        DriveError: the drive gave no whole segment.
    """
    name = video_name(config.seed, k)
    plan = video_plan(config, k)
    key = (plan.env_id, config.sim_hz, config.seconds)
    if key not in _ENVS:
        _ENVS[key] = make_env(*key)
    tmp_video = _temp_video(out / ".tmp", name)
    size = (config.width, config.height)
    writer = cv2.VideoWriter(str(tmp_video), cv2.VideoWriter_fourcc(*"mp4v"), config.fps, size)
    if not writer.isOpened():
        raise OSError(f"OpenCV cannot write {tmp_video} with the 'mp4v' codec")
    tick = time.perf_counter()
    try:
        result, boxes = _drive_into(writer, plan, config, _ENVS[key], size)
    except BaseException:
        writer.release()
        tmp_video.unlink(missing_ok=True)
        raise
    writer.release()
    try:
        n_frames = int(round(result.duration_s * config.fps))
        if n_frames < len(boxes):  # it left the road: the clip ends at the last segment
            _truncate_video(tmp_video, n_frames, config.fps, size)
        rng = np.random.default_rng([plan.seed, _SALT_PHONE])
        start_ms = BASE_EPOCH_MS + k * 3_600_000 + int(rng.integers(0, 3_000_000))
        info, truth = phone_info(result.track, result.duration_s, rng, name, start_ms, phone)
        box_file = {
            "name": name,
            "frames": [{"index": i, "labels": b} for i, b in enumerate(boxes[:n_frames])],
        }
        os.replace(tmp_video, out / "videos" / config.split / f"{name}.mov")
    finally:
        tmp_video.unlink(missing_ok=True)
    box_path = out / "boxes" / f"{name}.json"
    atomic_write_text(box_path, json.dumps(box_file, separators=(",", ":")))
    atomic_write_text(out / "info" / config.split / f"{name}.json", json.dumps(info))
    record = {
        "video": name,
        "index": k,
        "seed": plan.seed,
        "env_id": plan.env_id,
        "ego": plan.ego,
        "scenario": result.scenario,
        "duration_s": result.duration_s,
        "end_reason": result.end_reason,
        "crash_s": result.crash_s,
        "scripted_events": result.events,
        "phone": truth,
        # scored from the file just written, as every later rerun rescores it
        "segments": score_segments(
            result.segments(), read_box_file(box_path, name), config.fps, size
        ),
        "seconds": time.perf_counter() - tick,
    }
    atomic_write_json(out / "scores" / f"{name}.json", record)
    return record


def _make_files(task: tuple[DatasetConfig, int]) -> dict[str, Any]:
    """One video, made in a temporary folder of the process that runs it (a Ray node's
    too); its files come back to be written under the dataset, or why it gave no clip."""
    config, k = task
    name = video_name(config.seed, k)
    with tempfile.TemporaryDirectory(prefix=f"{name}.") as tmp:
        root = Path(tmp)
        for sub in (root / "videos" / config.split, root / "info" / config.split):
            sub.mkdir(parents=True)
        try:
            make_video(config, k, root)
        except DriveError as e:
            return {"index": k, "video": name, "reason": "too short", "detail": str(e)}
        return {"index": k, "video": name, "files": read_folder(root)}


def read_records(out: Path, config: DatasetConfig, videos: int) -> list[dict[str, Any]]:
    """The score records of videos ``0..videos-1`` that are done, in index order."""
    records = []
    for k in range(videos):
        path = out / "scores" / f"{video_name(config.seed, k)}.json"
        if path.is_file():
            records.append(json.loads(path.read_text(encoding="utf-8")))
    return records


def rescore(out: Path, record: dict[str, Any], config: DatasetConfig) -> dict[str, Any]:
    """``record`` with its segments scored by the rubric of this version, from the video's
    stored boxes (``DIR/boxes``); its score file is rewritten (atomically) if that changed
    anything, so that a rubric change relabels a dataset without driving it again.

    Raises:
        ValueError: the video's box file is missing or too short.
    """
    path = out / "boxes" / f"{record['video']}.json"
    if not path.is_file():
        raise ValueError(f"{path} is missing: {record['video']} cannot be rescored")
    frames = read_box_file(path, record["video"])
    crash_s = record.get("crash_s")
    segments = [
        Segment(s["start_s"], s["end_s"], int(s["driving"]), crashed_by(crash_s, s["end_s"]))
        for s in record["segments"]
    ]
    try:
        scored = score_segments(segments, frames, config.fps, (config.width, config.height))
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from e
    if scored != record["segments"]:
        record = {**record, "segments": scored}
        atomic_write_json(out / "scores" / f"{record['video']}.json", record)
    return record


def labels_csv(records: list[dict[str, Any]], thresholds: Sequence[float]) -> tuple[str, list[int]]:
    """The labels CSV of ``records``' segments (``video,start_s,end_s,complexity,driving``)
    with the rubric cut at ``thresholds``, and the levels in its row order."""
    buffer = io.StringIO()
    w = csv.writer(buffer, lineterminator="\n")
    w.writerow(("video", "start_s", "end_s", "complexity", "driving"))
    levels = []
    for r in records:
        for s in r["segments"]:
            level = score_to_level(s["score"], thresholds)
            levels.append(level)
            w.writerow((r["video"], f"{s['start_s']:g}", f"{s['end_s']:g}", level, s["driving"]))
    return buffer.getvalue(), levels


def write_labels(out: Path, records: list[dict[str, Any]]) -> dict[str, Any]:
    """Calibrate the rubric on ``records``; write ``labels.csv`` and ``rubric.json``."""
    scores = np.array(
        [s["score"] for r in records for s in r["segments"]],
        dtype=float,
    )
    calibrated = len(scores) >= MIN_CALIBRATION_SEGMENTS
    thresholds = calibrate_thresholds(scores) if calibrated else DEFAULT_THRESHOLDS
    text, levels = labels_csv(records, thresholds)
    atomic_write_text(out / "labels.csv", text)
    counts = np.bincount(levels, minlength=5) if levels else np.zeros(5, int)
    stats = {}
    if len(scores):
        q = np.quantile(scores, [0.05, 0.25, 0.5, 0.75, 0.95])
        stats = {
            "min": scores.min(),
            "max": scores.max(),
            "mean": scores.mean(),
            "std": scores.std(),
        }
        stats.update({f"p{p}": v for p, v in zip((5, 25, 50, 75, 95), q)})
    summary = {
        "thresholds": list(thresholds),
        "calibrated": calibrated,
        "note": "calibrated on this dataset's segment scores to the paper's Table II"
        if calibrated
        else f"fewer than {MIN_CALIBRATION_SEGMENTS} segments: the rubric's provisional "
        "thresholds (envcomplex.sim.rubric.DEFAULT_THRESHOLDS)",
        "target_frequencies": list(TABLE_II_FREQUENCIES),
        "frequencies": (counts / max(counts.sum(), 1)).tolist(),
        "counts": counts.tolist(),
        "videos": len(records),
        "segments": int(len(scores)),
        "driving_0_segments": sum(s["driving"] == 0 for r in records for s in r["segments"]),
        "score_stats": stats,
        "end_reasons": {
            reason: sum(r["end_reason"] == reason for r in records)
            for reason in sorted({r["end_reason"] for r in records})
        },
    }
    atomic_write_json(out / "rubric.json", summary)
    if len(scores):
        plot_scores(out / "rubric.png", scores, thresholds, counts)
    return summary


def plot_scores(path: Path, scores: np.ndarray, thresholds: tuple, counts: np.ndarray) -> Path:
    """A PNG of the segment scores with the thresholds, and the level shares vs Table II."""
    plt = pyplot()

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.6), dpi=110)
    left.hist(scores, bins=max(10, min(80, len(scores) // 10)), color="0.45")
    for k, t in enumerate(thresholds):
        left.axvline(t, color="tab:red", lw=1)
        left.text(t, left.get_ylim()[1] * 0.95, f" {k}|{k + 1}", color="tab:red", va="top")
    left.set_xlabel("rubric score of a 4 s segment")
    left.set_ylabel("segments")
    left.set_title(f"{len(scores)} segments")
    x = np.arange(5)
    right.bar(x - 0.2, 100 * np.asarray(TABLE_II_FREQUENCIES), 0.4, label="Table II")
    right.bar(x + 0.2, 100 * counts / max(counts.sum(), 1), 0.4, label="this dataset")
    right.set_xticks(x)
    right.set_xlabel("complexity level")
    right.set_ylabel("% of segments")
    right.legend()
    fig.tight_layout()
    return save_png(fig, path)


def _mix(text: str) -> tuple[float, float, float]:
    shares = dict.fromkeys(EGO_KINDS, 0.0)
    for item in text.split(","):
        key, sep, value = item.partition("=")
        if not sep or key.strip() not in shares:
            raise argparse.ArgumentTypeError(
                f"ego mix items are KIND=SHARE with KIND in {EGO_KINDS}, got {item!r}"
            )
        shares[key.strip()] = float(value)
    return tuple(shares[k] for k in EGO_KINDS)  # type: ignore[return-value]


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="python -m envcomplex.sim.make_dataset",
        description="Drive simulated episodes and write them as a BDD100K-format dataset "
        "(videos, info, boxes) with rubric labels.",
    )
    d = DatasetConfig()
    p.add_argument("--videos", type=at_least(1), required=True, help="videos 0..N-1 to have in DIR")
    p.add_argument("--out", type=Path, required=True, help="the dataset folder (made or resumed)")
    p.add_argument("--seconds", type=float, default=d.seconds, help="clip length [s]")
    p.add_argument("--fps", type=int, default=d.fps, help="video frame rate [Hz]")
    p.add_argument(
        "--size", type=parse_frame_size, default=(d.width, d.height), help="frame size WxH [px]"
    )
    p.add_argument("--sim-hz", type=int, default=d.sim_hz, help="simulation rate [Hz]")
    p.add_argument(
        "--envs",
        default=",".join(d.envs),
        help="comma-separated highway-env ids, one drawn per video (e.g. "
        "highway-fast-v0,merge-v1,roundabout-v1)",
    )
    p.add_argument(
        "--ego-mix",
        type=_mix,
        default=d.ego_mix,
        help="shares of ego drivers, e.g. idm=0.4,random=0.3,scripted=0.3",
    )
    p.add_argument("--seed", type=int, default=d.seed, help="video k uses seed SEED + k")
    p.add_argument("--split", default=d.split, help="the BDD split folder to write")
    p.add_argument("--workers", type=at_least(1), default=1, help="processes making videos")
    add_backend_arguments(p)
    p.add_argument(
        "--fresh",
        action="store_true",
        help="delete the dataset --out holds and make it again (without it, a rerun resumes "
        "it, and other settings are refused)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _config(args: argparse.Namespace) -> DatasetConfig:
    try:
        config = DatasetConfig(
            seconds=args.seconds,
            fps=args.fps,
            width=args.size[0],
            height=args.size[1],
            sim_hz=args.sim_hz,
            envs=tuple(e.strip() for e in args.envs.split(",") if e.strip()),
            ego_mix=args.ego_mix,
            seed=args.seed,
            split=args.split,
        )
    except ValueError as e:
        raise UsageError(str(e)) from None
    for env_id in config.envs:
        check_env_id(env_id, "--envs")
    return config


def _recorded(out: Path) -> dict[str, Any] | None:
    """The config ``dataset.json`` holds (what a dataset made before ``job.json`` has)."""
    path = out / "dataset.json"
    if not path.is_file():
        return None
    try:
        return asdict(DatasetConfig.from_dict(json.loads(path.read_text())["config"]))
    except (ValueError, TypeError, KeyError) as e:
        raise UsageError(f"{path} is unreadable: {e}") from None


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    try:
        backend = Backend(args.backend, args.workers, 1, args.ray_address)
    except ValueError as e:
        raise UsageError(str(e)) from None
    config, out = _config(args), args.out
    if args.fresh:  # start over: the dataset made before goes
        start_over(out, "dataset.json")
    job = Job(out, "envcomplex.sim.make_dataset", asdict(config), recorded=_recorded(out))
    for sub in (out / "videos" / config.split, out / "info" / config.split, out / "boxes"):
        make_out_dir(sub)
    atomic_write_json(out / "dataset.json", {"config": asdict(config), "videos": args.videos})

    done = {r["index"] for r in read_records(out, config, args.videos)}
    # a drive its input left too short counts as done: the same seed drives it the same way
    listed = {row.item for row in job.rows if row.outcome == "skipped"}
    pending = job.plan(
        range(args.videos),
        key=lambda k: video_name(config.seed, k),
        done=lambda k: k in done or video_name(config.seed, k) in listed,
    )
    start = time.perf_counter()
    bar = job.progress(len(pending), "make_dataset", "video", args.no_progress)
    try:
        tasks = [(config, k) for k in pending]
        with contextlib.closing(run_tasks(_make_files, tasks, backend)) as results:
            for (_, k), result, error in results:
                if error is not None:  # a bug or a broken scene must not lose the other videos
                    log.error("%s failed:\n%s", video_name(config.seed, k), error)
                    job.fail(video_name(config.seed, k), "error", error.strip().splitlines()[-1])
                elif "files" in result:  # the score file last: it marks the video done
                    write_folder(out, result["files"], last=f"scores/{result['video']}.json")
                else:
                    job.skip(result["video"], result["reason"], result["detail"])
                bar.update(1)
                bar.set_postfix(skipped=len(job.rows))
    finally:
        bar.close()
        job.save()
        with contextlib.suppress(OSError):  # only when empty: nothing half-made is lost
            (out / ".tmp").rmdir()
    records = [rescore(out, r, config) for r in read_records(out, config, args.videos)]
    summary = write_labels(out, records)
    print(
        f"{len(records) - len(done)} videos made in {time.perf_counter() - start:.1f} s, "
        f"{len(done)} already done, {len(job.rows)} not made (skipped.csv: {job.counts()}); "
        f"{summary['segments']} labelled segments, levels {summary['counts']}"
    )
    print(f"wrote {out}")
    return job.finish() if records else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m envcomplex.sim.make_dataset``; returns the exit status (bad input: one
    ``error:`` line and 2)."""
    return run(_main, argv)


__all__ = [
    "DatasetConfig",
    "frames_of_state",
    "main",
    "make_video",
    "plot_scores",
    "read_records",
    "rescore",
    "score_segments",
    "video_name",
    "video_plan",
    "write_labels",
]

if __name__ == "__main__":
    raise SystemExit(main())
