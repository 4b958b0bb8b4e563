"""Heat-map speed: the fast ``heat_map`` against the literal per-pixel reference.

Times both on the same frames (1280x720 input, 20 boxes of mixed classes and sizes) at the
model's 128x72 and at full 1280x720 resolution, where the paper found its heat map too slow
for real time, plus the batched ``heat_maps`` on 12 frames (one keyframe window).

    python -m benchmarks.heatmap_speed --json runs/heatmap_speed.json
"""

from __future__ import annotations

import numpy as np

from benchmarks._common import finish, parser, time_ms
from envcomplex.cli import at_least
from envcomplex.heatmap import (
    _col_factor,
    _row_factor,
    _squared_profile,
    heat_map,
    heat_map_reference,
    heat_maps,
)

IMAGE_SIZE = (1280, 720)
CLASSES = ("car", "truck", "person", "bicycle", "traffic light", "traffic sign", "bus", "dog")


def make_frames(n_frames: int, n_boxes: int, seed: int) -> list[tuple[np.ndarray, list[str]]]:
    """Random frames of ``n_boxes`` boxes, 10..400 px wide and 10..300 px high."""
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n_frames):
        w = rng.uniform(10, 400, n_boxes)
        h = rng.uniform(10, 300, n_boxes)
        x1 = rng.uniform(0, IMAGE_SIZE[0] - 10, n_boxes)
        y1 = rng.uniform(0, IMAGE_SIZE[1] - 10, n_boxes)
        boxes = np.stack(
            [x1, y1, np.minimum(x1 + w, IMAGE_SIZE[0]), np.minimum(y1 + h, IMAGE_SIZE[1])], 1
        )
        frames.append((boxes, [str(c) for c in rng.choice(CLASSES, n_boxes)]))
    return frames


def main(argv: list[str] | None = None) -> dict:
    p = parser("python -m benchmarks.heatmap_speed", __doc__.splitlines()[0])
    p.add_argument("--boxes", type=at_least(1), default=20, help="boxes per frame")
    p.add_argument("--seed", type=int, default=0, help="seed of the random frames")
    args = p.parse_args(argv)

    frames = make_frames(12, args.boxes, args.seed)
    for boxes, cats in frames:  # the two must agree before their times mean anything
        fast, ref = heat_map(boxes, cats, IMAGE_SIZE), heat_map_reference(boxes, cats, IMAGE_SIZE)
        if not np.allclose(fast, ref, rtol=1e-5, atol=1e-5):
            raise RuntimeError("heat_map and heat_map_reference disagree; timings are void")

    def run(fn, size):
        def call() -> None:
            for boxes, cats in frames:  # each map is dropped before the next, as in a video
                fn(boxes, cats, IMAGE_SIZE, size)

        return call

    def cold():
        for cache in (_squared_profile, _row_factor, _col_factor):
            cache.cache_clear()
        heat_map(*frames[0], IMAGE_SIZE)

    small, full = (128, 72), IMAGE_SIZE
    n = len(frames)
    fast_ms = time_ms(run(heat_map, small), number=50) / n
    reference_ms = time_ms(run(heat_map_reference, small), number=2, repeat=3) / n
    fast_ms_full = time_ms(run(heat_map, full), number=5) / n
    reference_ms_full = time_ms(run(heat_map_reference, full), number=1, repeat=1) / n
    batch12_ms = time_ms(lambda: heat_maps(*zip(*frames), IMAGE_SIZE, small), number=50)
    figures = {
        "boxes_per_frame": args.boxes,
        "fast_ms": fast_ms,
        "fast_ms_cold_cache": time_ms(cold, number=200),
        "reference_ms": reference_ms,
        "speedup_vs_reference": reference_ms / fast_ms,
        "fast_ms_full": fast_ms_full,
        "reference_ms_full": reference_ms_full,
        "speedup_full": reference_ms_full / fast_ms_full,
        "batch12_ms": batch12_ms,
    }
    figures["targets_met"] = bool(
        figures["speedup_vs_reference"] >= 10
        and fast_ms <= 0.15
        and figures["speedup_full"] >= 50
        and fast_ms_full <= 3
    )
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
