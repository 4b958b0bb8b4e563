"""A synthetic, learnable sample store for tests and demos (not a stand-in for real data).

Each clip's label is a known function of two things the network can see: how many objects
the heat maps hold (few, some, many) and how fast the ego vehicle drives (slow, fast)::

    label = {(few, slow): 0, (some, slow): 1, (many, slow) or (few, fast): 2,
             (some, fast): 3, (many, fast): 4}

Heat maps are drawn with :func:`envcomplex.heatmap.heat_maps` from boxes of random size and
place, so they look like the real thing; ``meta["n_boxes"]`` records the boxes per keyframe
as the data pipelines do. Labels are drawn first, with the class shares of the paper's
Table II by default, so the store is as skewed as BDD.

    python -m envcomplex.data.toy --out runs/toy-store --videos 200
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from envcomplex.cli import ArgumentParser, at_least, make_out_dir, run
from envcomplex.data.samples import Sample, SampleStore, SampleWriter, StoreSpec
from envcomplex.heatmap import heat_maps

PAPER_CLASS_SHARES = (0.3284, 0.4483, 0.1859, 0.0323, 0.0052)  # Table II
_LEVELS = {0: [(0, 0)], 1: [(1, 0)], 2: [(2, 0), (0, 1)], 3: [(1, 1)], 4: [(2, 1)]}
_BOXES = ((0, 1), (3, 4), (7, 9))  # boxes per keyframe for few / some / many objects
_SPEED_MPS = ((3.0, 9.0), (22.0, 32.0))  # mean speed range for slow / fast
_IMAGE = (1280, 720)  # (W, H) px of the imagined camera


def toy_sample(label: int, group: str, spec: StoreSpec, rng: np.random.Generator) -> Sample:
    """One clip of complexity ``label`` (0..4) drawn from ``rng``."""
    if label not in _LEVELS:
        raise ValueError(f"toy labels are 0..4, got {label!r}")
    objects, speed = _LEVELS[label][int(rng.integers(len(_LEVELS[label])))]
    n_key, h, w = spec.heatmap_shape
    t = spec.dynamics_shape[0]
    boxes, cats, n_boxes = [], [], []
    for _ in range(n_key):
        n = int(rng.integers(_BOXES[objects][0], _BOXES[objects][1] + 1))
        size = rng.uniform([60, 40], [260, 200], (n, 2))
        corner = rng.uniform([0, 200], [_IMAGE[0] - 260, _IMAGE[1] - 200], (n, 2))
        boxes.append(np.concatenate([corner, corner + size], 1).astype(np.float32))
        cats.append(list(rng.choice(["car", "truck", "person"], n, p=[0.7, 0.2, 0.1])))
        n_boxes.append(n)
    heat = heat_maps(boxes, cats, _IMAGE, (w, h))
    v = rng.uniform(*_SPEED_MPS[speed]) + 0.5 * np.cumsum(rng.standard_normal(t)) / np.sqrt(t)
    a_x = np.gradient(v) * spec.dynamics_rate_hz
    yaw_rate = 0.02 * rng.standard_normal(t)
    dyn = np.stack([a_x, v, v * yaw_rate, yaw_rate], 1).astype(np.float32)
    classes: dict[str, int] = {}
    for name in (c for frame in cats for c in frame):
        classes[str(name)] = classes.get(str(name), 0) + 1
    meta = {"video": group, "detector": "toy", "n_boxes": n_boxes,
            "boxes": dict(sorted(classes.items())), "dynamics_source": "synthetic"}  # fmt: skip
    return Sample(heatmaps=heat, dynamics=dyn, label=int(label), group=group, meta=meta)


def make_toy_store(
    path: str | os.PathLike[str],
    n_videos: int,
    clips_per_video: int = 10,
    spec: StoreSpec | None = None,
    class_shares: tuple[float, ...] = PAPER_CLASS_SHARES,
    seed: int = 0,
) -> SampleStore:
    """Write a toy store of ``n_videos`` shards of ``clips_per_video`` clips; resumable."""
    spec = spec or StoreSpec()
    shares = np.asarray(class_shares, np.float64)
    if shares.shape != (5,) or (shares < 0).any() or shares.sum() <= 0:
        raise ValueError(f"class_shares must be 5 non-negative numbers, got {class_shares}")
    writer = SampleWriter(path, spec, attrs={"source": "toy", "seed": seed})
    for v in range(n_videos):
        name = f"toy-{v:05d}"
        if writer.has_shard(name):
            continue
        rng = np.random.default_rng([seed, v])
        labels = rng.choice(5, clips_per_video, p=shares / shares.sum())
        writer.write_shard(name, [toy_sample(int(y), name, spec, rng) for y in labels])
    return SampleStore(path)


def main(argv: list[str] | None = None) -> None:
    p = ArgumentParser(prog="python -m envcomplex.data.toy", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="store folder to write (or resume)")
    p.add_argument("--videos", type=at_least(1), default=200, help="number of videos (shards)")
    p.add_argument("--clips", type=at_least(1), default=10, help="4 s clips per video")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    args = p.parse_args(argv)
    from tqdm import tqdm

    make_out_dir(args.out)
    for v in tqdm(range(1, args.videos + 1), desc="toy videos", unit="video"):
        make_toy_store(args.out, v, args.clips, seed=args.seed)
    store = SampleStore(args.out)
    print(f"{len(store)} samples, classes {np.bincount(store.labels, minlength=5).tolist()}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    raise SystemExit(run(main))

__all__ = ["PAPER_CLASS_SHARES", "make_toy_store", "toy_sample"]
