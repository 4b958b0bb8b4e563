"""Class-weighted heat maps of detected objects (the paper's Algorithm 1, Table I).

Each bounding box contributes, on the output cells it covers, the value

    z = sqrt(z_h**2 + z_v**2),  z_h = exp(sqrt(n) * cos(x_h)),  z_v = exp(sqrt(n) * cos(y_v))

where ``x_h`` runs linearly from -pi/2 at the box's first covered column to +pi/2 at its last
(likewise ``y_v`` over rows) and ``n`` is the class weight of Table I (4 for vulnerable road
users, 2 for vehicles and traffic control, 1 otherwise). The map is the sum over boxes.

Discretisation (exact, so that any two implementations agree): a box ``[x1, y1, x2, y2]`` in
pixels of an image of size ``(W, H)`` is scaled to the output grid (``x * out_w / W``,
``y * out_h / H``); it covers columns ``floor(x1')`` .. ``ceil(x2') - 1`` and rows
``floor(y1')`` .. ``ceil(y2') - 1``, clipped to the grid. ``b0, b1`` are its first and last
covered column *after clipping*, so a box cut by the image border peaks at the centre of its
visible part. A box that covers no cell is skipped.

``heat_map`` is the fast implementation: the 1D profiles of all boxes are computed in one
vectorised pass and each box then touches only its own cells. ``heat_map_reference`` is the
same formula written literally per pixel, kept for tests and ``benchmarks.heatmap_speed``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import cv2
import numpy as np

from envcomplex.detection.classes import TABLE_I_WEIGHTS, table_i_group

DEFAULT_OUT_SIZE: tuple[int, int] = (128, 72)  # (out_w, out_h): the model's input


def class_weight(category: str) -> int:
    """The weight ``n`` of Table I for a detected class, case-insensitive.

    4 for vulnerable road users (pedestrian, person, rider, cyclist, bicycle), 2 for
    vehicles and traffic control (car, truck, bus, train, motorcycle, vehicle, trailer,
    traffic light, traffic sign, stop sign), 1 for anything else. Darknet's, COCO's and
    BDD100K's spellings alike (``motorbike``, ``motor``, ``bike``, ``traffic_light``):
    :mod:`envcomplex.detection.classes` maps them.

    Example:
        >>> class_weight("Pedestrian"), class_weight("motorbike"), class_weight("dog")
        (4, 2, 1)
    """
    return TABLE_I_WEIGHTS[table_i_group(category)]


def _check_size(value: Sequence[int], name: str) -> tuple[int, int]:
    try:
        w, h = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (width, height), got {value!r}") from None
    for v in (w, h):
        if isinstance(v, (bool, str)) or not isinstance(v, (int, float, np.number)):
            raise ValueError(f"{name} must be two positive integers (width, height), got {value!r}")
        if not float(v).is_integer() or v <= 0:
            raise ValueError(f"{name} must be two positive integers (width, height), got {value!r}")
    return int(w), int(h)


def _validate(
    boxes: np.ndarray | Sequence[Sequence[float]],
    categories: Sequence[str],
    where: str = "",
) -> tuple[np.ndarray, np.ndarray]:
    """Check one frame's boxes and categories; return boxes (N, 4) float64 and weights (N,)."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.size == 0:
        arr = arr.reshape(0, 4)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{where}boxes must have shape (N, 4) [x1, y1, x2, y2], got {arr.shape}")
    if isinstance(categories, str):
        raise ValueError(f"{where}categories must be a sequence of str, one per box, not a str")
    if len(categories) != len(arr):
        raise ValueError(
            f"{where}boxes and categories differ in length: {len(arr)} boxes, "
            f"{len(categories)} categories"
        )
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{where}box {i} is not finite: {arr[i].tolist()}")
    bad = (arr[:, 2] < arr[:, 0]) | (arr[:, 3] < arr[:, 1])
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{where}box {i} has x2 < x1 or y2 < y1: {arr[i].tolist()}")
    weights = np.empty(len(arr), dtype=np.int64)
    for i, category in enumerate(categories):
        try:
            weights[i] = class_weight(category)
        except TypeError as e:
            raise ValueError(f"{where}box {i}: {e}") from None
    return arr, weights


def _covered_cells(
    boxes: np.ndarray, image_size: tuple[int, int], out_size: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """First covered ``[col, row]`` and the number of covered ``[cols, rows]`` of each box.

    Both are ``(N, 2)`` int64 after clipping to the grid; a count <= 0 means no cell.
    """
    (W, H), (ow, oh) = image_size, out_size
    scaled = boxes * np.array([ow, oh, ow, oh], dtype=np.float64)
    scaled /= np.array([W, H, W, H], dtype=np.float64)  # x * out_w / W, exactly as specified
    first = np.maximum(np.floor(scaled[:, :2]), 0.0)
    last = np.minimum(np.ceil(scaled[:, 2:]) - 1.0, np.array([ow - 1.0, oh - 1.0]))
    return first.astype(np.int64), (last - first + 1.0).astype(np.int64)


@functools.lru_cache(maxsize=8192)
def _squared_profile(length: int, n: int) -> np.ndarray:
    """``exp(sqrt(n) cos(x))**2`` over a span of ``length`` cells, float32, read-only.

    ``x`` runs from -pi/2 at the first cell to +pi/2 at the last; a one-cell span sits at
    ``x = 0``. The profile depends only on the span length and the class weight, so it is
    memoised: at the model's 128x72 there are at most (128 + 72) x 3 distinct profiles.
    """
    if length == 1:
        x = np.zeros(1)
    else:
        x = np.arange(length) * (math.pi / (length - 1)) - math.pi / 2
    profile = np.exp(2.0 * math.sqrt(n) * np.cos(x)).astype(np.float32)
    profile.flags.writeable = False
    return profile


# A box's block of squared sums, z_v[r]**2 + z_h[c]**2, is the matrix product of a row factor
# [z_v**2, 1] (h, 2) and a column factor [1; z_h**2] (2, w): BLAS writes it about three times
# faster than numpy's broadcast add, and exactly (each cell is one rounded addition).
@functools.lru_cache(maxsize=8192)
def _row_factor(length: int, n: int) -> np.ndarray:
    factor = np.stack([_squared_profile(length, n), np.ones(length, np.float32)], axis=1)
    factor.flags.writeable = False
    return factor


@functools.lru_cache(maxsize=8192)
def _col_factor(length: int, n: int) -> np.ndarray:
    factor = np.stack([np.ones(length, np.float32), _squared_profile(length, n)], axis=0)
    factor.flags.writeable = False
    return factor


def _accumulate(
    out: np.ndarray,
    frame_of_box: np.ndarray,
    boxes: np.ndarray,
    weights: np.ndarray,
    image_size: tuple[int, int],
) -> np.ndarray:
    """Add every box's heat to ``out`` (F, out_h, out_w) in place."""
    first, count = _covered_cells(boxes, image_size, (out.shape[2], out.shape[1]))
    keep = (count > 0).all(axis=1)
    if not keep.any():
        return out
    last = first + count
    for f, c, r, c_end, r_end, w, h, n in zip(
        frame_of_box[keep].tolist(),
        first[keep, 0].tolist(),
        first[keep, 1].tolist(),
        last[keep, 0].tolist(),
        last[keep, 1].tolist(),
        count[keep, 0].tolist(),
        count[keep, 1].tolist(),
        weights[keep].tolist(),
    ):
        block = _row_factor(h, n) @ _col_factor(w, n)  # (h, w): z_v**2 + z_h**2
        cv2.sqrt(block, dst=block)  # z
        view = out[f, r:r_end, c:c_end]
        cv2.add(view, block, dst=view)  # in place; OpenCV is faster than numpy on a strided view
    return out


def heat_map(
    boxes: np.ndarray | Sequence[Sequence[float]],
    categories: Sequence[str],
    image_size: tuple[int, int],
    out_size: tuple[int, int] = DEFAULT_OUT_SIZE,
) -> np.ndarray:
    """Heat map of one frame's detections, float32 of shape ``(out_h, out_w)``.

    Args:
        boxes: ``(N, 4)`` boxes ``[x1, y1, x2, y2]`` in pixels of the source image.
        categories: the class name of each box (see :func:`class_weight`).
        image_size: ``(W, H)`` of the source image in pixels.
        out_size: ``(out_w, out_h)`` of the heat map; default ``(128, 72)``.

    Raises:
        ValueError: malformed boxes (wrong shape, NaN/inf, ``x2 < x1`` or ``y2 < y1``), a
            categories list of another length, or a bad size; the message names the box.

    Example:
        >>> heat = heat_map([[100, 200, 300, 400]], ["car"], image_size=(1280, 720))
        >>> heat.shape, heat.dtype
        ((72, 128), dtype('float32'))
    """
    image_size = _check_size(image_size, "image_size")
    out_size = _check_size(out_size, "out_size")
    arr, weights = _validate(boxes, categories)
    out = np.zeros((1, out_size[1], out_size[0]), dtype=np.float32)
    _accumulate(out, np.zeros(len(arr), dtype=np.int64), arr, weights, image_size)
    return out[0]


def heat_maps(
    boxes_per_frame: Sequence[np.ndarray | Sequence[Sequence[float]]],
    categories_per_frame: Sequence[Sequence[str]],
    image_size: tuple[int, int],
    out_size: tuple[int, int] = DEFAULT_OUT_SIZE,
) -> np.ndarray:
    """Heat maps of many frames at once, float32 of shape ``(F, out_h, out_w)``.

    Equal to stacking :func:`heat_map` per frame, but the per-box set-up of all frames is
    done in one vectorised pass. Errors name the frame and the box.
    """
    image_size = _check_size(image_size, "image_size")
    out_size = _check_size(out_size, "out_size")
    if len(boxes_per_frame) != len(categories_per_frame):
        raise ValueError(
            f"boxes_per_frame and categories_per_frame differ in length: "
            f"{len(boxes_per_frame)} vs {len(categories_per_frame)} frames"
        )
    all_boxes, all_weights, frames = [], [], []
    for f, (boxes, categories) in enumerate(zip(boxes_per_frame, categories_per_frame)):
        arr, weights = _validate(boxes, categories, where=f"frame {f}: ")
        all_boxes.append(arr)
        all_weights.append(weights)
        frames.append(np.full(len(arr), f, dtype=np.int64))
    out = np.zeros((len(boxes_per_frame), out_size[1], out_size[0]), dtype=np.float32)
    if all_boxes:
        _accumulate(
            out,
            np.concatenate(frames),
            np.concatenate(all_boxes),
            np.concatenate(all_weights),
            image_size,
        )
    return out


def heat_map_reference(
    boxes: np.ndarray | Sequence[Sequence[float]],
    categories: Sequence[str],
    image_size: tuple[int, int],
    out_size: tuple[int, int] = DEFAULT_OUT_SIZE,
) -> np.ndarray:
    """Algorithm 1 written literally, pixel by pixel, in float64. Slow; for tests only."""
    (W, H) = _check_size(image_size, "image_size")
    (ow, oh) = _check_size(out_size, "out_size")
    arr, _ = _validate(boxes, categories)
    out = [[0.0] * ow for _ in range(oh)]
    for (x1, y1, x2, y2), category in zip(arr.tolist(), categories):
        n = class_weight(category)
        b0 = max(math.floor(x1 * ow / W), 0)
        b1 = min(math.ceil(x2 * ow / W) - 1, ow - 1)
        t0 = max(math.floor(y1 * oh / H), 0)
        t1 = min(math.ceil(y2 * oh / H) - 1, oh - 1)
        if b1 < b0 or t1 < t0:
            continue
        for row in range(t0, t1 + 1):
            y_v = 0.0 if t1 == t0 else (row - t0) * math.pi / (t1 - t0) - math.pi / 2
            for col in range(b0, b1 + 1):
                x_h = 0.0 if b1 == b0 else (col - b0) * math.pi / (b1 - b0) - math.pi / 2
                z_h = math.exp(math.sqrt(n) * math.cos(x_h))
                z_v = math.exp(math.sqrt(n) * math.cos(y_v))
                out[row][col] += math.sqrt(z_h**2 + z_v**2)
    return np.asarray(out, dtype=np.float64).astype(np.float32)


def render_overlay(
    image_bgr: np.ndarray,
    heat: np.ndarray,
    alpha: float = 0.55,
    vmax: float | None = None,
    colormap: int = cv2.COLORMAP_INFERNO,
) -> np.ndarray:
    """Blend a heat map into a BGR image as a colour map, for people to look at.

    The heat map is resized to the image (nearest cell, so the grid stays visible), scaled
    to ``[0, vmax]`` (default: its maximum) and blended with weight ``alpha`` where it is
    non-zero; cells without heat show the image unchanged.

    Returns:
        A new uint8 BGR image of the input's shape.
    """
    image = np.asarray(image_bgr)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(
            f"image_bgr must be a uint8 (H, W, 3) image, got {image.dtype} {image.shape}"
        )
    heat = np.asarray(heat, dtype=np.float32)
    if heat.ndim != 2:
        raise ValueError(f"heat must be 2-D (out_h, out_w), got shape {heat.shape}")
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    h, w = image.shape[:2]
    big = cv2.resize(heat, (w, h), interpolation=cv2.INTER_NEAREST)
    top = float(big.max()) if vmax is None else float(vmax)
    if top <= 0:
        return image.copy()
    scaled = np.clip(big / top * 255.0, 0, 255).astype(np.uint8)
    colour = cv2.applyColorMap(scaled, colormap)
    blended = cv2.addWeighted(image, 1.0 - alpha, colour, alpha, 0.0)
    mask = big > 0
    result = image.copy()
    result[mask] = blended[mask]
    return result


__all__ = [
    "DEFAULT_OUT_SIZE",
    "class_weight",
    "heat_map",
    "heat_map_reference",
    "heat_maps",
    "render_overlay",
]
