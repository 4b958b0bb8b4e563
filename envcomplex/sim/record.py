"""Record what the simulator's perception sees: dashcam, heat map, top-down view and dynamics.

    python -m envcomplex.sim.record --env highway-fast-v0 --seconds 20 --out runs/demo.mp4
    python -m envcomplex.sim.record --env roundabout-v0 --condition night --png --out runs/one.png

Each video frame (one per simulation step) is a 2x2 mosaic, 1280x720 at the default dashcam
size: the dashcam with the detector's boxes | the class-weighted heat map (Algorithm 1) over
it; highway-env's own top-down view | the ego's ``a_x, v, a_y, yaw_rate`` as text with
traces of the last 10 s. ``--png`` writes one frame (the last) instead of a video.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from envcomplex.cli import ArgumentParser, UsageError, at_least, make_out_dir, positive, run
from envcomplex.detection import Detection, make_detector
from envcomplex.heatmap import heat_map, render_overlay
from envcomplex.io import atomic_write_bytes
from envcomplex.sim.conditions import CONDITIONS
from envcomplex.sim.dashcam import DashcamRenderer
from envcomplex.sim.dynamics import DYNAMICS_FIELDS, DynamicsRecorder
from envcomplex.sim.hooks import SimulationStepHook

_BOX_COLOURS = {"car": (60, 220, 60), "obstacle": (40, 170, 255)}
_UNITS = {"a_x": "m/s^2", "v": "m/s", "a_y": "m/s^2", "yaw_rate": "rad/s"}
_TRACE_RANGE = {"a_x": 8.0, "v": 40.0, "a_y": 8.0, "yaw_rate": 1.0}  # full height of a trace


def draw_boxes(frame: np.ndarray, detection: Detection) -> np.ndarray:
    """A copy of ``frame`` with the boxes of ``detection`` and their categories."""
    out = frame.copy()
    for box, cat, score in zip(detection.boxes, detection.categories, detection.scores):
        x1, y1, x2, y2 = (int(round(v)) for v in box)
        colour = _BOX_COLOURS.get(cat, (255, 255, 255))
        cv2.rectangle(out, (x1, y1), (x2 - 1, y2 - 1), colour, 1)
        if y2 - y1 >= 12:
            label = cat if score >= 0.999 else f"{cat} {score:.2f}"
            cv2.putText(out, label, (x1, max(y1 - 3, 9)), cv2.FONT_HERSHEY_SIMPLEX, 0.33, colour)
    return out


def _fit(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """``image`` scaled to fit ``width x height`` keeping its aspect ratio, on black."""
    h, w = image.shape[:2]
    scale = min(width / w, height / h)
    nw, nh = max(1, int(w * scale)), max(1, int(h * scale))
    out = np.zeros((height, width, 3), dtype=np.uint8)
    y0, x0 = (height - nh) // 2, (width - nw) // 2
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    out[y0 : y0 + nh, x0 : x0 + nw] = cv2.resize(image, (nw, nh), interpolation=interp)
    return out


def dynamics_panel(history: np.ndarray, width: int, height: int, hz: float) -> np.ndarray:
    """Text and traces of ``history`` ``(T, 4)`` [a_x, v, a_y, yaw_rate], newest last."""
    panel = np.full((height, width, 3), 24, dtype=np.uint8)
    font, row_h = cv2.FONT_HERSHEY_SIMPLEX, height // 4
    for k, name in enumerate(DYNAMICS_FIELDS):
        y0 = k * row_h
        value = float(history[-1, k]) if len(history) else 0.0
        text = f"{name:>8} {value:+7.2f} {_UNITS[name]}"
        cv2.putText(panel, text, (10, y0 + 26), font, 0.6, (235, 235, 235), 1, cv2.LINE_AA)
        x_left, x_right = 10, width - 10
        mid = y0 + row_h * 0.62
        span = row_h * 0.3
        cv2.line(panel, (x_left, int(mid)), (x_right, int(mid)), (70, 70, 70), 1)
        if len(history) >= 2:
            vals = history[:, k] - (20.0 if name == "v" else 0.0)  # v centred on 20 m/s
            n = len(vals)
            xs = x_right - (n - 1 - np.arange(n)) * (x_right - x_left) / max(10 * hz - 1, 1)
            ys = mid - np.clip(vals / (_TRACE_RANGE[name] / 2), -1, 1) * span
            pts = np.stack([xs, ys], 1).round().astype(np.int32)
            cv2.polylines(panel, [pts], False, (90, 200, 255), 1, cv2.LINE_AA)
    return panel


class Recorder:
    """Builds the mosaic frames of one env; ``frame()`` makes the current one."""

    def __init__(
        self, env, renderer: DashcamRenderer, detector, hz: float, scale: float = 1.0
    ) -> None:
        self.env, self.renderer, self.detector, self.hz = env, renderer, detector, hz
        self.scale = scale
        self.dynamics = DynamicsRecorder(env, max_samples=int(10 * hz))

    def frame(self) -> np.ndarray:
        w, h = self.renderer.size
        if self.detector.needs_pixels:
            cam = self.renderer.render(self.env)
            detection = self.detector.detect([cam])[0]
        else:
            cam, _ = self.renderer.render_with_objects(self.env, objects=False)
            detection = self.detector.detect_env(self.env)
        heat = heat_map(detection.boxes, detection.categories, (w, h))
        overlay = render_overlay(cam, heat)
        top_down = self.env.render()
        top_down = np.zeros((h, w, 3), np.uint8) if top_down is None else top_down[..., ::-1]
        mosaic = np.vstack(
            [
                np.hstack([draw_boxes(cam, detection), overlay]),
                np.hstack(
                    [
                        _fit(np.ascontiguousarray(top_down), w, h),
                        dynamics_panel(self.dynamics.samples, w, h, self.hz),
                    ]
                ),
            ]
        )
        labels = (
            f"dashcam ({self.renderer.condition}) + {len(detection)} boxes",
            "heat map",
            "highway-env top-down",
            "ego dynamics",
        )
        for (x, y), text in zip(((0, 0), (w, 0), (0, h), (w, h)), labels):
            cv2.putText(
                mosaic,
                text,
                (x + 8, y + h - 10),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                (255, 255, 255),
                1,
                cv2.LINE_AA,
            )
        if self.scale != 1.0:
            mosaic = cv2.resize(
                mosaic, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_AREA
            )
        return mosaic


def _build_parser() -> ArgumentParser:
    """The ``record`` command's arguments."""
    p = ArgumentParser(prog="python -m envcomplex.sim.record", description=__doc__.splitlines()[0])
    p.add_argument("--env", default="highway-fast-v0", help="highway-env id")
    p.add_argument("--seconds", type=positive, default=20.0, help="simulated time to record [s]")
    p.add_argument("--out", type=Path, required=True, help="output .mp4 (or .png with --png)")
    p.add_argument("--png", action="store_true", help="write only the last frame, as a PNG")
    p.add_argument("--condition", default="day", choices=list(CONDITIONS), help="dashcam condition")
    p.add_argument("--detector", default="oracle", help="detector name (oracle, yolo, ...)")
    p.add_argument("--seed", type=int, default=0, help="env reset and action seed")
    p.add_argument(
        "--sim-hz",
        type=positive,
        default=15.0,
        help="simulation frequency [Hz]: one video frame per simulation step",
    )
    p.add_argument(
        "--policy",
        default="idle",
        choices=["idle", "random"],
        help="ego actions: IDLE (the env's own speed and lane keeping) or random",
    )
    p.add_argument("--width", type=at_least(16), default=640, help="dashcam width [px]")
    p.add_argument("--height", type=at_least(16), default=360, help="dashcam height [px]")
    p.add_argument("--scale", type=float, default=1.0, help="scale of the written mosaic")
    return p


def _write_png(out: Path, frame: np.ndarray) -> None:
    """``frame`` as a PNG at ``out``, written atomically."""
    ok, buf = cv2.imencode(".png", frame, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise RuntimeError("OpenCV could not encode the PNG")
    atomic_write_bytes(out, buf.tobytes())


def _write_mp4(out: Path, frames: list[np.ndarray], fps: float) -> None:
    """``frames`` as an mp4v video at ``fps`` at ``out``, written in a temporary folder
    beside it and moved into place."""
    h, w = frames[0].shape[:2]
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        tmp_path = Path(tmp) / out.name
        writer = cv2.VideoWriter(str(tmp_path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        if not writer.isOpened():
            raise RuntimeError(f"OpenCV could not open a video writer for {tmp_path}")
        for f in tqdm(frames, desc="writing video", unit="frame"):
            writer.write(f)
        writer.release()
        tmp_path.replace(out)


def main(argv: list[str] | None = None) -> Path:
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the ids)

    p = _build_parser()
    args = p.parse_args(argv)
    if not 0.1 <= args.scale <= 4:
        p.error(f"--scale must be in [0.1, 4], got {args.scale}")

    try:
        detector = make_detector(args.detector)
    except (ValueError, TypeError, FileNotFoundError) as e:
        raise UsageError(f"--detector {args.detector}: {e}") from None
    try:
        env = gym.make(
            args.env, render_mode="rgb_array", config={"simulation_frequency": args.sim_hz}
        )
    except gym.error.Error as e:
        raise UsageError(f"--env {args.env}: {e}") from None
    renderer = DashcamRenderer(args.width, args.height, condition=args.condition, seed=args.seed)
    rec = Recorder(env, renderer, detector, args.sim_hz, args.scale)
    env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    frames: list[np.ndarray] = []
    if not args.png:  # one video frame at reset and after every simulation step
        frames.append(rec.frame())
        SimulationStepHook(env, lambda e, dt: frames.append(rec.frame()))
    policy_hz = env.unwrapped.config["policy_frequency"]
    steps = max(1, int(round(args.seconds * policy_hz)))
    idle = env.unwrapped.action_type.actions_indexes.get("IDLE", 1)
    for _ in tqdm(range(steps), desc=f"simulating {args.env}", unit="step"):
        action = env.action_space.sample() if args.policy == "random" else idle
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    make_out_dir(args.out.parent)
    if args.png:
        out = args.out.with_suffix(".png")
        _write_png(out, rec.frame())
    else:
        out = args.out.with_suffix(".mp4")
        _write_mp4(out, frames, args.sim_hz)
    env.close()
    print(f"wrote {out}")
    return out


if __name__ == "__main__":
    raise SystemExit(run(main))
