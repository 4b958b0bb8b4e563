"""A compact YOLOv3-style detector for the dashcam, and ``YoloDetector`` that runs it.

The network (read top to bottom): a residual Darknet-like backbone (3x3 stride-2 convs, each
followed by residual 1x1 -> 3x3 bottlenecks), a top-down path as in YOLOv3 (upsample, concat
with the finer level), and one anchor head per scale (strides 8, 16, 32, three anchors each)
predicting ``[tx, ty, tw, th, objectness, class logits]`` per anchor and cell.

Decoding (YOLOv5's bounded form): centre ``(2 sigmoid(t) - 0.5 + cell) * stride``, size
``(2 sigmoid(t))^2 * anchor``; score = objectness x class probability; class-aware NMS
(OpenCV's ``NMSBoxesBatched``). Frames lose their top ``crop_top`` (the sky, where no box
reaches) and are letterboxed to the input size (640x360 or 320x180 -> 320x128); boxes are
mapped back to the frame.

A frame with at least ``zoom`` times the pixels the input needs (640x360 for ``zoom=2``) also
gets a telephoto pass: the window of the input's size around the horizon's centre at
``zoom`` times the scale, which a pinhole camera shows as the scene with everything nearer
by that factor. Its detections lower than ``zoom_max_height`` input px that do not touch the
window's edge join the first pass's, merged by class-aware NMS. 320x180 frames (what
``ComplexityObservation`` draws) get one pass. Why the crop and the pass, and how they
were chosen: docs/simulator.md.

Shipped weights: ``envcomplex/weights/yolo-sim.safetensors`` with ``yolo-sim.json`` (config,
the exact training commands, seed and held-out mAP@0.5 per condition; docs/weights.md).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from envcomplex.config import reject_unknown_keys
from envcomplex.detection.base import Detection

PRECISIONS = ("auto", "float32", "bfloat16")
WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"
SHIPPED_WEIGHTS = WEIGHTS_DIR / "yolo-sim.safetensors"
PAD_VALUE = 114  # letterbox grey


@dataclass(frozen=True)
class YoloConfig:
    """Shape of the network; the only constructor argument of ``YoloNet``."""

    classes: tuple[str, ...] = ("car", "obstacle")
    input_width: int = 320  # [px], a multiple of 32
    input_height: int = 128  # [px], a multiple of 32
    crop_top: float = 104 / 360  # the share of the frame's rows above what the network sees
    widths: tuple[int, ...] = (16, 32, 64, 128, 192)  # channels at strides 2, 4, 8, 16, 32
    blocks: tuple[int, ...] = (0, 1, 2, 2, 1)  # residual blocks after each downsampling
    # anchors [px at input size], (w, h) per anchor, finest scale (stride 8) first
    anchors: tuple[tuple[float, float], ...] = (
        (4, 3),
        (8, 6),
        (14, 10),
        (24, 16),
        (40, 26),
        (64, 40),
        (100, 64),
        (160, 100),
        (260, 170),
    )

    def __post_init__(self) -> None:
        if self.input_width % 32 or self.input_height % 32:
            raise ValueError(
                f"YoloConfig input size must be multiples of 32, got "
                f"{self.input_width}x{self.input_height}"
            )
        if len(self.widths) != 5 or len(self.blocks) != 5:
            raise ValueError("YoloConfig.widths and .blocks need 5 entries (strides 2..32)")
        if len(self.anchors) != 9:
            raise ValueError(f"YoloConfig.anchors needs 9 (w, h) pairs, got {len(self.anchors)}")
        if not self.classes:
            raise ValueError("YoloConfig.classes must not be empty")
        if not 0.0 <= self.crop_top < 1.0:
            raise ValueError(f"YoloConfig.crop_top must be in [0, 1), got {self.crop_top!r}")

    @property
    def strides(self) -> tuple[int, int, int]:
        return (8, 16, 32)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> YoloConfig:
        """Build from JSON; unknown keys raise ``ValueError`` naming them."""
        reject_unknown_keys(cls, data, "YoloConfig key", ValueError)
        data = dict(data)
        data.setdefault("crop_top", 0.0)  # configs from before the crop saw whole frames
        for key in ("classes", "widths", "blocks"):
            if key in data:
                data[key] = tuple(data[key])
        if "anchors" in data:
            data["anchors"] = tuple(tuple(float(v) for v in a) for a in data["anchors"])
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def conv(c_in: int, c_out: int, k: int = 3, s: int = 1) -> nn.Sequential:
    """Conv -> BatchNorm -> LeakyReLU(0.1), Darknet's unit."""
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, k, s, k // 2, bias=False),
        nn.BatchNorm2d(c_out),
        nn.LeakyReLU(0.1, inplace=True),
    )


class Residual(nn.Module):
    """Darknet's residual bottleneck: x + conv3x3(conv1x1(x))."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.body = nn.Sequential(conv(c, c // 2, 1), conv(c // 2, c, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class YoloNet(nn.Module):
    """Backbone, top-down path and three anchor heads."""

    def __init__(self, config: YoloConfig) -> None:
        super().__init__()
        self.config = config
        w, n_out = config.widths, 3 * (5 + len(config.classes))
        stages, c_in = [], 3
        for c, n in zip(w, config.blocks):
            stages.append(nn.Sequential(conv(c_in, c, 3, 2), *[Residual(c) for _ in range(n)]))
            c_in = c
        self.stages = nn.ModuleList(stages)
        self.neck5 = nn.Sequential(conv(w[4], w[4] // 2, 1), conv(w[4] // 2, w[4], 3))
        self.lat5 = conv(w[4], w[3] // 2, 1)
        self.neck4 = nn.Sequential(
            conv(w[3] + w[3] // 2, w[3] // 2 * 1, 1), conv(w[3] // 2, w[3] + w[3] // 2, 3)
        )
        self.lat4 = conv(w[3] + w[3] // 2, w[2] // 2, 1)
        self.neck3 = nn.Sequential(
            conv(w[2] + w[2] // 2, w[2] // 2 * 1, 1), conv(w[2] // 2, w[2] + w[2] // 2, 3)
        )
        self.heads = nn.ModuleList(
            [nn.Conv2d(c, n_out, 1) for c in (w[2] + w[2] // 2, w[3] + w[3] // 2, w[4])]
        )
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.apply(self._init_weights)
        for head in self.heads:  # start with low objectness: few positives per image
            with torch.no_grad():
                head.bias.view(3, -1)[:, 4] = -5.0

    @torch.no_grad()
    def fuse(self) -> YoloNet:
        """Fold each BatchNorm into the conv before it (inference only; same outputs)."""
        for module in self.modules():
            if isinstance(module, nn.Sequential) and len(module) == 3:
                c, bn = module[0], module[1]
                if isinstance(c, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                    scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)  # (C_out,)
                    fused = nn.Conv2d(
                        c.in_channels,
                        c.out_channels,
                        c.kernel_size,
                        c.stride,
                        c.padding,
                        bias=True,
                    )
                    fused.weight.copy_(c.weight * scale.view(-1, 1, 1, 1))
                    fused.bias.copy_(bn.bias - bn.running_mean * scale)
                    module[0], module[1] = fused, nn.Identity()
        return self.eval()

    @staticmethod
    def _init_weights(m: nn.Module) -> None:
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, a=0.1, mode="fan_out", nonlinearity="leaky_relu")

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Images ``(B, 3, H, W)`` in [0, 1] -> raw head outputs, finest first.

        Each output is ``(B, 3, H / s, W / s, 5 + C)`` for stride ``s`` in (8, 16, 32).
        """
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        p3, p4, p5 = feats[2], feats[3], feats[4]  # (B, w2, H/8, W/8), (.. /16), (.. /32)
        n5 = self.neck5(p5)  # (B, w4, H/32, W/32)
        n4 = self.neck4(torch.cat([self.up(self.lat5(n5)), p4], 1))  # (B, 1.5 w3, H/16, W/16)
        n3 = self.neck3(torch.cat([self.up(self.lat4(n4)), p3], 1))  # (B, 1.5 w2, H/8, W/8)
        outs = []
        for head, feat in zip(self.heads, (n3, n4, n5)):
            y = head(feat)  # (B, 3 (5 + C), h, w)
            b, _, h, w = y.shape
            outs.append(y.view(b, 3, -1, h, w).permute(0, 1, 3, 4, 2).contiguous())
        return outs


def native_bfloat16() -> bool:
    """Whether this CPU computes bfloat16 natively (AVX512-BF16 or AMX tiles); elsewhere
    bfloat16 is emulated and slower than float32."""
    probes = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
    return any(getattr(torch.cpu, name, lambda: False)() for name in probes)


def resolve_precision(precision: str) -> torch.dtype:
    """``"float32"``, ``"bfloat16"``, or ``"auto"`` (bfloat16 where :func:`native_bfloat16`)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "auto":
        precision = "bfloat16" if native_bfloat16() else "float32"
    return getattr(torch, precision)


def for_inference(model: YoloNet, dtype: torch.dtype) -> YoloNet:
    """``model`` fused and in eval mode, its weights in ``dtype`` (bfloat16 channels-last:
    oneDNN's fast layout for it)."""
    model = model.fuse()
    if dtype != torch.float32:
        model = model.to(dtype=dtype, memory_format=torch.channels_last)
    return model


def run_network(model: YoloNet, x: torch.Tensor) -> list[torch.Tensor]:
    """Float32 images ``(B, 3, H, W)`` through ``model`` in its weights' dtype; float32
    raw outputs."""
    dtype = model.heads[0].weight.dtype
    if dtype == torch.float32:
        return model(x)
    return [y.float() for y in model(x.to(dtype).contiguous(memory_format=torch.channels_last))]


def decode(outputs: list[torch.Tensor], config: YoloConfig) -> torch.Tensor:
    """Raw head outputs -> ``(B, N, 5 + C)``: ``[cx, cy, w, h]`` [input px], objectness, classes.

    Objectness and class values are probabilities (sigmoid applied).
    """
    anchors = torch.tensor(config.anchors, dtype=outputs[0].dtype).view(3, 3, 2)
    decoded = []
    for level, (y, stride) in enumerate(zip(outputs, config.strides)):
        b, a, h, w, _ = y.shape
        gy, gx = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        grid = torch.stack([gx, gy], -1).to(y.dtype)  # (h, w, 2)
        s = y.sigmoid()
        xy = (s[..., :2] * 2 - 0.5 + grid) * stride  # (B, 3, h, w, 2)
        wh = (s[..., 2:4] * 2) ** 2 * anchors[level].view(1, 3, 1, 1, 2)
        decoded.append(torch.cat([xy, wh, s[..., 4:]], -1).view(b, -1, y.shape[-1]))
    return torch.cat(decoded, 1)


def letterbox(
    frame: np.ndarray, width: int, height: int, crop_top: float = 0.0
) -> tuple[np.ndarray, float, float, float]:
    """Drop the top ``crop_top`` of the rows, resize keeping the aspect ratio and pad with
    grey. Returns the image, ``scale`` and the offsets: input px = frame px * scale + offset."""
    top = int(round(frame.shape[0] * crop_top))
    frame = frame[top:]
    h0, w0 = frame.shape[:2]
    scale = min(width / w0, height / h0)
    nw, nh = int(round(w0 * scale)), int(round(h0 * scale))
    pad_x, pad_y = (width - nw) // 2, (height - nh) // 2
    out = np.full((height, width, 3), PAD_VALUE, dtype=np.uint8)
    resized = (
        frame if (nw, nh) == (w0, h0) else cv2.resize(frame, (nw, nh), interpolation=cv2.INTER_AREA)
    )
    out[pad_y : pad_y + nh, pad_x : pad_x + nw] = resized
    return out, scale, float(pad_x), pad_y - top * scale


def zoom_window(
    frame: np.ndarray, width: int, height: int, geometry: tuple[float, float, float], zoom: float
) -> tuple[np.ndarray, float, float, float] | None:
    """The telephoto pass's input: the ``width`` x ``height`` window at ``zoom`` times the
    scale of ``geometry`` (``letterbox``'s scale and offsets for this frame) that keeps the
    horizon's centre on the input point ``letterbox`` puts it on. Returns the image,
    ``scale`` and offsets as ``letterbox`` does, or None where that would upsample the
    frame or reach outside it."""
    h0, w0 = frame.shape[:2]
    base, off_x, off_y = geometry
    scale = base * zoom
    if scale > 1.0 + 1e-9:
        return None
    hx, hy = w0 / 2.0 * base + off_x, h0 / 2.0 * base + off_y  # the horizon's centre, input px
    x0, y0 = int(round(w0 / 2.0 - hx / scale)), int(round(h0 / 2.0 - hy / scale))
    cw, ch = int(round(width / scale)), int(round(height / scale))
    if x0 < 0 or y0 < 0 or x0 + cw > w0 or y0 + ch > h0:
        return None
    window = frame[y0 : y0 + ch, x0 : x0 + cw]
    if (cw, ch) != (width, height):
        window = cv2.resize(window, (width, height), interpolation=cv2.INTER_AREA)
        scale = width / cw  # the rounded window's own (equal to height / ch within a pixel)
    return np.ascontiguousarray(window), scale, -x0 * scale, -y0 * scale


def to_input_boxes(
    boxes: np.ndarray, scale: float, off_x: float, off_y: float, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """Frame boxes ``(N, 4)`` xyxy -> input px (clipped to the input), and which of them
    are still there (at least a pixel high and wide)."""
    out = np.asarray(boxes, np.float32).reshape(-1, 4) * scale
    out += np.array([off_x, off_y, off_x, off_y], np.float32)
    out = np.clip(out, 0, [width, height, width, height]).astype(np.float32)
    keep = (out[:, 2] - out[:, 0] >= 1) & (out[:, 3] - out[:, 1] >= 1)
    return out, keep


def to_tensor(images: Sequence[np.ndarray]) -> torch.Tensor:
    """Letterboxed BGR uint8 images -> ``(B, 3, H, W)`` float RGB in [0, 1]."""
    arr = np.stack(images)[..., ::-1]  # (B, H, W, 3) RGB
    return torch.from_numpy(np.ascontiguousarray(arr)).permute(0, 3, 1, 2).float().div_(255.0)


def postprocess(
    decoded: torch.Tensor,
    classes: Sequence[str],
    conf_threshold: float,
    iou_threshold: float,
    max_boxes: int = 100,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per image ``(boxes xyxy (N, 4), class ids (N,), scores (N,))`` in input px after NMS."""
    results = []
    for pred in decoded.numpy():
        scores_all = pred[:, 4:5] * pred[:, 5:]  # (N, C)
        cls = scores_all.argmax(1)
        score = scores_all[np.arange(len(pred)), cls]
        keep = score >= conf_threshold
        pred, cls, score = pred[keep], cls[keep], score[keep]
        if not len(pred):
            results.append((np.zeros((0, 4), np.float32), np.zeros(0, np.int64), np.zeros(0)))
            continue
        xywh = np.concatenate([pred[:, :2] - pred[:, 2:4] / 2, pred[:, 2:4]], 1)
        idx = cv2.dnn.NMSBoxesBatched(
            xywh.tolist(), score.tolist(), cls.tolist(), conf_threshold, iou_threshold
        )
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)[:max_boxes]
        boxes = np.concatenate([xywh[idx, :2], xywh[idx, :2] + xywh[idx, 2:]], 1)
        results.append((boxes.astype(np.float32), cls[idx], score[idx].astype(np.float32)))
    return results


def load_meta(path: str | Path = SHIPPED_WEIGHTS) -> dict[str, Any]:
    """The ``.json`` beside YOLO weights ``path``: config, provenance, evaluation."""
    path = Path(path)
    meta_path = path.with_suffix(".json")
    for p in (path, meta_path):
        if not p.is_file():
            raise FileNotFoundError(
                f"YOLO weights file {p} not found; train them with "
                "`python -m envcomplex.sim.detectors.train_yolo --out DIR`"
            )
    meta = json.loads(meta_path.read_text())
    if "config" not in meta:
        raise ValueError(f"{meta_path} has no 'config' field")
    return meta


def load_model(path: str | Path = SHIPPED_WEIGHTS, meta: dict[str, Any] | None = None) -> YoloNet:
    """A ``YoloNet`` with the weights in ``path`` (and its config from the ``.json`` beside it,
    or from ``meta``, that file already read)."""
    from safetensors.torch import load_file

    meta = load_meta(path) if meta is None else meta
    model = YoloNet(YoloConfig.from_dict(meta["config"]))
    model.load_state_dict(load_file(str(path)))
    return model.eval()


class YoloDetector:
    """The compact YOLO on dashcam frames (BGR uint8, any size; letterboxed to the input).

    Args:
        weights: a ``.safetensors`` file with its ``.json`` beside it; the shipped ones if None.
        conf_threshold: minimum objectness x class probability.
        iou_threshold: NMS overlap.
        threads: torch intra-op threads (None: leave torch's setting).
        precision: ``"float32"``, ``"bfloat16"`` or ``"auto"``: bfloat16 where the CPU
            computes it natively (AVX512-BF16 or AMX: about 2x faster, the same mAP@0.5
            within 0.003 on the validation frames), float32 elsewhere. Detections differ
            slightly between the two, so results are reproducible per precision.
        max_boxes: most detections per frame.
        zoom: magnification of the telephoto pass for frames with the pixels for it (see
            the module doc; 2: at 640x360 and larger); None: one pass on every frame.
        zoom_max_height: the telephoto pass's detections at least this high (input px) are
            left to the first pass, which sees them whole and was better on them.

    ``frame_size`` is the smallest frame size it was trained on (``frame_sizes`` in the
    weights' ``.json``; 640x360 if not listed): what ``ComplexityObservation`` draws for it.

    Example:
        >>> det = YoloDetector()
        >>> out = det.detect([np.zeros((360, 640, 3), np.uint8)])
        >>> len(out), out[0].boxes.shape[1]
        (1, 4)
    """

    needs_pixels = True

    def __init__(
        self,
        weights: str | Path | None = None,
        conf_threshold: float = 0.25,
        iou_threshold: float = 0.45,
        threads: int | None = None,
        precision: str = "auto",
        max_boxes: int = 100,
        zoom: float | None = 2.0,
        zoom_max_height: float = 40.0,
    ) -> None:
        if zoom is not None and not zoom > 1.0:
            raise ValueError(f"zoom must be > 1 or None (one pass), got {zoom!r}")
        if max_boxes < 1:
            raise ValueError(f"max_boxes must be >= 1, got {max_boxes!r}")
        if not 0.0 <= conf_threshold <= 1.0:
            raise ValueError(f"conf_threshold must be in [0, 1], got {conf_threshold!r}")
        if not 0.0 < iou_threshold <= 1.0:
            raise ValueError(f"iou_threshold must be in (0, 1], got {iou_threshold!r}")
        if threads is not None:
            torch.set_num_threads(int(threads))
        weights = SHIPPED_WEIGHTS if weights is None else weights
        self.dtype = resolve_precision(precision)
        meta = load_meta(weights)
        self.model = for_inference(load_model(weights, meta), self.dtype)
        self.config = self.model.config
        # the frame to draw for it: the smallest it was trained on (it sees them alike)
        sizes = meta.get("frame_sizes", [[640, 360]])
        self.frame_size: tuple[int, int] = tuple(min(sizes, key=lambda s: s[0] * s[1]))
        self.conf_threshold = conf_threshold
        self.iou_threshold = iou_threshold
        self.max_boxes = int(max_boxes)
        self.zoom = zoom
        self.zoom_max_height = float(zoom_max_height)

    def detect(self, frames: Sequence[np.ndarray]) -> list[Detection]:
        """One ``Detection`` per frame, boxes in the frame's own pixels."""
        if not len(frames):
            return []
        cfg, boxed, passes = self.config, [], []  # passes: per frame, (image slot, geometry)
        for i, frame in enumerate(frames):
            if not (isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3):
                shape = getattr(frame, "shape", type(frame).__name__)
                raise ValueError(f"frame {i} must be an (H, W, 3) BGR image, got {shape}")
            img, *geometry = letterbox(frame, cfg.input_width, cfg.input_height, cfg.crop_top)
            boxed.append(img)
            passes.append([(len(boxed) - 1, geometry)])
            if self.zoom is not None:
                window = zoom_window(frame, cfg.input_width, cfg.input_height, geometry, self.zoom)
                if window is not None:
                    boxed.append(window[0])
                    passes[-1].append((len(boxed) - 1, window[1:]))
        with torch.inference_mode():
            decoded = decode(run_network(self.model, to_tensor(boxed)), cfg)
        found = postprocess(
            decoded, cfg.classes, self.conf_threshold, self.iou_threshold, self.max_boxes
        )
        out = []
        for frame, ((slot, geometry), *zoom) in zip(frames, passes):
            dets = _to_frame(found[slot], geometry, frame)
            for slot, geometry in zoom:
                boxes, cls, score = found[slot]
                keep = (
                    (boxes[:, 0] > 2.0)
                    & (boxes[:, 1] > 2.0)
                    & (boxes[:, 2] < cfg.input_width - 2.0)
                    & (boxes[:, 3] < cfg.input_height - 2.0)
                    & (boxes[:, 3] - boxes[:, 1] < self.zoom_max_height)
                )  # objects cut by the window's edge, and large ones, are the first pass's
                extra = _to_frame((boxes[keep], cls[keep], score[keep]), geometry, frame)
                dets = self._merge(dets, extra)
            boxes, cls, score = dets
            out.append(Detection(boxes, [cfg.classes[c] for c in cls], score))
        return out

    def _merge(self, a: tuple, b: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Class-aware NMS over the union of two passes' ``(boxes, class ids, scores)``."""
        boxes, cls, score = (np.concatenate([x, y]) for x, y in zip(a, b))
        if not len(boxes):
            return boxes, cls, score
        xywh = np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], 1)
        idx = cv2.dnn.NMSBoxesBatched(
            xywh.tolist(), score.tolist(), cls.tolist(), 0.0, self.iou_threshold
        )
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)[: self.max_boxes]
        return boxes[idx], cls[idx], score[idx]


def _to_frame(
    found: tuple[np.ndarray, np.ndarray, np.ndarray],
    geometry: tuple[float, float, float],
    frame: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One pass's ``(boxes, class ids, scores)`` from input px to ``frame``'s px (clipped)."""
    boxes, cls, score = found
    scale, px, py = geometry
    h, w = frame.shape[:2]
    boxes = (boxes - np.array([px, py, px, py], np.float32)) / scale
    return np.clip(boxes, 0, [w, h, w, h]).astype(np.float32).reshape(-1, 4), cls, score


__all__ = [
    "SHIPPED_WEIGHTS",
    "YoloConfig",
    "YoloDetector",
    "YoloNet",
    "PRECISIONS",
    "decode",
    "for_inference",
    "letterbox",
    "load_meta",
    "load_model",
    "native_bfloat16",
    "postprocess",
    "resolve_precision",
    "run_network",
    "to_input_boxes",
    "to_tensor",
    "zoom_window",
]
