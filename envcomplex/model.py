"""ComplexityNet: the attention-based complexity classifier of the paper (Section III), in one file.

Read top to bottom: :class:`ComplexityConfig` (every size, the paper's by default),
:class:`Standardize` (input statistics saved with the weights), :class:`Attention`,
:class:`MLP`, :class:`Block` and :class:`TemporalEncoder` (the transformer),
:class:`InceptionResidual` (the parallel 3x1 / 1x3 / 3x3 / 5x5 convolutions as one masked
5x5 with a residual path), :class:`CameraBranch` (heat maps of 12 keyframes -> 200-d),
:class:`DynamicsBranch` (``[a_x, v, a_y, yaw_rate]`` -> 200-d) and :class:`ComplexityNet`
(fusion to 5 logits; ``save_pretrained`` / ``from_pretrained``; ``predict``).

Use::

    net = ComplexityNet.from_pretrained("sim")  # or a .safetensors path (config JSON beside it)
    probs = net.predict(heatmaps, dynamics)  # (12, 72, 128), (40, 4) -> (5,)

Callers pass raw heat maps and dynamics: the normalisation is inside ``forward``. For a
stream of keyframes use :class:`envcomplex.inference.IncrementalEncoder`. Where the network
departs from the paper, and why: docs/classifier.md ("Deviations from the paper").
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from envcomplex.config import reject_unknown_keys

BRANCHES = ("both", "camera", "dynamics")
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


@dataclass(frozen=True)
class ComplexityConfig:
    """Sizes of ComplexityNet; defaults follow the paper where it gives them."""

    n_keyframes: int = 12  # keyframes per 4 s clip
    heatmap_size: tuple[int, int] = (72, 128)  # (H, W) of one input heat map
    dynamics_steps: int = 40  # T: 4 s at 10 Hz
    dynamics_channels: int = 4  # [a_x m/s², v m/s, a_y m/s², yaw_rate rad/s]
    n_classes: int = 5
    input_pool: int = 4  # average-pool factor before the parallel convolutions
    output_pool: int = 1  # and after them: 128x72 -> 32x18 in all
    branch_channels: int = 4  # output channels of each of the 3x1, 1x3, 3x3, 5x5 kernels
    head_dim: int = 64  # attention scaled by 1/sqrt(64) = 1/8
    n_heads: int = 1
    camera_layers: int = 6
    dynamics_layers: int = 2  # the paper gives 6 for the camera branch only
    mlp_hidden: int = 128  # hidden width of the 3-layer feed-forward MLP
    dynamics_conv_channels: int = 32
    branch_dim: int = 200  # output of each branch (the 6th layer's feed-forward)
    dropout: float = 0.1
    branches: str = "both"  # "both", "camera" or "dynamics" (ablations)
    keyframe_deltas: bool = False  # add each keyframe token's change from the one before
    norm_first: bool = False  # pre-norm layers (the paper's "add & norm" is post-norm)
    stem_channels: int = 0  # learned input_pool x input_pool patch features beside the pooling

    def __post_init__(self) -> None:
        ints = {f.name: getattr(self, f.name) for f in fields(self) if f.type == "int"}
        for name, value in ints.items():
            least = 0 if name == "stem_channels" else 1
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(
                    f"ComplexityConfig.{name} must be an int >= {least}, got {value!r}"
                )
        size = tuple(self.heatmap_size)
        if len(size) != 2 or any(not isinstance(v, int) or v < 1 for v in size):
            raise ValueError(f"ComplexityConfig.heatmap_size must be (H, W), got {size!r}")
        object.__setattr__(self, "heatmap_size", size)
        pool = self.input_pool * self.output_pool
        if size[0] % pool or size[1] % pool:
            raise ValueError(
                f"ComplexityConfig.heatmap_size {size} must be divisible by input_pool * "
                f"output_pool = {pool}"
            )
        if self.branches not in BRANCHES:
            raise ValueError(
                f"ComplexityConfig.branches must be one of {BRANCHES}, got {self.branches!r}"
            )
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"ComplexityConfig.dropout must be in [0, 1), got {self.dropout}")

    @property
    def d_model(self) -> int:
        return self.head_dim * self.n_heads

    @property
    def spatial_size(self) -> tuple[int, int]:
        """(H, W) of the spatial extractor's output: (18, 32) for 72 x 128 inputs."""
        pool = self.input_pool * self.output_pool
        return self.heatmap_size[0] // pool, self.heatmap_size[1] // pool

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["heatmap_size"] = list(self.heatmap_size)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ComplexityConfig:
        """Build a config from a mapping; unknown keys are rejected by name."""
        reject_unknown_keys(cls, data, "ComplexityConfig key", ValueError)
        data = dict(data)
        if "heatmap_size" in data:
            data["heatmap_size"] = tuple(data["heatmap_size"])
        return cls(**data)


# ---------------------------------------------------------------------------------------
# Building blocks


class Standardize(nn.Module):
    """``(x - mean) / std`` over the last (channel) axis, with saved statistics."""

    def __init__(self, n_channels: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(n_channels))
        self.register_buffer("std", torch.ones(n_channels))

    def set(self, mean: Any, std: Any, name: str) -> None:
        """Copy in statistics (a std of ~0 becomes 1, so constant inputs stay finite)."""
        mean = torch.as_tensor(np.asarray(mean, np.float32)).reshape(-1)
        std = torch.as_tensor(np.asarray(std, np.float32)).reshape(-1)
        for what, value in (("mean", mean), ("std", std)):
            if value.shape != self.mean.shape or not torch.isfinite(value).all():
                raise ValueError(
                    f"{name} {what} must be {self.mean.numel()} finite values, got {value.tolist()}"
                )
        self.mean.copy_(mean)
        self.std.copy_(torch.where(std > 1e-6, std, torch.ones_like(std)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


class Attention(nn.Module):
    """Multi-head self-attention, scores scaled by 1/sqrt(head_dim) (1/8 in the paper)."""

    def __init__(self, config: ComplexityConfig) -> None:
        super().__init__()
        self.n_heads, self.head_dim = config.n_heads, config.head_dim
        self.qkv = nn.Linear(config.d_model, 3 * config.d_model)
        self.out = nn.Linear(config.d_model, config.d_model)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, t, c = x.shape  # (B, T, C)
        q, k, v = self.qkv(x).view(b, t, 3, self.n_heads, self.head_dim).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(  # (B, heads, T, head_dim)
            q, k, v, scale=self.head_dim**-0.5
        )
        return self.out(y.transpose(1, 2).reshape(b, t, c))  # (B, T, C)


class MLP(nn.Module):
    """The 3-layer feed-forward module."""

    def __init__(self, d_in: int, hidden: int, d_out: int, dropout: float) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(d_in, hidden),
            nn.GELU(),
            nn.Linear(hidden, hidden),
            nn.GELU(),
            nn.Linear(hidden, d_out),
            nn.Dropout(dropout),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class Block(nn.Module):
    """A post-norm transformer layer: x = norm(x + attn(x)); x = norm(skip(x) + mlp(x));
    with ``norm_first``, pre-norm: x = x + attn(norm(x)); x = skip(x) + mlp(norm(x))."""

    def __init__(self, config: ComplexityConfig, d_out: int | None = None) -> None:
        super().__init__()
        d, d_out = config.d_model, d_out or config.d_model
        self.attn = Attention(config)
        self.norm1 = nn.LayerNorm(d)
        self.mlp = MLP(d, config.mlp_hidden, d_out, config.dropout)
        self.skip = nn.Identity() if d_out == d else nn.Linear(d, d_out, bias=False)
        self.norm_first = config.norm_first
        self.norm2 = nn.LayerNorm(d if self.norm_first else d_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.norm_first:
            x = x + self.attn(self.norm1(x))  # (B, T, C)
            return self.skip(x) + self.mlp(self.norm2(x))  # (B, T, C_out)
        x = self.norm1(x + self.attn(x))  # (B, T, C)
        return self.norm2(self.skip(x) + self.mlp(x))  # (B, T, C_out)


class TemporalEncoder(nn.Module):
    """Learned positions, ``n_layers`` blocks (the last one to ``branch_dim``), token mean."""

    def __init__(self, config: ComplexityConfig, n_tokens: int, n_layers: int) -> None:
        super().__init__()
        self.position = nn.Parameter(torch.zeros(1, n_tokens, config.d_model))
        self.blocks = nn.ModuleList(
            [Block(config) for _ in range(n_layers - 1)] + [Block(config, config.branch_dim)]
        )
        # pre-norm layers leave their sum unnormalised: one norm of the tokens' mean (as
        # ViT's average pooling does), so the tokens are summed as they are
        self.norm = nn.LayerNorm(config.branch_dim) if config.norm_first else nn.Identity()

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        x = tokens + self.position  # (B, T, C)
        for block in self.blocks:
            x = block(x)
        return self.norm(x.mean(dim=1))  # (B, branch_dim)


_KERNELS = ((3, 1), (1, 3), (3, 3), (5, 5))  # (kh, kw) of the four parallel convolutions


class InceptionResidual(nn.Module):
    """Parallel 3x1, 1x3, 3x3 and 5x5 convolutions, a 1x1 merge, and a residual path.

    The four kernels are groups of output channels of one 5x5 convolution with a fixed
    zero mask outside each kernel: the same function as four convolutions, one call.
    """

    def __init__(self, config: ComplexityConfig) -> None:
        super().__init__()
        c, c_in = config.branch_channels, 1 + config.stem_channels
        self.conv = nn.Conv2d(c_in, 4 * c, 5, padding=2)
        mask = torch.zeros(4 * c, c_in, 5, 5)
        for g, (kh, kw) in enumerate(_KERNELS):
            top, left = (5 - kh) // 2, (5 - kw) // 2
            mask[g * c : (g + 1) * c, :, top : top + kh, left : left + kw] = 1.0
        self.register_buffer("mask", mask, persistent=False)
        self.merge = nn.Conv2d(4 * c, 1, 1)

    def forward(self, x: torch.Tensor, patches: torch.Tensor | None = None) -> torch.Tensor:
        """``x`` (N, 1, H, W), and the stem's ``patches`` (N, stem_channels, H, W) or None."""
        inputs = x if patches is None else torch.cat([x, patches], dim=1)
        y = F.relu(F.conv2d(inputs, self.conv.weight * self.mask, self.conv.bias, padding=2))
        # the 1x1 merge as a weighted channel sum: same function, 2x faster than oneDNN's
        # 1x1 convolution to a single channel on CPU (forward + backward)
        merged = (y * self.merge.weight).sum(1, keepdim=True) + self.merge.bias  # (N, 1, H, W)
        return x + merged  # y is (N, 4c, H, W)


class CameraBranch(nn.Module):
    """Spatial features of each keyframe (CNN), then the temporal transformer over them."""

    def __init__(self, config: ComplexityConfig) -> None:
        super().__init__()
        self.config = config
        self.normalize = Standardize(1)  # one heat statistic for every keyframe position
        p, stem = config.input_pool, config.stem_channels
        # a p x p convolution of stride p, as a linear map of each patch's p*p pixels (the
        # same function; oneDNN's strided one-channel convolution made training 5x slower)
        self.stem = nn.Linear(p * p, stem) if stem else None
        self.inception = InceptionResidual(config)
        h, w = config.spatial_size
        self.embed = nn.Linear(h * w, config.d_model)
        d = config.d_model
        self.motion = nn.Linear(d, d) if config.keyframe_deltas else None
        self.temporal = TemporalEncoder(config, config.n_keyframes, config.camera_layers)

    def frame_tokens(self, frames: torch.Tensor) -> torch.Tensor:
        """Raw heat maps ``(N, H, W)`` -> one token per frame ``(N, d_model)``.

        Standardising after the first pooling equals standardising before it (both are
        affine) on 1/16 of the pixels. This is the part the incremental encoder caches.
        """
        x = F.avg_pool2d(frames.unsqueeze(1), self.config.input_pool)  # (N, 1, H/4, W/4)
        patches = None
        if self.stem is not None:  # what the pooling averages away inside each 4x4 patch
            n, h, w = frames.shape
            p = self.config.input_pool
            cells = self.normalize(frames).view(n, h // p, p, w // p, p).transpose(2, 3)
            patches = F.relu(self.stem(cells.reshape(n, h // p, w // p, p * p)))
            patches = patches.permute(0, 3, 1, 2)  # (N, stem_channels, H/4, W/4)
        x = self.inception(self.normalize(x.squeeze(1)).unsqueeze(1), patches)  # (N, 1, H/4, W/4)
        if self.config.output_pool > 1:
            x = F.avg_pool2d(x, self.config.output_pool)
        return self.embed(x.flatten(1))  # (N, d_model); 18 x 32 -> d_model at 72 x 128

    def encode_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        """The window's frame tokens ``(B, 12, C)`` -> the branch output ``(B, branch_dim)``.

        With ``keyframe_deltas`` each token first gets a learned map of its change since
        the keyframe before (zero for the first): the embedding is linear, so that is the
        embedding of the change in the heat map, and what grows from one keyframe to the
        next (traffic closing in) reaches the transformer as a quantity of its own.
        """
        if self.motion is not None:
            deltas = torch.diff(tokens, dim=1, prepend=tokens[:, :1])  # (B, 12, C)
            tokens = tokens + self.motion(deltas)
        return self.temporal(tokens)

    def forward(self, heatmaps: torch.Tensor) -> torch.Tensor:
        b, k, h, w = heatmaps.shape  # (B, 12, H, W)
        tokens = self.frame_tokens(heatmaps.reshape(b * k, h, w))  # (B*12, C)
        return self.encode_tokens(tokens.view(b, k, -1))  # (B, branch_dim)


class DynamicsBranch(nn.Module):
    """1D CNN over ``[a_x, v, a_y, yaw_rate]`` (40 steps -> 10 tokens), then a transformer."""

    def __init__(self, config: ComplexityConfig) -> None:
        super().__init__()
        c = config.dynamics_conv_channels
        self.normalize = Standardize(config.dynamics_channels)
        self.conv = nn.Sequential(
            nn.Conv1d(config.dynamics_channels, c, 5, padding=2),
            nn.GELU(),
            nn.Conv1d(c, c, 5, stride=2, padding=2),
            nn.GELU(),
            nn.Conv1d(c, config.d_model, 5, stride=2, padding=2),
        )
        with torch.no_grad():  # size the positions by a dry run, whatever T is
            probe = torch.zeros(1, config.dynamics_channels, config.dynamics_steps)
            n_tokens = self.conv(probe).shape[-1]
        self.temporal = TemporalEncoder(config, n_tokens, config.dynamics_layers)

    def forward(self, dynamics: torch.Tensor) -> torch.Tensor:
        x = self.conv(self.normalize(dynamics).transpose(1, 2))  # (B, C, T/4)
        return self.temporal(x.transpose(1, 2))  # (B, branch_dim)


# ---------------------------------------------------------------------------------------
# The network


def as_tensor(x: Any, name: str) -> torch.Tensor:
    """``x`` (a numpy array or a torch tensor) as float32; a TypeError naming ``name`` if not."""
    if isinstance(x, torch.Tensor):
        return x.float()
    if isinstance(x, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
    raise TypeError(f"{name} must be a numpy array or a torch tensor, got {type(x).__name__}")


def pretrained_path(path_or_name: str | os.PathLike[str]) -> Path:
    """The ``.safetensors`` file a name or path means: a path as given, a bare name
    (``complexity-sim``) in ``envcomplex/weights/``."""
    text = str(path_or_name)
    if text.endswith(".safetensors") or os.sep in text or "/" in text:
        return Path(text)
    return WEIGHTS_DIR / f"{text}.safetensors"


class ComplexityNet(nn.Module):
    """The attention-based classifier: heat maps and dynamics -> 5 complexity logits.

    Example:
        >>> net = ComplexityNet(ComplexityConfig(heatmap_size=(36, 64)))
        >>> logits, loss = net(torch.zeros(2, 12, 36, 64), torch.zeros(2, 40, 4),
        ...                    targets=torch.tensor([0, 4]))
        >>> tuple(logits.shape), tuple(loss.shape)
        ((2, 5), ())
    """

    def __init__(self, config: ComplexityConfig) -> None:
        super().__init__()
        if not isinstance(config, ComplexityConfig):
            raise TypeError(f"config must be a ComplexityConfig, got {type(config).__name__}")
        self.config = config
        self.camera = CameraBranch(config) if config.branches != "dynamics" else None
        self.dynamics = DynamicsBranch(config) if config.branches != "camera" else None
        n_branches = 2 if config.branches == "both" else 1
        self.head = nn.Sequential(
            nn.Linear(n_branches * config.branch_dim, config.branch_dim),
            nn.GELU(),
            nn.Dropout(config.dropout),
            nn.Linear(config.branch_dim, config.n_classes),
        )
        self.apply(self._init_weights)

    @staticmethod
    def _init_weights(module: nn.Module) -> None:
        if isinstance(module, nn.Linear):
            nn.init.normal_(module.weight, std=0.02)
            if module.bias is not None:
                nn.init.zeros_(module.bias)
        elif isinstance(module, TemporalEncoder):
            nn.init.normal_(module.position, std=0.02)

    # -- normalisation -------------------------------------------------------------------

    def set_normalization(
        self, heat_mean: float, heat_std: float, dyn_mean: Any, dyn_std: Any
    ) -> None:
        """Store the input statistics of the training split: one mean and std for all heat
        map pixels, one per dynamics column ``[a_x, v, a_y, yaw_rate]``."""
        if self.camera is not None:
            self.camera.normalize.set([heat_mean], [heat_std], "heat map")
        if self.dynamics is not None:
            self.dynamics.normalize.set(dyn_mean, dyn_std, "dynamics")

    # -- forward -------------------------------------------------------------------------

    def _check_inputs(self, heatmaps: torch.Tensor, dynamics: torch.Tensor) -> None:
        c = self.config
        want_heat = (c.n_keyframes, *c.heatmap_size)
        if heatmaps.ndim != 4 or tuple(heatmaps.shape[1:]) != want_heat:
            raise ValueError(
                f"heatmaps must be (B, {', '.join(map(str, want_heat))}), "
                f"got {tuple(heatmaps.shape)}"
            )
        want_dyn = (c.dynamics_steps, c.dynamics_channels)
        if dynamics.ndim != 3 or tuple(dynamics.shape[1:]) != want_dyn:
            raise ValueError(
                f"dynamics must be (B, {', '.join(map(str, want_dyn))}), "
                f"got {tuple(dynamics.shape)}"
            )
        if heatmaps.shape[0] != dynamics.shape[0]:
            raise ValueError(
                f"batch sizes differ: heatmaps {heatmaps.shape[0]}, dynamics {dynamics.shape[0]}"
            )

    def fuse(self, camera: torch.Tensor | None, dynamics: torch.Tensor | None) -> torch.Tensor:
        """Branch outputs ``(B, 200)`` (None for a branch not built) -> logits ``(B, 5)``."""
        parts = [p for p in (camera, dynamics) if p is not None]
        return self.head(torch.cat(parts, dim=1))  # (B, n_classes)

    def forward(
        self,
        heatmaps: torch.Tensor,
        dynamics: torch.Tensor,
        targets: torch.Tensor | None = None,
        *,
        class_weights: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Raw heat maps ``(B, 12, H, W)`` and dynamics ``(B, T, 4)`` -> ``(logits, loss)``.

        The inputs are normalised here with the stored statistics. ``loss`` is the
        (optionally class-weighted) cross entropy when ``targets (B,)`` are given.
        """
        self._check_inputs(heatmaps, dynamics)
        camera = self.camera(heatmaps) if self.camera else None
        dyn = self.dynamics(dynamics) if self.dynamics else None
        logits = self.fuse(camera, dyn)  # (B, n_classes)
        loss = None
        if targets is not None:
            loss = F.cross_entropy(logits, targets.long(), weight=class_weights)
        return logits, loss

    @torch.inference_mode()
    def predict(self, heatmaps: Any, dynamics: Any) -> np.ndarray:
        """Class probabilities ``(B, 5)`` (or ``(5,)`` for one unbatched sample), eval mode."""
        heat, dyn = as_tensor(heatmaps, "heatmaps"), as_tensor(dynamics, "dynamics")
        single = heat.ndim == 3
        if single:
            heat, dyn = heat.unsqueeze(0), dyn.unsqueeze(0)
        was_training = self.training
        self.eval()
        try:
            logits, _ = self(heat, dyn)
        finally:
            self.train(was_training)
        probs = logits.softmax(dim=-1).numpy()
        return probs[0] if single else probs

    # -- saving and loading --------------------------------------------------------------

    def save_pretrained(self, path: str | os.PathLike[str], extra: dict | None = None) -> Path:
        """Write weights (and normalisation) to ``path`` (.safetensors), config to ``.json``."""
        from safetensors.torch import save

        from envcomplex.io import atomic_write_bytes, atomic_write_json

        path = Path(path)
        if path.suffix != ".safetensors":
            raise ValueError(f"weights path must end in .safetensors, got {path}")
        tensors = {k: v.detach().contiguous() for k, v in self.state_dict().items()}
        atomic_write_bytes(path, save(tensors))
        atomic_write_json(
            path.with_suffix(".json"), {"config": self.config.to_dict(), **(extra or {})}
        )
        return path

    @classmethod
    def from_pretrained(cls, path_or_name: str | os.PathLike[str]) -> ComplexityNet:
        """Load weights saved by :meth:`save_pretrained`, in eval mode.

        ``path_or_name`` is a ``.safetensors`` file with its ``.json`` config beside it, or
        a bare name resolved to ``envcomplex/weights/<name>.safetensors``. Nothing is
        unpickled.
        """
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        text = str(path_or_name)
        path = pretrained_path(text)
        config_path = path.with_suffix(".json")
        for p in (path, config_path):
            if not p.is_file():
                raise FileNotFoundError(f"ComplexityNet.from_pretrained({text!r}): {p} is missing")
        try:
            meta = json.loads(config_path.read_text())
            config = ComplexityConfig.from_dict(meta["config"])
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise ValueError(f"{config_path} is not a ComplexityNet config: {e}") from None
        try:
            state = load_file(path)
        except (SafetensorError, OSError) as e:
            raise ValueError(f"{path} is not a readable safetensors file: {e}") from None
        model = cls(config)
        try:
            missing, unexpected = model.load_state_dict(state, strict=False)
        except RuntimeError as e:  # tensors of the wrong shape
            raise ValueError(f"{path} does not match its config {config_path}: {e}") from None
        if missing or unexpected:
            raise ValueError(
                f"{path} does not match its config: missing {missing}, unexpected {unexpected}"
            )
        return model.eval()


def fallback_dynamics(model: ComplexityNet, speed_mps: float | None = None) -> np.ndarray:
    """``(T, 4)`` dynamics for a video without an info file: every channel at the training
    mean the classifier stores (a typical drive of its data), the speed set to ``speed_mps``
    when given."""
    c = model.config
    if model.dynamics is not None:
        mean = model.dynamics.normalize.mean.detach().numpy().astype(np.float32)
    else:
        mean = np.zeros(c.dynamics_channels, np.float32)
    row = mean.copy()
    if speed_mps is not None:
        row[1] = speed_mps  # [a_x, v, a_y, yaw_rate]
    return np.repeat(row[None], c.dynamics_steps, axis=0)


__all__ = [
    "BRANCHES",
    "ComplexityConfig",
    "ComplexityNet",
    "as_tensor",
    "fallback_dynamics",
    "pretrained_path",
]
