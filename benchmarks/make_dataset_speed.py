"""Dataset-maker speed: seconds per simulated 40 s video, with 1 and 2 workers.

Runs ``python -m envcomplex.sim.make_dataset`` (in-process) twice on the same seeds, into
two temporary folders: ``--videos`` videos with one worker, then with two. Each video's own
time (drive, drawing, encoding, info and box files) is in its score record; the figures
are the median of those (``s_per_video_1w``), the wall time per video of each run, the
speed-up, and the hours ``--target`` videos would take with two workers. On a machine
shared with other jobs the 2-worker figure is the one that moves most.

    python -m benchmarks.make_dataset_speed --json runs/make_dataset_speed.json
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks._common import finish, parser
from envcomplex.cli import at_least, positive
from envcomplex.sim import make_dataset


def run(videos: int, workers: int, out: Path, seconds: float, size: str) -> tuple[float, list]:
    """Wall seconds of one make_dataset run, and each video's own seconds."""
    argv = ["--videos", str(videos), "--out", str(out), "--workers", str(workers)]
    start = time.perf_counter()
    code = make_dataset.main([*argv, "--seconds", str(seconds), "--size", size, "--no-progress"])
    wall = time.perf_counter() - start
    if code != 0:
        raise RuntimeError(f"make_dataset exited with {code}")
    per_video = [json.loads(p.read_text())["seconds"] for p in (out / "scores").glob("*.json")]
    return wall, per_video


def main(argv: list[str] | None = None) -> dict:
    p = parser(
        "python -m benchmarks.make_dataset_speed",
        "Seconds per simulated BDD-format video, with one and two workers.",
    )
    p.add_argument("--videos", type=at_least(1), default=4, help="videos per run")
    p.add_argument("--seconds", type=positive, default=40.0, help="clip length [s]")
    p.add_argument("--size", default="640x360", help="frame size WxH [px]")
    p.add_argument("--target", type=at_least(1), default=800, help="videos to extrapolate to")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        wall_1, per_video = run(args.videos, 1, Path(tmp) / "one", args.seconds, args.size)
        wall_2, _ = run(args.videos, 2, Path(tmp) / "two", args.seconds, args.size)
    figures = {
        "videos": args.videos,
        "clip_s": args.seconds,
        "size": args.size,
        "s_per_video_1w": statistics.median(per_video),
        "wall_s_per_video_1w": wall_1 / args.videos,
        "wall_s_per_video_2w": wall_2 / args.videos,
        "speedup_2w": wall_1 / wall_2,
        f"hours_for_{args.target}_1w": wall_1 / args.videos * args.target / 3600,
        f"hours_for_{args.target}_2w": wall_2 / args.videos * args.target / 3600,
    }
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
