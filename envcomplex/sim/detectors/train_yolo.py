"""Train the compact YOLO on dashcam frames labelled by the oracle.

    python -m envcomplex.sim.detectors.train_yolo --out runs/yolo-sim

1. Frames: episodes of highway-fast-v0 (random lane count and density; in 80 % of them
   (``--obstacle-share``) 2-5 obstacles (``--obstacles``) on the lanes ahead, topped up as
   the ego passes them, since merge-v0's single obstacle alone is too rare), merge-v0 and
   roundabout-v0 with random meta-actions, one condition (day/night/rain) per episode,
   one frame per policy step, each labelled by ``DashcamRenderer.visible_objects``. Training
   episodes use seeds ``0 ..``, held-out episodes seeds ``100000 ..``. Episodes are drawn at
   the ``--frame-sizes`` in turn (default 640x360), their sky cropped and letterboxed to the
   network's input (``envcomplex.sim.detectors.yolo.letterbox``), and cached in ``OUT/cache/*.npz``
   (reused on rerun; not for committing).
2. Training: YOLOv5-style targets (anchors within a 4x size ratio, the centre cell and its
   two nearest neighbours), GIoU box loss, objectness towards the IoU, BCE classes; AdamW
   with warm-up and cosine decay, horizontal flips and brightness jitter, an EMA of the
   weights. A checkpoint after every epoch (``OUT/checkpoint.pt``) makes it resumable.
   ``--init WEIGHTS`` starts from trained weights instead of from scratch (their runs are
   kept in the new ``.json`` under ``init``).
3. Evaluation: mAP@0.5 per condition on the held-out frames
   (:mod:`envcomplex.sim.detectors.average_precision`), with ground-truth boxes and
   detections lower than ``--eval-min-height`` px (at 640x360) as don't-care, and also over
   all boxes. Writes ``OUT/yolo-sim.safetensors`` and ``OUT/yolo-sim.json``.
"""

from __future__ import annotations

import hashlib
import json
import math
import shlex
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from envcomplex.cli import ArgumentParser, at_least, make_out_dir, positive, run
from envcomplex.detection.base import Detection
from envcomplex.io import atomic_write_bytes, atomic_write_json
from envcomplex.seeding import seed_everything
from envcomplex.sim.camera import parse_frame_size
from envcomplex.sim.conditions import CONDITIONS
from envcomplex.sim.detectors.average_precision import average_precision, bootstrap_map_interval
from envcomplex.sim.detectors.yolo import (
    YoloConfig,
    YoloNet,
    decode,
    letterbox,
    load_meta,
    load_model,
    postprocess,
    run_network,
    to_input_boxes,
    to_tensor,
)

FRAME_SIZE = (640, 360)
VAL_SEED_START = 100_000
ENV_IDS = ("highway-fast-v0", "highway-fast-v0", "merge-v0", "roundabout-v0")
OBSTACLES = (0.8, 2, 5)  # share of highway episodes with obstacles ahead; least, most


# ------------------------------------------------------------------------------ frames
def check_obstacles(obstacles: tuple[float, int, int]) -> None:
    """Refuse obstacle settings ``(share, least, most)`` outside ``[0, 1]``, ``0 <= least
    <= most``, by name."""
    share, least, most = obstacles
    if not (0.0 <= share <= 1.0 and 0 <= least <= most):
        raise ValueError(
            f"obstacles must be (share in [0, 1], least >= 0, most >= least), got {obstacles} "
            "(--obstacle-share, --obstacles LEAST MOST)"
        )


@dataclass
class FrameSet:
    """Letterboxed frames and their oracle boxes (in input px)."""

    images: np.ndarray  # (N, H, W, 3) uint8 BGR
    boxes: list[np.ndarray]  # N x (M, 4) xyxy [input px]
    classes: list[np.ndarray]  # N x (M,) int
    conditions: np.ndarray  # (N,) str


def episode_frames(
    seed: int,
    frames_per_episode: int,
    envs: dict,
    frame_size: tuple[int, int] = FRAME_SIZE,
    label_size: tuple[int, int] | None = None,
    obstacles: tuple[float, int, int] = OBSTACLES,
) -> Iterator[tuple[np.ndarray, Detection, str]]:
    """The frames of episode ``seed``, drawn at ``frame_size``, with the oracle's boxes taken
    in a frame of ``label_size`` (None: the frame's own) and the episode's condition; ``envs``
    keeps one env per id across episodes. ``obstacles``: ``(share, least, most)``, the share
    of highway episodes with obstacles placed ahead and how many, drawn uniformly from
    ``least..most``."""
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the ids)

    from envcomplex.sim.dashcam import DashcamRenderer

    rng = np.random.default_rng(seed)
    env_id = ENV_IDS[seed % len(ENV_IDS)]
    condition = list(CONDITIONS)[int(rng.integers(len(CONDITIONS)))]
    env_config = {}
    if env_id.startswith("highway"):
        env_config = {
            "lanes_count": int(rng.integers(2, 6)),
            "vehicles_density": float(rng.uniform(0.8, 2.2)),
            "vehicles_count": 30,
        }
    if env_id not in envs:
        envs[env_id] = gym.make(env_id)
    env = envs[env_id]
    env.unwrapped.configure(env_config)  # applied by the next reset
    env.reset(seed=seed)
    n_obstacles = 0
    share, least, most = obstacles
    if env_id.startswith("highway") and rng.random() < share:
        n_obstacles = int(rng.integers(least, most + 1))
        _place_obstacles(env.unwrapped, rng, n_obstacles)
    env.action_space.seed(seed)
    renderer = DashcamRenderer(*frame_size, condition=condition, seed=seed)
    for _ in range(frames_per_episode):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if n_obstacles:  # the ego passes them in seconds: keep n_obstacles ahead
            _place_obstacles(env.unwrapped, rng, n_obstacles - _drop_passed(env.unwrapped))
        frame, det = renderer.render_with_objects(env, True, label_size)
        yield frame, det, condition
        if terminated or truncated:
            break


def _letterboxed(
    frames: Iterator[tuple[np.ndarray, Detection, str]],
    config: YoloConfig,
    frame_size: tuple[int, int],
    label_size: tuple[int, int] | None,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, str]]:
    """:func:`episode_frames`' frames letterboxed to the input, their boxes (taken in a frame
    of ``label_size``, None: the frame's own) mapped to it and their classes as ids."""
    out = []
    w, h = config.input_width, config.input_height
    for frame, det, condition in frames:
        img, scale, ox, oy = letterbox(frame, w, h, config.crop_top)
        if label_size is not None:  # boxes of a frame label_size[0] / frame_size[0] as wide
            scale *= frame_size[0] / label_size[0]
        boxes, keep = to_input_boxes(det.boxes, scale, ox, oy, w, h)
        cls = np.array([config.classes.index(c) for c in det.categories], dtype=np.int64)
        out.append((img, boxes[keep], cls[keep], condition))
    return out


def _drop_passed(base: object) -> int:
    """Remove the obstacles more than 10 m behind the ego; return how many are left."""
    from highway_env.vehicle.objects import Obstacle

    ego = base.vehicle
    heading = np.array([math.cos(ego.heading), math.sin(ego.heading)])
    keep = [
        o
        for o in base.road.objects
        if not isinstance(o, Obstacle) or np.dot(o.position - ego.position, heading) > -10.0
    ]
    base.road.objects[:] = keep
    return sum(isinstance(o, Obstacle) for o in keep)


def _place_obstacles(base: object, rng: np.random.Generator, count: int) -> None:
    """Put ``count`` obstacles on random lanes 25..160 m ahead of the ego (highway only)."""
    from highway_env.vehicle.objects import Obstacle

    ego = base.vehicle
    _from, _to, _ = ego.lane_index
    n_lanes = len(base.road.network.graph[_from][_to])
    for _ in range(count):
        lane = base.road.network.get_lane((_from, _to, int(rng.integers(n_lanes))))
        s = lane.local_coordinates(ego.position)[0] + rng.uniform(25.0, 160.0)
        base.road.objects.append(Obstacle(base.road, lane.position(s, 0.0), lane.heading_at(s)))


def episode_frame_size(seed: int, frame_sizes: Sequence[tuple[int, int]]) -> tuple[int, int]:
    """The frame size episode ``seed`` is drawn at: the sizes take turns over the episodes
    of each env id (so that every env id is drawn at every size)."""
    return tuple(frame_sizes[(seed // len(ENV_IDS)) % len(frame_sizes)])


def make_frames(
    seeds: range,
    frames_per_episode: int,
    config: YoloConfig,
    cache: Path,
    desc: str,
    frame_sizes: Sequence[tuple[int, int]] = (FRAME_SIZE,),
    label_size: tuple[int, int] | None = None,
    obstacles: tuple[float, int, int] = OBSTACLES,
) -> FrameSet:
    """Render (or load from ``cache``) the frames of the episodes ``seeds``, each drawn at
    one of ``frame_sizes`` (:func:`episode_frame_size`; 640x360 is the dashcam's default)
    and letterboxed to the network's input. ``label_size``: take the oracle's boxes in a
    frame of that size (e.g. 640x360 boxes for 320x180 frames, free of the coarser pixel
    grid); None: in each frame's own. ``obstacles``: see ``episode_frames``."""
    frame_sizes = [tuple(int(v) for v in size) for size in frame_sizes]
    if not frame_sizes:
        raise ValueError("make_frames needs at least one frame size")
    check_obstacles(obstacles)
    share, least, most = obstacles
    settings = [seeds.start, seeds.stop, frames_per_episode, config.to_dict(), 5]
    if frame_sizes != [FRAME_SIZE]:
        settings.append(frame_sizes if len(frame_sizes) > 1 else list(frame_sizes[0]))
    if label_size is not None:
        settings.append(["labels", *label_size])
    if tuple(obstacles) != OBSTACLES:
        settings.append(["obstacles", float(share), int(least), int(most)])
    key = hashlib.sha1(json.dumps(settings).encode()).hexdigest()[:12]
    path = cache / f"{desc}-{key}.npz"
    if path.is_file():
        z = np.load(path)
        split = np.cumsum(z["counts"])[:-1]
        return FrameSet(
            z["images"],
            np.split(z["boxes"], split),
            np.split(z["classes"], split),
            z["conditions"],
        )
    items, envs = [], {}
    for seed in tqdm(seeds, desc=f"rendering {desc} episodes", unit="ep"):
        size = episode_frame_size(seed, frame_sizes)
        frames = episode_frames(seed, frames_per_episode, envs, size, label_size, obstacles)
        items.extend(_letterboxed(frames, config, size, label_size))
    for env in envs.values():
        env.close()
    images = np.stack([it[0] for it in items])
    boxes = [it[1] for it in items]
    classes = [it[2] for it in items]
    conditions = np.array([it[3] for it in items])
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(
        tmp,
        images=images,
        boxes=np.concatenate(boxes).reshape(-1, 4),
        classes=np.concatenate(classes),
        counts=np.array([len(b) for b in boxes]),
        conditions=conditions,
    )
    tmp.replace(path)
    return FrameSet(images, boxes, classes, conditions)


# ------------------------------------------------------------------------------ loss
def _giou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """GIoU of boxes ``(P, 4)`` ``[cx, cy, w, h]``."""
    a1, a2 = a[:, :2] - a[:, 2:] / 2, a[:, :2] + a[:, 2:] / 2
    b1, b2 = b[:, :2] - b[:, 2:] / 2, b[:, :2] + b[:, 2:] / 2
    inter = (torch.min(a2, b2) - torch.max(a1, b1)).clamp(min=0).prod(1)
    union = a[:, 2:].prod(1) + b[:, 2:].prod(1) - inter + 1e-9
    hull = (torch.max(a2, b2) - torch.min(a1, b1)).prod(1) + 1e-9
    iou = inter / union
    return iou - (hull - union) / hull


_BALANCE = (4.0, 1.0, 0.4)  # objectness weight per scale, finest first (YOLOv5)
_OFFSETS = torch.tensor([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]], dtype=torch.float32)


def yolo_loss(
    outputs: list[torch.Tensor], targets: torch.Tensor, config: YoloConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    """Loss of raw outputs against ``targets`` ``(M, 6)`` ``[image, class, cx, cy, w, h]``."""
    bce = nn.BCEWithLogitsLoss()
    anchors = torch.tensor(config.anchors, dtype=torch.float32).view(3, 3, 2)
    lbox = outputs[0].new_zeros(())
    lobj, lcls = lbox.clone(), lbox.clone()
    n_cls = len(config.classes)
    for level, (out, stride) in enumerate(zip(outputs, config.strides)):
        b, _, h, w, _ = out.shape
        tobj = torch.zeros(out.shape[:4], dtype=out.dtype)
        if len(targets):
            anc = anchors[level] / stride  # (3, 2) [cells]
            t = targets.clone()
            t[:, 2:] /= stride
            ratio = t[:, None, 4:6] / anc[None]  # (M, 3, 2)
            ok = torch.max(ratio, 1 / ratio).max(2).values < 4.0  # (M, 3)
            ti, ai = ok.nonzero(as_tuple=True)
            t, ai = t[ti], ai
            gxy = t[:, 2:4]
            frac = gxy % 1.0
            # the centre cell and the two neighbours the centre is nearest to
            use = torch.stack(
                [
                    torch.ones_like(frac[:, 0], dtype=torch.bool),
                    (frac[:, 0] > 0.5) & (gxy[:, 0] < w - 1),
                    (frac[:, 1] > 0.5) & (gxy[:, 1] < h - 1),
                    (frac[:, 0] < 0.5) & (gxy[:, 0] > 1),
                    (frac[:, 1] < 0.5) & (gxy[:, 1] > 1),
                ]
            )  # (5, P)
            k, p = use.nonzero(as_tuple=True)
            if not len(p):  # no target fits this scale's anchors: only objectness is learnt
                lobj = lobj + bce(out[..., 4], tobj) * _BALANCE[level]
                continue
            t, ai = t[p], ai[p]
            cell = (t[:, 2:4] + _OFFSETS[k] * 0.5).floor()
            gi = cell[:, 0].clamp(0, w - 1).long()
            gj = cell[:, 1].clamp(0, h - 1).long()
            bi = t[:, 0].long()
            pred = out[bi, ai, gj, gi]  # (P, 5 + C)
            pxy = pred[:, :2].sigmoid() * 2 - 0.5
            pwh = (pred[:, 2:4].sigmoid() * 2) ** 2 * anc[ai]
            target_box = torch.cat([t[:, 2:4] - torch.stack([gi, gj], 1), t[:, 4:6]], 1)
            giou = _giou(torch.cat([pxy, pwh], 1), target_box)
            lbox = lbox + (1.0 - giou).mean()
            tobj[bi, ai, gj, gi] = giou.detach().clamp(0).to(tobj.dtype)
            if n_cls > 1:
                tcls = torch.zeros_like(pred[:, 5:])
                tcls[torch.arange(len(t)), t[:, 1].long()] = 1.0
                lcls = lcls + bce(pred[:, 5:], tcls)
        lobj = lobj + bce(out[..., 4], tobj) * _BALANCE[level]
    bs = outputs[0].shape[0]
    loss = (0.05 * lbox + 1.0 * lobj + 0.25 * lcls) * bs
    parts = {"box": lbox.item(), "obj": lobj.item(), "cls": lcls.item()}
    return loss, parts


# ------------------------------------------------------------------------------ training
def _batch(frames: FrameSet, idx: np.ndarray, rng: np.random.Generator, augment: bool):
    images = frames.images[idx]
    targets = []
    w = images.shape[2]
    out = []
    for k, (img, i) in enumerate(zip(images, idx)):
        boxes = frames.boxes[i].copy()
        if augment:
            if rng.random() < 0.5:
                img = img[:, ::-1]
                boxes[:, [0, 2]] = w - boxes[:, [2, 0]]
            gain = rng.uniform(0.75, 1.25)
            img = np.clip(img.astype(np.float32) * gain + rng.uniform(-12, 12), 0, 255)
            img = img.astype(np.uint8)
        out.append(img)
        cxcy = (boxes[:, :2] + boxes[:, 2:]) / 2
        wh = boxes[:, 2:] - boxes[:, :2]
        cls = frames.classes[i].astype(np.float32)
        targets.append(
            np.concatenate([np.full((len(boxes), 1), k, np.float32), cls[:, None], cxcy, wh], 1)
        )
    return to_tensor(out), torch.from_numpy(np.concatenate(targets).reshape(-1, 6))


class EMA:
    """Exponential moving average of a model's weights (decay ramps up over training)."""

    def __init__(self, model: nn.Module, decay: float = 0.999) -> None:
        self.model = YoloNet(model.config)
        self.model.load_state_dict(model.state_dict())
        self.model.eval()
        self.decay, self.updates = decay, 0

    def update(self, model: nn.Module) -> None:
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / 2000))
        with torch.no_grad():
            src = model.state_dict()
            for k, v in self.model.state_dict().items():
                if v.dtype.is_floating_point:
                    v.mul_(d).add_(src[k].detach(), alpha=1 - d)
                else:
                    v.copy_(src[k])


# what mAP is computed at: nearly every detection, NMS at 0.6, up to 300 per frame
EVAL_THRESHOLDS = {"conf_threshold": 0.001, "iou_threshold": 0.6, "max_boxes": 300}


def predict(model: YoloNet, images: np.ndarray, batch: int = 32) -> list[Detection]:
    """Detections (input px) of letterboxed ``images`` at ``EVAL_THRESHOLDS``."""
    cfg, out = model.config, []
    conf, iou = EVAL_THRESHOLDS["conf_threshold"], EVAL_THRESHOLDS["iou_threshold"]
    model.eval()
    with torch.inference_mode():
        for s in range(0, len(images), batch):
            dec = decode(run_network(model, to_tensor(list(images[s : s + batch]))), cfg)
            for boxes, cls, score in postprocess(
                dec, cfg.classes, conf, iou, EVAL_THRESHOLDS["max_boxes"]
            ):
                out.append(Detection(boxes, [cfg.classes[c] for c in cls], score))
    return out


def evaluate(
    model: YoloNet, frames: FrameSet, min_height_px: float, bootstrap: int = 0
) -> dict[str, float]:
    """mAP@0.5 per condition and overall; ``min_height_px`` is at input resolution. With
    ``bootstrap`` resamples, also ``map50_<condition>_ci95``: a 95 % interval over images."""
    cfg = model.config
    preds = predict(model, frames.images)
    gts = [
        Detection(b, [cfg.classes[c] for c in k], np.ones(len(b)))
        for b, k in zip(frames.boxes, frames.classes)
    ]
    return maps_by_condition(preds, gts, frames.conditions, min_height_px, bootstrap)


def maps_by_condition(
    preds: Sequence[Detection],
    gts: Sequence[Detection],
    conditions: Sequence[str],
    min_height_px: float,
    bootstrap: int = 0,
) -> dict[str, float]:
    """``map50_<condition>`` (boxes lower than ``min_height_px`` ignored), ``..._all_sizes``
    (none ignored), ``ap50_<condition>_<class>``, ``frames_*``, ``boxes_*`` and with
    ``bootstrap`` resamples ``map50_<condition>_ci95``, for each condition and ``all``."""
    result = {}
    for cond in [*CONDITIONS, "all"]:
        sel = [i for i, c in enumerate(conditions) if cond in ("all", c)]
        if not sel:
            continue
        p, g = [preds[i] for i in sel], [gts[i] for i in sel]
        strict = average_precision(p, g, 0.5, min_height_px)
        loose = average_precision(p, g, 0.5, 0.0)
        result[f"map50_{cond}"] = strict.map
        if bootstrap:
            result[f"map50_{cond}_ci95"] = list(
                bootstrap_map_interval(p, g, 0.5, min_height_px, resamples=bootstrap)
            )
        result[f"map50_{cond}_all_sizes"] = loose.map
        for cls, ap in strict.ap.items():
            result[f"ap50_{cond}_{cls}"] = ap
        result[f"frames_{cond}"] = len(sel)
        result[f"boxes_{cond}"] = int(sum(strict.n_ground_truth.values()))
    return result


def evaluate_detectors(
    detectors: dict[str, object],
    seeds: range,
    frame_size: tuple[int, int] = FRAME_SIZE,
    frames_per_episode: int = 14,
    min_height_px: float = 10.0,
    bootstrap: int = 0,
    desc: str = "episodes",
) -> dict[str, dict[str, float]]:
    """mAP@0.5 (:func:`maps_by_condition`) of each detector (``detect(frames)``, e.g. a
    ``YoloDetector`` with its evaluation thresholds) on the frames of episodes ``seeds``
    drawn at ``frame_size``, against the oracle's boxes of the 640x360 frame scaled to it;
    ``min_height_px`` is at 640x360. Nothing is cached: the frames pass through once."""
    preds: dict[str, list[Detection]] = {name: [] for name in detectors}
    gts, conditions, envs = [], [], {}
    to_frame = frame_size[0] / FRAME_SIZE[0]
    for seed in tqdm(seeds, desc=f"detecting {desc}", unit="ep"):
        items = list(episode_frames(seed, frames_per_episode, envs, frame_size, FRAME_SIZE))
        if not items:
            continue
        frames = [frame for frame, _, _ in items]
        for name, detector in detectors.items():
            preds[name].extend(detector.detect(frames))
        for _, det, condition in items:
            gts.append(Detection(det.boxes * to_frame, det.categories, np.ones(len(det))))
            conditions.append(condition)
    for env in envs.values():
        env.close()
    height = min_height_px * to_frame
    return {
        name: maps_by_condition(p, gts, conditions, height, bootstrap) for name, p in preds.items()
    }


def _add_run_arguments(p: ArgumentParser) -> None:
    """The output folder, the episodes and the optimisation settings."""
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--train-episodes", type=at_least(1), default=240, help="training episodes (seeds 0..)"
    )
    p.add_argument(
        "--val-episodes", type=at_least(1), default=60, help="held-out episodes (seeds 100000..)"
    )
    p.add_argument("--frames-per-episode", type=at_least(1), default=14, help="frames per episode")
    p.add_argument("--epochs", type=at_least(1), default=20, help="training epochs")
    p.add_argument("--batch", type=at_least(1), default=16, help="batch size")
    p.add_argument("--lr", type=positive, default=2e-3, help="peak AdamW learning rate")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation and batches")
    p.add_argument("--threads", type=at_least(1), default=1, help="torch threads")


def _add_frame_arguments(p: ArgumentParser) -> None:
    """The network's input and how the frames are drawn and labelled."""
    p.add_argument(
        "--input-height",
        type=int,
        default=YoloConfig.input_height,
        help="network input height [px] (a multiple of 32; the width is 320)",
    )
    p.add_argument(
        "--crop-top",
        type=float,
        default=YoloConfig.crop_top,
        help="share of the frame's rows above what the network sees (the sky; 0: none)",
    )
    p.add_argument(
        "--frame-sizes",
        type=parse_frame_size,
        nargs="+",
        default=[FRAME_SIZE],
        metavar="WxH",
        help="sizes the frames are drawn at, taking turns over the episodes (the smallest "
        "is what ComplexityObservation draws for this detector)",
    )
    p.add_argument(
        "--label-size",
        type=parse_frame_size,
        default=None,
        metavar="WxH",
        help="take the oracle's boxes in a frame of this size (e.g. 640x360: exact boxes "
        "for frames drawn smaller); default: each frame's own",
    )
    p.add_argument(
        "--obstacles",
        type=int,
        nargs=2,
        default=list(OBSTACLES[1:]),
        metavar=("LEAST", "MOST"),
        help="obstacles placed on the lanes ahead in a highway episode, drawn from LEAST..MOST",
    )
    p.add_argument(
        "--obstacle-share",
        type=float,
        default=OBSTACLES[0],
        help="share of highway episodes with obstacles (merge-v0 has its own one)",
    )


def build_parser() -> ArgumentParser:
    """The ``train_yolo`` command's arguments."""
    p = ArgumentParser(
        prog="python -m envcomplex.sim.detectors.train_yolo", description=__doc__.splitlines()[0]
    )
    _add_run_arguments(p)
    _add_frame_arguments(p)
    p.add_argument(
        "--init",
        type=Path,
        default=None,
        help="start from these YOLO weights (.safetensors with its .json; same widths, "
        "blocks, classes and anchors; the input size may differ) instead of from scratch",
    )
    p.add_argument(
        "--eval-min-height",
        type=at_least(0.0, float),
        default=10.0,
        help="ground-truth boxes and detections lower than this [px at 640x360] are "
        "don't-care in map50_*",
    )
    return p


@dataclass(frozen=True)
class _LearningRate:
    """Linear warm-up over the first tenth of the steps (at most 300), then a half cosine
    from ``peak`` down to 5 % of it at the last step."""

    peak: float
    steps_per_epoch: int
    epochs: int

    @property
    def total(self) -> int:
        return self.steps_per_epoch * self.epochs

    @property
    def warmup(self) -> int:
        return min(300, self.total // 10)

    def at(self, step: int) -> float:
        """The learning rate of the run's step ``step`` (counted from 0 over all epochs)."""
        warmup, total = self.warmup, self.total
        return self.peak * (
            step / warmup
            if step < warmup
            else 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * (step - warmup) / (total - warmup)))
        )


def _resume(ckpt: Path, model: YoloNet, ema: EMA, opt, rng: np.random.Generator):
    """Load the checkpoint ``ckpt`` (when there is one) into the model, its average, the
    optimizer and ``rng``; return (epochs done, log, runs) - (0, [], []) without one."""
    if not ckpt.is_file():
        return 0, [], []
    state = torch.load(ckpt, weights_only=False)
    model.load_state_dict(state["model"])
    ema.model.load_state_dict(state["ema"])
    ema.updates = state["ema_updates"]
    opt.load_state_dict(state["opt"])
    rng.bit_generator.state = state["rng"]
    print(f"resuming from {ckpt} after epoch {state['epoch']}")
    return state["epoch"], state["log"], state.get("runs", [])


def _train_epoch(
    model: YoloNet,
    ema: EMA,
    opt,
    train: FrameSet,
    rng: np.random.Generator,
    epoch: int,
    lr: _LearningRate,
    batch: int,
    desc: str,
) -> list[float]:
    """One epoch over ``train`` in batches of ``batch`` shuffled by ``rng``, the learning
    rate set each step; returns the steps' losses."""
    model.train()
    order = rng.permutation(len(train.images))
    bar = tqdm(range(lr.steps_per_epoch), desc=desc, unit="batch")
    losses = []
    for step in bar:
        step_lr = lr.at(epoch * lr.steps_per_epoch + step)
        for group in opt.param_groups:
            group["lr"] = step_lr
        x, t = _batch(train, order[step * batch : (step + 1) * batch], rng, True)
        loss, parts = yolo_loss(model(x), t, model.config)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()
        ema.update(model)
        losses.append(loss.item())
        bar.set_postfix(
            loss=f"{np.mean(losses[-50:]):.3f}",
            lr=f"{step_lr:.1e}",
            **{k: f"{v:.3f}" for k, v in parts.items()},
        )
    return losses


def _save_checkpoint(ckpt: Path, model, ema: EMA, opt, epochs_done: int, log, rng, runs):
    """Everything a resume needs after ``epochs_done`` epochs, written atomically."""
    buf = _to_bytes(
        {
            "model": model.state_dict(),
            "ema": ema.model.state_dict(),
            "ema_updates": ema.updates,
            "opt": opt.state_dict(),
            "epoch": epochs_done,
            "log": log,
            "rng": rng.bit_generator.state,
            "runs": runs,
        }
    )
    atomic_write_bytes(ckpt, buf)


def _write_weights(path: Path, model: YoloNet) -> Path:
    """``model``'s weights as safetensors at ``path``."""
    from safetensors.torch import save

    atomic_write_bytes(path, save({k: v.contiguous() for k, v in model.state_dict().items()}))
    return path


def _metadata(args, config: YoloConfig, command: str, runs, init_runs, train, val, ema, final, log):
    """The weights' ``.json``: how they were trained, on what, and how well they do."""
    obstacles = (args.obstacle_share, *args.obstacles)
    return {
        "config": config.to_dict(),
        "command": command,
        # every invocation that trained these weights (a resumed run recomputes the cosine
        # schedule over its own --epochs, so the whole list reproduces them, not the last one)
        "runs": runs,
        "seed": args.seed,
        "init": None if args.init is None else {"weights": str(args.init), "runs": init_runs},
        "frame_sizes": [list(size) for size in args.frame_sizes],
        "label_size": None if args.label_size is None else list(args.label_size),
        "obstacles": {"share": obstacles[0], "least": obstacles[1], "most": obstacles[2]},
        "train_seeds": [0, args.train_episodes - 1],
        "val_seeds": [VAL_SEED_START, VAL_SEED_START + args.val_episodes - 1],
        "train_frames": len(train.images),
        "val_frames": len(val.images),
        "eval_min_height_px_at_640x360": args.eval_min_height,
        "parameters": sum(v.numel() for v in ema.model.parameters()),
        "evaluation": final,
        "log": log,
    }


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    p = build_parser()
    args = p.parse_args(argv)
    obstacles = (args.obstacle_share, *args.obstacles)
    try:  # before any frame is drawn
        check_obstacles(obstacles)
        config = YoloConfig(input_height=args.input_height, crop_top=args.crop_top)
    except ValueError as e:
        p.error(str(e))
    if args.init is not None and not args.init.is_file():
        p.error(f"--init {args.init}: no such file")
    torch.set_num_threads(args.threads)
    out = make_out_dir(args.out)

    # frames: rendered once, then read from the cache
    sizes = [tuple(size) for size in args.frame_sizes]
    frames = (args.frames_per_episode, config, out / "cache")
    train_seeds = range(args.train_episodes)
    val_seeds = range(VAL_SEED_START, VAL_SEED_START + args.val_episodes)
    train = make_frames(train_seeds, *frames, "train", sizes, args.label_size, obstacles)
    val = make_frames(val_seeds, *frames, "val", sizes, args.label_size, obstacles)

    # the network, its average and optimizer, from scratch, --init or the checkpoint
    rng = seed_everything(args.seed)
    model = YoloNet(config)
    init_runs = None if args.init is None else _load_init(model, args.init)
    ema = EMA(model)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=5e-4)
    lr = _LearningRate(args.lr, len(train.images) // args.batch, args.epochs)
    ckpt = out / "checkpoint.pt"
    start_epoch, log, runs = _resume(ckpt, model, ema, opt, rng)
    command = "python -m envcomplex.sim.detectors.train_yolo " + shlex.join(argv)
    runs.append({"command": command, "first_epoch": start_epoch + 1})

    # training: a checkpoint after every epoch, mAP every 5 and at the end
    min_height_px = args.eval_min_height * config.input_width / 640
    t_start = time.time()
    for epoch in range(start_epoch, args.epochs):
        desc = f"epoch {epoch + 1}/{args.epochs}"
        losses = _train_epoch(model, ema, opt, train, rng, epoch, lr, args.batch, desc)
        entry = {
            "epoch": epoch + 1,
            "loss": float(np.mean(losses)),
            "seconds": time.time() - t_start,
        }
        if (epoch + 1) % 5 == 0 or epoch + 1 == args.epochs:
            entry.update(evaluate(ema.model, val, min_height_px))
        log.append(entry)
        print(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in entry.items()}))
        _save_checkpoint(ckpt, model, ema, opt, epoch + 1, log, rng, runs)

    final = evaluate(ema.model, val, min_height_px)
    weights = _write_weights(out / "yolo-sim.safetensors", ema.model)
    meta = _metadata(args, config, command, runs, init_runs, train, val, ema, final, log)
    atomic_write_json(out / "yolo-sim.json", meta)
    print(json.dumps(final, indent=1))
    print(f"wrote {weights} and {out / 'yolo-sim.json'}")
    return meta


def _load_init(model: YoloNet, path: Path) -> list[dict]:
    """Copy the weights of ``path`` into ``model`` and return the runs that made them (from
    its ``.json``, the runs of the weights it was itself started from first): the
    convolutions do not depend on the input size, so only the input geometry may differ
    between the two configs."""
    meta = load_meta(path)
    init = load_model(path, meta)
    mine, theirs = model.config.to_dict(), init.config.to_dict()
    geometry = ("input_width", "input_height", "crop_top")
    differ = [k for k in mine if k not in geometry and mine[k] != theirs[k]]
    if differ:
        raise ValueError(f"--init {path}: its config differs in {differ}; only {geometry} may")
    model.load_state_dict(init.state_dict())
    before = (meta.get("init") or {}).get("runs", [])  # weights that were fine-tuned, too
    return before + meta.get("runs", [{"command": meta.get("command"), "first_epoch": 1}])


def _to_bytes(obj: object) -> bytes:
    import io

    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


if __name__ == "__main__":
    raise SystemExit(run(main))
