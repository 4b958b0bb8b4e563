"""Online classification: ComplexityNet's eval forward in numpy, and the keyframe stream on it.

:class:`IncrementalEncoder` classifies a stream of keyframes, running the spatial CNN on
each new keyframe once and the transformers on the cached window; its result equals
:meth:`ComplexityNet.predict <envcomplex.model.ComplexityNet.predict>` on the full window::

    online = IncrementalEncoder(ComplexityNet.from_pretrained("sim"))
    probs = online.push(heatmap, dynamics_window)  # None until 12 keyframes have arrived

It runs on :class:`NumpyComplexityNet`, a numpy copy of a ComplexityNet's weights that
computes what the torch modules compute in eval mode, in float32, to about 1e-6: at batch 1
a numpy op costs about 1 us where a torch op costs 5-10, so the same arithmetic is 1.2x
faster in a loop and about 1.4x inside an env step (docs/classifier.md, "Online use").
The 5x5 convolution stays in torch (oneDNN is faster). The weights are copied when it is
built: a model trained further afterwards needs a new one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from scipy.special import erf
from torch import nn

from envcomplex.model import Block, CameraBranch, ComplexityNet, TemporalEncoder, as_tensor

_HALF = np.float32(0.5)
_SQRT_HALF = np.float32(2.0**-0.5)


def _array(t: torch.Tensor) -> np.ndarray:
    return t.detach().to(torch.float32).numpy().copy()


def _linear(module: nn.Linear) -> tuple[np.ndarray, np.ndarray | None]:
    """``(W^T, b)`` of a Linear, so that ``x @ W^T + b`` is its output."""
    bias = None if module.bias is None else _array(module.bias)
    return np.ascontiguousarray(_array(module.weight).T), bias


def _apply(x: np.ndarray, weights: tuple[np.ndarray, np.ndarray | None]) -> np.ndarray:
    w, b = weights
    return x @ w if b is None else x @ w + b


def _gelu(x: np.ndarray) -> np.ndarray:
    """The exact (erf) GELU, as ``nn.GELU()``."""
    return x * (_HALF + _HALF * erf(x * _SQRT_HALF))


def _layer_norm(x: np.ndarray, norm: tuple[np.ndarray, np.ndarray, np.float32]) -> np.ndarray:
    gain, bias, eps = norm
    d = x - x.mean(-1, keepdims=True)
    return d / np.sqrt((d * d).mean(-1, keepdims=True) + eps) * gain + bias


def _norm(module: nn.LayerNorm) -> tuple[np.ndarray, np.ndarray, np.float32]:
    return _array(module.weight), _array(module.bias), np.float32(module.eps)


class _Block:
    """One transformer layer (:class:`~envcomplex.model.Block`), pre- or post-norm."""

    def __init__(self, block: Block) -> None:
        self.norm_first = block.norm_first
        self.n_heads, self.head_dim = block.attn.n_heads, block.attn.head_dim
        self.scale = np.float32(self.head_dim**-0.5)
        self.qkv, self.out = _linear(block.attn.qkv), _linear(block.attn.out)
        self.norm1, self.norm2 = _norm(block.norm1), _norm(block.norm2)
        net = block.mlp.net  # Linear, GELU, Linear, GELU, Linear, Dropout
        self.mlp = [_linear(net[0]), _linear(net[2]), _linear(net[4])]
        self.skip = None if isinstance(block.skip, nn.Identity) else _linear(block.skip)

    def attention(self, x: np.ndarray) -> np.ndarray:
        *batch, t, c = x.shape  # (..., T, C)
        qkv = _apply(x, self.qkv).reshape(*batch, t, 3, self.n_heads, self.head_dim)
        q, k, v = np.moveaxis(qkv, -3, 0).swapaxes(-2, -3)  # each (..., heads, T, head_dim)
        scores = (q @ k.swapaxes(-1, -2)) * self.scale  # (..., heads, T, T)
        weights = np.exp(scores - scores.max(-1, keepdims=True))
        weights /= weights.sum(-1, keepdims=True)
        y = (weights @ v).swapaxes(-2, -3).reshape(*batch, t, c)
        return _apply(y, self.out)

    def feed_forward(self, x: np.ndarray) -> np.ndarray:
        first, second, third = self.mlp
        return _apply(_gelu(_apply(_gelu(_apply(x, first)), second)), third)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        skip = (lambda y: y) if self.skip is None else (lambda y: _apply(y, self.skip))
        if self.norm_first:
            x = x + self.attention(_layer_norm(x, self.norm1))
            return skip(x) + self.feed_forward(_layer_norm(x, self.norm2))
        x = _layer_norm(x + self.attention(x), self.norm1)
        return _layer_norm(skip(x) + self.feed_forward(x), self.norm2)


class _Temporal:
    """Positions, the layers and the token mean (:class:`~envcomplex.model.TemporalEncoder`)."""

    def __init__(self, encoder: TemporalEncoder) -> None:
        self.position = _array(encoder.position)[0]  # (T, C)
        self.blocks = [_Block(b) for b in encoder.blocks]
        self.norm = None if isinstance(encoder.norm, nn.Identity) else _norm(encoder.norm)

    def __call__(self, tokens: np.ndarray) -> np.ndarray:
        x = tokens + self.position
        for block in self.blocks:
            x = block(x)
        x = x.mean(-2)
        return x if self.norm is None else _layer_norm(x, self.norm)


class _Conv1d:
    """A :class:`torch.nn.Conv1d` on time-first inputs ``(..., T, C_in)``."""

    def __init__(self, conv: nn.Conv1d) -> None:
        (self.kernel,), (self.stride,), (self.pad,) = conv.kernel_size, conv.stride, conv.padding
        weight = _array(conv.weight)  # (C_out, C_in, k)
        self.weight = np.ascontiguousarray(weight.reshape(len(weight), -1).T)  # (C_in * k, C_out)
        self.bias = _array(conv.bias)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        padded = np.pad(x, [(0, 0)] * (x.ndim - 2) + [(self.pad, self.pad), (0, 0)])
        windows = np.lib.stride_tricks.sliding_window_view(padded, self.kernel, axis=-2)
        windows = windows[..., :: self.stride, :, :]  # (..., T', C_in, k)
        return windows.reshape(*windows.shape[:-2], -1) @ self.weight + self.bias


class _FrameEncoder:
    """The spatial CNN of each keyframe (``CameraBranch.frame_tokens``)."""

    def __init__(self, camera: CameraBranch) -> None:
        config = camera.config
        self.pool, self.output_pool = config.input_pool, config.output_pool
        self.mean = np.float32(camera.normalize.mean.item())
        self.std = np.float32(camera.normalize.std.item())
        self.stem = None if camera.stem is None else _linear(camera.stem)
        inception = camera.inception
        with torch.no_grad():
            self.conv_weight = (inception.conv.weight * inception.mask).detach().clone()
            self.conv_bias = inception.conv.bias.detach().clone()
        self.merge = _array(inception.merge.weight).reshape(-1)  # (4c,)
        self.merge_bias = np.float32(inception.merge.bias.item())
        self.embed = _linear(camera.embed)

    @staticmethod
    def _cells(x: np.ndarray, p: int) -> np.ndarray:
        """``(N, H, W)`` -> its ``p x p`` cells ``(N, H/p, W/p, p * p)``."""
        n, h, w = x.shape
        return x.reshape(n, h // p, p, w // p, p).swapaxes(2, 3).reshape(n, h // p, w // p, -1)

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """Raw heat maps ``(N, H, W)`` -> one token per frame ``(N, d_model)``."""
        cells = self._cells(np.asarray(frames, np.float32), self.pool)
        x = (cells.mean(-1) - self.mean) / self.std  # pooled, then standardised
        inputs = [x[:, None]]
        if self.stem is not None:  # the patch stem, on the standardised pixels of each cell
            patches = np.maximum(_apply((cells - self.mean) / self.std, self.stem), 0)
            inputs.append(np.moveaxis(patches, -1, 1))  # (N, stem_channels, H/p, W/p)
        stacked = torch.from_numpy(np.ascontiguousarray(np.concatenate(inputs, 1)))
        with torch.inference_mode():
            y = torch.nn.functional.conv2d(stacked, self.conv_weight, self.conv_bias, padding=2)
        y = np.maximum(y.numpy(), 0)  # (N, 4c, H/p, W/p)
        x = x + np.tensordot(self.merge, y, axes=(0, 1)) + self.merge_bias  # the residual
        if self.output_pool > 1:
            x = self._cells(x, self.output_pool).mean(-1)
        return _apply(x.reshape(len(x), -1), self.embed)


class NumpyComplexityNet:
    """What ``model`` computes in eval mode: per-keyframe tokens, the branches, the head.

    Example:
        >>> from envcomplex.model import ComplexityConfig, ComplexityNet
        >>> net = ComplexityNet(ComplexityConfig(heatmap_size=(36, 64))).eval()
        >>> fast = NumpyComplexityNet(net)
        >>> tokens = fast.frame_tokens(np.zeros((12, 36, 64), np.float32))
        >>> tokens.shape, fast.classify(tokens, np.zeros((40, 4), np.float32)).shape
        ((12, 64), (5,))
    """

    def __init__(self, model: ComplexityNet) -> None:
        self.config = model.config
        camera, dynamics = model.camera, model.dynamics
        self.camera = None
        self._frames = None
        if camera is not None:
            motion = None if camera.motion is None else _linear(camera.motion)
            self.camera = (motion, _Temporal(camera.temporal))
            self._frames = _FrameEncoder(camera)
        self.dynamics = None
        if dynamics is not None:
            convs = [_Conv1d(m) for m in dynamics.conv if isinstance(m, nn.Conv1d)]
            self.dynamics = (
                _array(dynamics.normalize.mean),
                _array(dynamics.normalize.std),
                convs,  # Conv1d, GELU, Conv1d, GELU, Conv1d
                _Temporal(dynamics.temporal),
            )
        head = model.head  # Linear, GELU, Dropout, Linear
        self.head = (_linear(head[0]), _linear(head[3]))

    def frame_tokens(self, frames: np.ndarray) -> np.ndarray:
        """Raw heat maps ``(N, H, W)`` -> their tokens ``(N, d_model)`` (the spatial CNN)."""
        if self._frames is None:
            raise ValueError("this ComplexityNet has no camera branch")
        return self._frames(frames)

    def encode_camera(self, tokens: np.ndarray) -> np.ndarray:
        """Frame tokens ``(..., 12, C)`` -> the camera branch's output ``(..., branch_dim)``."""
        motion, temporal = self.camera
        if motion is not None:
            deltas = np.diff(tokens, axis=-2, prepend=tokens[..., :1, :])
            tokens = tokens + _apply(deltas, motion)
        return temporal(tokens)

    def encode_dynamics(self, dynamics: np.ndarray) -> np.ndarray:
        """Raw dynamics ``(..., T, 4)`` -> the dynamics branch's output ``(..., branch_dim)``."""
        mean, std, convs, temporal = self.dynamics
        x = (dynamics - mean) / std
        for j, conv in enumerate(convs):
            x = conv(x) if j == len(convs) - 1 else _gelu(conv(x))
        return temporal(x)

    def features(self, tokens: np.ndarray | None, dynamics: np.ndarray) -> np.ndarray:
        """The head's hidden layer ``(..., branch_dim)``, what the last linear layer turns
        into logits, of the frame tokens ``(..., 12, C)`` (None without a camera branch) and
        the raw dynamics window ``(..., T, 4)``: the space :mod:`envcomplex.reach` measures
        distances in."""
        dynamics = np.asarray(dynamics, np.float32)
        parts = []
        if self.camera is not None:
            parts.append(self.encode_camera(np.asarray(tokens, np.float32)))
        if self.dynamics is not None:
            parts.append(self.encode_dynamics(dynamics))
        first, _ = self.head
        return _gelu(_apply(np.concatenate(parts, -1), first))

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """Class probabilities ``(..., 5)`` of :meth:`features`."""
        _, second = self.head
        logits = _apply(features, second)
        e = np.exp(logits - logits.max(-1, keepdims=True))
        return e / e.sum(-1, keepdims=True)

    def classify(self, tokens: np.ndarray | None, dynamics: np.ndarray) -> np.ndarray:
        """Class probabilities ``(..., 5)`` of the cached frame tokens ``(..., 12, C)`` (None
        without a camera branch) and the raw dynamics window ``(..., T, 4)``."""
        return self.probabilities(self.features(tokens, dynamics))


# ---------------------------------------------------------------------------------------
# Online use


class IncrementalEncoder:
    """Classify a stream of keyframes, encoding each new keyframe once.

    Each :meth:`push` runs the spatial CNN on the new keyframe only, appends its token to a
    cache of the last ``n_keyframes`` tokens, and reruns the (cheap) transformers; the
    result equals :meth:`ComplexityNet.predict` on the full window, to float32 rounding:
    it runs as :class:`NumpyComplexityNet`, a numpy copy of the
    weights made here, faster than torch at batch 1 (1.2x in a loop, about 1.4x inside an
    env step, where the caches are cold; a model trained further afterwards needs a new
    encoder).

    Args:
        model: a ComplexityNet (put in eval mode).
        pad_with_first: before the window is full, fill it with copies of the first
            keyframe (as if the scene had been still) instead of returning None.

    Example:
        >>> from envcomplex.model import ComplexityConfig, ComplexityNet
        >>> net = ComplexityNet(ComplexityConfig(heatmap_size=(36, 64)))
        >>> enc = IncrementalEncoder(net, pad_with_first=True)
        >>> enc.push(np.zeros((36, 64), np.float32), np.zeros((40, 4), np.float32)).shape
        (5,)
    """

    def __init__(self, model: ComplexityNet, pad_with_first: bool = False) -> None:
        self.model = model.eval()
        self.pad_with_first = pad_with_first
        self.network = NumpyComplexityNet(self.model)
        self.reset()

    def reset(self) -> None:
        """Forget the cached keyframes (a new episode or video)."""
        self._tokens: np.ndarray | None = None  # (B, n_keyframes, d_model)
        self.n_seen = 0

    @property
    def ready(self) -> bool:
        """True once a full window of keyframes has been pushed (or padding is on)."""
        return self.n_seen >= self.model.config.n_keyframes or (
            self.pad_with_first and self.n_seen > 0
        )

    def _heat(self, heatmaps: Any, name: str, ndim: int) -> np.ndarray:
        heat = as_tensor(heatmaps, name).detach().numpy()  # float32
        size = self.model.config.heatmap_size
        if heat.ndim not in (ndim, 3) or tuple(heat.shape[-2:]) != size:
            want = f"{size} or (B, *that)" if ndim == 2 else f"(K, *{size})"
            raise ValueError(f"{name} must be {want}, got {tuple(heat.shape)}")
        return heat

    def add(self, heatmap: Any) -> None:
        """Encode one new keyframe ``(H, W)`` (or ``(B, H, W)``) into the cache: the spatial
        CNN runs on it alone, and the oldest of the ``n_keyframes`` tokens is dropped."""
        heat = self._heat(heatmap, "heatmap", 2)
        if heat.ndim == 2:
            heat = heat[None]
        if self.model.camera is not None:
            token = self.network.frame_tokens(heat)[:, None]  # (B, 1, C)
            if self._tokens is None or len(self._tokens) != len(token):
                self._tokens = np.repeat(token, self.model.config.n_keyframes, axis=1)
                self.n_seen = 0
            else:
                self._tokens = np.concatenate([self._tokens[:, 1:], token], axis=1)
        self.n_seen += 1

    def classify(self, dynamics: Any) -> np.ndarray:
        """Probabilities ``(5,)`` (or ``(B, 5)``) of the cached keyframes with the dynamics
        window ``(T, 4)`` (or ``(B, T, 4)``); the transformers run, no CNN on keyframes."""
        config = self.model.config
        if not self.ready:
            raise RuntimeError(
                f"{self.n_seen} of {config.n_keyframes} keyframes added and padding is off"
            )
        dyn = as_tensor(dynamics, "dynamics").numpy()
        single = dyn.ndim == 2
        if single:
            dyn = dyn[None]
        batch = len(self._tokens) if self._tokens is not None else len(dyn)
        want_dyn = (batch, config.dynamics_steps, config.dynamics_channels)
        if tuple(dyn.shape) != want_dyn:
            raise ValueError(
                f"dynamics must be {want_dyn[1:]} or (B, *that) with the "
                f"heatmap's B, got {tuple(dynamics.shape)}"
            )
        probs = self.network.classify(self._tokens, dyn)  # (B, n_classes)
        return probs[0] if single else probs

    def extend(self, heatmaps: Any) -> None:
        """Encode ``K`` consecutive keyframes ``(K, H, W)`` of one stream, oldest first: the
        same cache as ``K`` calls of :meth:`add`, with the CNN run once on a batch of ``K``."""
        heat = self._heat(heatmaps, "heatmaps", 3)
        if len(heat) == 0:
            return
        n_keyframes = self.model.config.n_keyframes
        if self.model.camera is not None:
            tokens = self.network.frame_tokens(heat)[None]  # (1, K, C)
            if self._tokens is None or len(self._tokens) != 1:
                self._tokens = np.repeat(tokens[:, :1], n_keyframes, axis=1)
                self.n_seen = 0
            self._tokens = np.concatenate([self._tokens, tokens], axis=1)[:, -n_keyframes:]
        self.n_seen += len(heat)

    def push(self, heatmap: Any, dynamics: Any) -> np.ndarray | None:
        """:meth:`add` a keyframe, then :meth:`classify` with the latest dynamics window;
        None while the window is not yet full (and padding is off)."""
        self.add(heatmap)
        return self.classify(dynamics) if self.ready else None


__all__ = ["IncrementalEncoder", "NumpyComplexityNet"]
