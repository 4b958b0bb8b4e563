"""The domain gap: real dashcam clips against the simulator's videos, in the same statistics.

Three sources go through ``predict_video`` with the shipped classifier:

* ``sim (oracle)``: simulator videos with the oracle's boxes and their own dynamics, what
  the classifier was trained on;
* ``sim (yolov3-tiny)``: the same videos through the real YOLOv3-tiny (COCO);
* ``real (yolov3-tiny)``: real clips (``--real``; the two Udacity clips by default, and any
  footage a user adds) through YOLOv3-tiny, with the fallback dynamics (no GPS/IMU).

For each: boxes per keyframe, the class mix by Table I group, heat-map mass (mean sum of a
keyframe's map) and peak, and the predicted levels; ``--plot`` draws them side by side.

    python -m benchmarks.domain_gap --sim HELDOUT --json PATH --plot PNG
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from benchmarks._common import finish, parser
from benchmarks.predict_speed import _SHARED, _model_dir
from envcomplex.cli import at_least
from envcomplex.data.bdd import find_videos
from envcomplex.detection import make_detector
from envcomplex.detection.classes import OTHER, VEHICLE_OR_CONTROL, VULNERABLE, table_i_group
from envcomplex.plotting import pyplot, save_png
from envcomplex.predict import Classifier, VideoPrediction, predict_video

GROUPS = (VULNERABLE, VEHICLE_OR_CONTROL, OTHER)


def pooled(predictions: list[VideoPrediction]) -> dict:
    """The statistics of several videos together (per keyframe and per segment)."""
    boxes = [len(d) for p in predictions for d in p.keyframes.values()]
    cats = [
        table_i_group(c) for p in predictions for d in p.keyframes.values() for c in d.categories
    ]
    segs = [s for p in predictions for s in p.segments]
    levels = np.bincount([s.level for s in segs], minlength=5)
    return {
        "videos": len(predictions),
        "segments": len(segs),
        "keyframes": len(boxes),
        "boxes_per_keyframe": float(np.mean(boxes)) if boxes else 0.0,
        "keyframes_with_boxes": float(np.mean([b > 0 for b in boxes])) if boxes else 0.0,
        "group_share": {g: (cats.count(g) / len(cats) if cats else 0.0) for g in GROUPS},
        "heat_mass": float(np.mean([s.heat_mass for s in segs])),
        "heat_peak": float(np.mean([s.heat_peak for s in segs])),
        "level_share": (levels / max(len(segs), 1)).tolist(),
        "mean_expected_level": float(np.mean([s.expected_level for s in segs])),
        "_boxes": boxes,
        "_mass": [s.heat_mass for s in segs],
    }


def plot(stats: dict[str, dict], path: Path) -> Path:
    plt = pyplot()
    names = list(stats)
    colours = ["#4C72B0", "#55A868", "#C44E52"][: len(names)]
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8), dpi=110)
    ax = axes[0]
    top = max(max(s["_boxes"], default=0) for s in stats.values()) + 1
    for name, c in zip(names, colours):
        ax.hist(stats[name]["_boxes"], bins=np.arange(top + 1) - 0.5, density=True, alpha=0.5,
                color=c, label=name)  # fmt: skip
    ax.set_xlabel("boxes per keyframe")
    ax.set_ylabel("share of keyframes")
    ax.legend(fontsize=7)
    ax = axes[1]
    x = np.arange(len(GROUPS))
    for k, (name, c) in enumerate(zip(names, colours)):
        shares = [stats[name]["group_share"][g] for g in GROUPS]
        ax.bar(x + (k - 1) * 0.27, shares, 0.27, color=c, label=name)
    ax.set_xticks(x, ["pedestrian,\ncyclist (4)", "vehicle,\nsign, light (2)", "other (1)"])
    ax.set_ylabel("share of boxes")
    ax.set_title("class mix (Table I weight)", fontsize=9)
    ax = axes[2]
    ax.boxplot([stats[n]["_mass"] for n in names], showfliers=False)
    ax.set_xticks(range(1, len(names) + 1), [n.replace(" (", "\n(") for n in names], fontsize=7)
    ax.set_ylabel("heat-map mass per keyframe")
    ax = axes[3]
    for k, (name, c) in enumerate(zip(names, colours)):
        ax.bar(np.arange(5) + (k - 1) * 0.27, stats[name]["level_share"], 0.27, color=c, label=name)
    ax.set_xlabel("predicted level (simulator-trained classifier)")
    ax.set_ylabel("share of segments")
    fig.suptitle("Real dashcam clips against the simulator's videos", fontsize=10)
    fig.tight_layout()
    return save_png(fig, path)


def main(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.domain_gap", __doc__.splitlines()[0])
    p.add_argument("--sim", type=Path, required=True, help="a make_dataset folder (held out)")
    p.add_argument("--sim-videos", type=at_least(1), default=10, help="how many of its videos")
    p.add_argument(
        "--real",
        type=Path,
        nargs="*",
        default=sorted((_SHARED / "real-dashcam").glob("*.mp4")),
        help="real dashcam videos",
    )
    p.add_argument("--model-dir", type=Path, default=None, help="YOLOv3-tiny's files")
    p.add_argument("--plot", type=Path, default=None, help="write the figure to this PNG")
    args = p.parse_args(argv)
    try:
        sim = find_videos(args.sim)[: args.sim_videos]
        if not sim or not args.real:
            raise ValueError(f"need simulator videos under {args.sim} and real videos (--real)")
        yolo = make_detector("yolov3-tiny", model_dir=_model_dir(args.model_dir))
        oracle = make_detector("labels", boxes_dir=str(args.sim / "boxes"))
        classifier = Classifier.load("complexity-sim")
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None

    runs = {
        "sim (oracle)": [predict_video(v.video_path, oracle, classifier, dynamics=v.info_path) for v in sim],
        "sim (yolov3-tiny)": [predict_video(v.video_path, yolo, classifier, dynamics=v.info_path) for v in sim],
        "real (yolov3-tiny)": [predict_video(v, yolo, classifier) for v in args.real],
    }  # fmt: skip
    stats = {name: pooled(preds) for name, preds in runs.items()}
    if args.plot is not None:
        plot(stats, args.plot)
    figures: dict = {"classifier": classifier.describe(), "detector": yolo.description}
    for name, s in stats.items():
        key = name.replace(" (", "_").replace(")", "").replace("-", "_")
        for stat, value in s.items():
            if not stat.startswith("_"):
                figures[f"{key}.{stat}"] = value
    figures["real_videos"] = [str(Path(v).name) for v in args.real]
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
