"""Simulator perception speed and quality: dashcam, oracle, heat map, YOLO, against env steps.

    python -m benchmarks.sim_perception --json runs/sim_perception.json

All in one run on the same machine: highway-fast-v0's own step time (IDLE ego), and at
states along the same episodes the per-frame time of the 640x360 dashcam ``render`` (each
condition; ``render_ms_320x180`` the env's size), the ``oracle``, the heat map of its boxes
and the shipped ``yolo`` at batch 1 and 12 (``yolo_ms`` with its telephoto pass,
``yolo_ms_single_pass`` without, ``yolo_ms_float32`` for scale); then YOLO's mAP@0.5 per
condition on frames of held-out seeds (200000..), scored as the detector runs
(score >= 0.001, NMS at 0.6, 300 boxes). ``map50_*`` counts boxes at least 10 px high at
640x360 and treats smaller ones as don't-care, as KITTI does; ``map50_*_all_sizes`` counts
every box; ``map50_*_ci95`` is a 95 % bootstrap interval over the images;
``map50_*_single_pass``, ``map50_*_bfloat16`` and ``map50_*_drawn_at_320x180`` are the
variants their names say (the plain figures are the float32 network's).

Targets (2 cores): render + oracle + heat map <= 0.3 x one env step; yolo >= 50 frames/s;
day mAP@0.5 >= 0.90.
"""

from __future__ import annotations

import statistics
import time

import gymnasium as gym
import highway_env  # noqa: F401
import torch

from benchmarks._common import finish, parser, time_ms
from envcomplex.cli import at_least
from envcomplex.heatmap import heat_map
from envcomplex.sim.conditions import CONDITIONS
from envcomplex.sim.dashcam import DashcamRenderer
from envcomplex.sim.detectors.oracle import OracleDetector
from envcomplex.sim.detectors.yolo import YoloDetector

HELD_OUT_SEED_START = 200_000


def _states(seed: int, n_states: int):
    """Yield an env at ``n_states`` states of IDLE driving (a new episode when one ends)."""
    env = gym.make("highway-fast-v0")
    env.reset(seed=seed)
    for k in range(n_states):
        _, _, terminated, truncated, _ = env.step(1)
        if terminated or truncated:
            env.reset(seed=seed + k + 1)
        yield env


def _env_step_ms(seed: int, steps: int) -> float:
    env = gym.make("highway-fast-v0")
    env.reset(seed=seed)
    times = []
    for k in range(steps):
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(1)
        times.append((time.perf_counter() - start) * 1e3)
        if terminated or truncated:
            env.reset(seed=seed + k + 1)
    return statistics.median(times)


def _build_parser():
    """The benchmark's arguments."""
    p = parser("python -m benchmarks.sim_perception", __doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0, help="seed of the timing episodes")
    p.add_argument("--states", type=at_least(1), default=30, help="env states the timings run over")
    p.add_argument(
        "--episodes", type=at_least(1), default=180, help="held-out episodes for the mAP"
    )
    p.add_argument(
        "--threads",
        type=at_least(1),
        nargs="+",
        default=[1, 2],
        help="torch thread counts tried for YOLO; the fastest is reported",
    )
    p.add_argument(
        "--bootstrap",
        type=at_least(0),
        default=200,
        help="image resamples for the 95 %% interval of each map50_* (0: none)",
    )
    return p


def _native_size(yolo: YoloDetector) -> tuple[int, int]:
    """The frame size ComplexityObservation draws for ``yolo``; for a detector trained on
    640x360 only, its input width at 16:9."""
    native_size = tuple(yolo.frame_size)
    if native_size == (640, 360):  # a detector trained on 640x360 only: try its input width
        native_size = (yolo.config.input_width, round(yolo.config.input_width * 9 / 16))
    return native_size


def _perception_figures(renderers, native_size, seed: int, n_states: int, env_step_ms: float):
    """The per-frame times of the dashcam (each condition and ``native_size``), the oracle
    and the heat map at ``n_states`` states, against an env step (the faster of
    ``env_step_ms`` and a second run); returns the figures and the day frames drawn."""
    small = DashcamRenderer(*native_size, seed=seed)
    render_small = []
    oracle = OracleDetector()
    render = {c: [] for c in CONDITIONS}
    oracle_ms, heat_ms, frames = [], [], []
    for env in _states(seed, n_states):
        for c, r in renderers.items():
            render[c].append(time_ms(lambda r=r, env=env: r.render(env), number=3, repeat=3))
        render_small.append(time_ms(lambda env=env: small.render(env), number=3, repeat=3))
        oracle_ms.append(time_ms(lambda env=env: oracle.detect_env(env), number=3, repeat=3))
        det = oracle.detect_env(env)
        heat_ms.append(
            time_ms(lambda d=det: heat_map(d.boxes, d.categories, (640, 360)), number=5, repeat=3)
        )
        frames.append(renderers["day"].render(env))
    env_step_ms = min(
        env_step_ms, _env_step_ms(seed + 1, 3 * n_states)
    )  # the faster of two runs, as for the others
    figures: dict = {"env_step_ms": env_step_ms}
    figures["render_ms"] = statistics.median(render["day"])
    for c in CONDITIONS:
        figures[f"render_ms_{c}"] = statistics.median(render[c])
    size = "x".join(map(str, native_size))
    figures[f"render_ms_{size}"] = statistics.median(render_small)
    figures["oracle_ms"] = statistics.median(oracle_ms)
    figures["heatmap_ms"] = statistics.median(heat_ms)
    perception = figures["render_ms"] + figures["oracle_ms"] + figures["heatmap_ms"]
    figures["perception_over_step"] = perception / env_step_ms
    return figures, frames


def _batch_ms(detector: YoloDetector, frames: list) -> tuple[float, float]:
    """A detector's time per frame at batch 1 (median over the frames) and at batch 12."""
    b1 = statistics.median(
        time_ms(lambda f=f: detector.detect([f]), number=3, repeat=3) for f in frames[:12]
    )
    b12 = time_ms(lambda: detector.detect(frames[:12]), number=2, repeat=3) / 12
    return b1, b12


def _yolo_speed_figures(yolo: YoloDetector, frames: list, thread_counts: list[int]) -> dict:
    """YOLO's time per frame at each torch thread count (the fastest is kept, and set),
    then without the telephoto pass and, when it runs in another precision, in float32."""
    figures: dict = {}
    best = None
    for threads in thread_counts:
        torch.set_num_threads(threads)
        yolo.detect(frames[:12])  # warm-up
        b1, b12 = _batch_ms(yolo, frames)
        figures[f"yolo_ms_threads{threads}"] = b1
        figures[f"yolo_ms_batch12_threads{threads}"] = b12
        if best is None or b1 < best[1]:
            best = (threads, b1, b12)
    figures["yolo_threads"], figures["yolo_ms"], figures["yolo_ms_batch12"] = best
    figures["yolo_fps"] = 1e3 / best[1]
    figures["yolo_fps_batch12"] = 1e3 / best[2]
    figures["yolo_zoom"] = yolo.zoom
    torch.set_num_threads(best[0])
    figures["yolo_precision"] = str(yolo.dtype).removeprefix("torch.")
    one_pass = YoloDetector(zoom=None)
    one_pass.detect(frames[:12])
    figures["yolo_ms_single_pass"], figures["yolo_ms_batch12_single_pass"] = _batch_ms(
        one_pass, frames
    )
    if yolo.dtype != torch.float32:  # the same network in float32, for scale
        fp32 = YoloDetector(precision="float32")
        fp32.detect(frames[:12])
        figures["yolo_ms_float32"], figures["yolo_ms_batch12_float32"] = _batch_ms(fp32, frames)
    return figures


def _quality_figures(
    yolo: YoloDetector, precision: str, episodes: int, bootstrap: int, native_size
) -> dict:
    """mAP@0.5 per condition on held-out episodes of the detector as it runs (float32,
    single pass, ``precision``), and drawn at ``native_size``."""
    from envcomplex.sim.detectors.train_yolo import EVAL_THRESHOLDS, FRAME_SIZE, evaluate_detectors

    figures: dict = {}
    size = "x".join(map(str, native_size))
    held_out = range(HELD_OUT_SEED_START, HELD_OUT_SEED_START + episodes)
    scored = {  # suffix of the figures -> the detector as it runs, at evaluation thresholds
        "": YoloDetector(precision="float32", **EVAL_THRESHOLDS),
        "_single_pass": YoloDetector(precision="float32", zoom=None, **EVAL_THRESHOLDS),
    }
    if yolo.dtype != torch.float32:  # what the detector computes by default here
        scored[f"_{precision}"] = YoloDetector(precision=precision, **EVAL_THRESHOLDS)
    quality = evaluate_detectors(
        scored, held_out, FRAME_SIZE, bootstrap=bootstrap, desc="held-out 640x360"
    )
    # the same episodes drawn at the size ComplexityObservation draws for the detector
    (native,) = evaluate_detectors(
        {"": scored[""]}, held_out, native_size, desc=f"held-out {size}"
    ).values()
    main_quality = quality.pop("")
    for suffix, q in quality.items():
        for c in CONDITIONS:
            figures[f"map50_{c}{suffix}"] = q.get(f"map50_{c}", float("nan"))
    for c in CONDITIONS:
        figures[f"map50_{c}_drawn_at_{size}"] = native.get(f"map50_{c}", float("nan"))
    for c in CONDITIONS:
        figures[f"map50_{c}"] = main_quality.get(f"map50_{c}", float("nan"))
        if f"map50_{c}_ci95" in main_quality:
            figures[f"map50_{c}_ci95"] = main_quality[f"map50_{c}_ci95"]
        figures[f"map50_{c}_all_sizes"] = main_quality.get(f"map50_{c}_all_sizes", float("nan"))
        for cls in yolo.config.classes:
            figures[f"ap50_{c}_{cls}"] = main_quality.get(f"ap50_{c}_{cls}", float("nan"))
            figures[f"ap50_{c}_{cls}_single_pass"] = quality["_single_pass"].get(
                f"ap50_{c}_{cls}", float("nan")
            )
        figures[f"frames_{c}"] = main_quality.get(f"frames_{c}", 0)
        figures[f"boxes_{c}"] = main_quality.get(f"boxes_{c}", 0)
    return figures


def _verdicts(figures: dict) -> dict[str, bool]:
    """Whether the targets are met, and whether night and rain score below day."""
    verdicts = {
        "targets_met": bool(
            figures["perception_over_step"] <= 0.3
            and figures["yolo_fps"] >= 50
            and figures["yolo_fps_batch12"] >= 50
            and figures["map50_day"] >= 0.90
        )
    }
    for suffix in ("", "_all_sizes"):  # boxes >= 10 px high only, and all boxes
        day = figures[f"map50_day{suffix}"]
        verdicts[f"night_and_rain_harder{suffix}"] = bool(
            figures[f"map50_night{suffix}"] < day and figures[f"map50_rain{suffix}"] < day
        )
    return verdicts


def main(argv: list[str] | None = None) -> dict:
    args = _build_parser().parse_args(argv)
    env_step_ms = _env_step_ms(args.seed, 3 * args.states)
    renderers = {c: DashcamRenderer(640, 360, condition=c, seed=args.seed) for c in CONDITIONS}
    yolo = YoloDetector()
    native_size = _native_size(yolo)
    figures, frames = _perception_figures(
        renderers, native_size, args.seed, args.states, env_step_ms
    )
    figures.update(_yolo_speed_figures(yolo, frames, args.threads))
    precision = figures["yolo_precision"]
    figures.update(_quality_figures(yolo, precision, args.episodes, args.bootstrap, native_size))
    figures.update(_verdicts(figures))
    finish(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
