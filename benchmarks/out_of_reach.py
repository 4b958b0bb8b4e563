"""Out of reach: how often ``predict`` flags segments, in the classifier's own domain and out.

The classifier's :class:`~envcomplex.reach.Reach` should flag what it was not trained on and
leave what it was trained on alone. This module counts the segments flagged, and by which
test (classes never seen, heat mass, heat peak, feature distance), for:

- **held-out simulator videos, oracle boxes** (``--store``: the classifier's own domain, other
  seeds than its training set): the share flagged should be near the 0.5 % the feature test
  allows on the training segments;
- **the same videos through YOLOv3-tiny** (``--data``: their pixels): another detector on the
  same scenes;
- **real dashcam video through YOLOv3-tiny** (``--real``, by default the two Udacity clips of
  ``../shared/data/real-dashcam``).

    python -m benchmarks.out_of_reach --data HELDOUT --store HELDOUT_STORE \\
        --json docs/results/out_of_reach.json
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from benchmarks._common import finish, parser
from benchmarks.predict_speed import _model_dir
from envcomplex.classifier import Classifier
from envcomplex.cli import UsageError, at_least, run
from envcomplex.data.bdd import find_videos
from envcomplex.data.samples import SampleStore, SampleStoreError
from envcomplex.detection import make_detector
from envcomplex.model import fallback_dynamics
from envcomplex.predict import predict_video
from envcomplex.reach import DISTANCE_QUANTILE, TESTS, heat_stats, test_of

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "real-dashcam"


def _tally(reasons: list[list[str]]) -> dict:
    """The share flagged, and how many segments each test flagged."""
    n = max(len(reasons), 1)
    by_test = Counter(t for r in reasons for t in {test_of(x) for x in r})
    return {
        "segments": len(reasons),
        "flagged": sum(bool(r) for r in reasons),
        "flagged_share": sum(bool(r) for r in reasons) / n,
        **{f"by_{t.replace(' ', '_')}": by_test.get(t, 0) for t in TESTS},
        "examples": sorted({x for r in reasons for x in r if x.startswith("classes")})[:5],
    }


def _store_reasons(classifier: Classifier, store: SampleStore) -> list[list[str]]:
    reach = classifier.reach
    fallback = fallback_dynamics(classifier.model)
    out = []
    for i in range(len(store)):
        s = store[i]
        dyn = s.dynamics if store.has_dynamics[i] else fallback
        _, features = classifier.assess(s.heatmaps, dyn)
        mass, peak = (float(v) for v in heat_stats(s.heatmaps))
        out.append(reach.check(s.meta.get("boxes", {}), mass, peak, features))
    return out


def _video_reasons(videos, detector, classifier, dynamics=None) -> list[list[str]]:
    out = []
    for k, video in enumerate(videos):
        info = None if dynamics is None else dynamics[k]
        prediction = predict_video(video, detector, classifier, dynamics=info)
        out += [list(s.out_of_reach) for s in prediction.segments]
    return out


def main(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.out_of_reach", __doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True, help="a held-out make_dataset folder")
    p.add_argument("--store", type=Path, required=True, help="its sample store (labels detector)")
    p.add_argument("--classifier", default="complexity-sim", help="classifier name or path")
    p.add_argument("--real", type=Path, nargs="*", default=None, help="real videos")
    p.add_argument(
        "--sim-videos", type=at_least(1), default=20, help="held-out videos through YOLO"
    )
    p.add_argument("--model-dir", type=Path, default=None, help="YOLOv3-tiny's files")
    args = p.parse_args(argv)
    try:
        classifier = Classifier.load(args.classifier)
        if classifier.reach is None:
            raise ValueError(f"--classifier {args.classifier}: its weights carry no reach")
        store = SampleStore(args.store)
        sim = find_videos(args.data)[: args.sim_videos]
        detector = make_detector("yolov3-tiny", model_dir=_model_dir(args.model_dir))
    except (ValueError, FileNotFoundError, SampleStoreError) as e:
        raise UsageError(str(e)) from None
    real = args.real if args.real is not None else sorted(DATA.glob("*.mp4"))
    groups = {
        "sim_oracle": _store_reasons(classifier, store),
        "sim_yolov3_tiny": _video_reasons(
            [v.video_path for v in sim], detector, classifier, [v.info_path for v in sim]
        ),  # fmt: skip
        "real_yolov3_tiny": _video_reasons(real, detector, classifier),
    }
    figures: dict = {
        "classifier": classifier.describe(),
        "reach": classifier.reach.describe(),
        "held_out_videos": len(store.shard_names),
        "sim_videos_through_yolo": len(sim),
        "real_videos": [Path(v).name for v in real],
    }
    for name, reasons in groups.items():
        for key, value in _tally(reasons).items():
            figures[f"{name}.{key}"] = value
    figures["real_reasons"] = groups["real_yolov3_tiny"]
    figures["training_distance_limit"] = classifier.reach.distance_limit
    figures["training_share_beyond_the_limit"] = 1 - DISTANCE_QUANTILE
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    raise SystemExit(run(main))
