"""ComplexityNet: the attention-based complexity classifier of the paper (Section III), in one file.

Read top to bottom: the config, the camera branch (an inception-style CNN with a residual
path per keyframe, then a 6-layer transformer over the 12 keyframes), the vehicle-dynamics
branch (a 1D CNN over ``[a_x, v, a_y, yaw_rate]``, then a transformer), the fusion head,
and the incremental encoder for online use.

Deviations from the paper, and why (the paper leaves most sizes open; where it gives one,
it is kept):

* **Downsampling first.** The paper gives the spatial extractor's output (1 x 32 x 18) but
  not where it downsamples. The 128 x 72 heat map is average-pooled 4x to 32 x 18 first and
  the parallel convolutions run at that size (``input_pool=4, output_pool=1``). Heat maps
  are smooth sums of box-shaped bumps, so little is lost, and convolving at full size is
  what made a direct transcription slow (``benchmarks.classifier_speed`` times it as
  ``direct_train_samples_per_s``: ``input_pool=1, output_pool=4``).
* **Parallel convolutions as one masked 5x5 convolution.** The 3x1, 1x3, 3x3 and 5x5 kernels
  are four groups of output channels of one 5x5 convolution whose weights outside each
  group's kernel are held at zero (a fixed mask): exactly four "same"-padded convolutions in
  parallel, in one call. 4 channels per kernel (``branch_channels``; not in the paper).
  ReLU after them, no batch norm (the input is standardised; batch norm cost 30 % of a step).
* **Residual path.** The paper names a residual module without its wiring: the input is
  added to the 1x1 merge of the four branches (a weighted channel sum, the same function as
  a 1x1 convolution to one channel, 2x faster on CPU), so the block learns a correction of
  the heat map itself; its 1 x 18 x 32 output is flattened and linearly embedded per keyframe.
* **Attention.** Single-head attention with head dimension 64, scaled by 1/8 as in Eq. (1)
  (``scaled_dot_product_attention`` with ``scale=1/8``); model width 64, since Eq. (1) is
  single-head (``n_heads`` can raise it).
* **Positions.** The paper says the keyframes are "sorted based on timestep" but names no
  positional encoding; without one self-attention cannot see the order, so both branches
  add a learned positional embedding.
* **Normalisation.** "Add & norm" after each sub-layer (post-norm), as the paper describes.
  The 6th layer's 3-layer MLP maps to 200 dimensions and its residual goes through a linear
  projection to match; the 12 tokens are averaged into the 200-d branch output.
  ``norm_first`` makes the layers pre-norm instead (x + attn(norm(x))), with one norm of
  the tokens' mean at the end: the residual stream then carries quantities such as the
  share of the image covered unnormalised from the embedding to the mean.
* **Keyframe deltas** (``keyframe_deltas``, not in the paper). Each keyframe token gets a
  learned linear map of its change since the keyframe before added (zero for the first of
  the window). The embedding is linear, so the change of a token is the embedding of the
  change of the heat map: traffic closing in, which makes a scene complex, reaches the
  transformer as a quantity of its own instead of a difference it must learn to take
  between two attended positions.
* **Patch stem** (``stem_channels``, not in the paper). The 4x average pooling keeps a
  patch's sum but not where in the 20x20 pixels it lies, which is what tells a far car's
  height (a car under 1/36 of the image height counts in proportion to it). A learned
  linear map of each 4x4 patch's 16 cells to ``stem_channels`` features (the same function
  as a 4x4 convolution of stride 4, which made a training step 5x slower as oneDNN's
  convolution) goes into the parallel convolutions beside the pooled map; the residual
  path stays the pooled map. With 4 channels the network trains at half the speed (202
  against 402 samples/s on one thread, ``benchmarks.classifier_speed``) and takes about
  0.4 ms more a policy step of the env.
* These three options are off by default (the paper's network) and on in the shipped
  simulator classifier (README, "The shipped classifier", has the measurements).
* **Dynamics branch.** The paper calls it "similar" to the camera branch without sizes:
  three 1D convolutions (kernel 5; strides 1, 2, 2, so 40 steps at 10 Hz become 10 tokens
  of 0.4 s) and ``dynamics_layers`` = 2 transformer layers built like the camera's (the
  paper's 6 layers are for the camera branch; 2 halve the online latency of this branch).
* **Fusion.** Concatenation of the two 200-d outputs, then a 2-layer MLP to 5 logits (the
  paper says only that the outputs are "fused together"). ``branches`` selects camera,
  dynamics or both, for the ablation.
* **Regularisation.** Dropout 0.1 once per layer (after the feed-forward) and in the head;
  the paper gives none.
* **Input normalisation.** Heat maps are standardised by one mean and std shared by all
  keyframes (a keyframe moves through every position of the window, so per-position
  statistics would break the incremental encoder), dynamics by one per column. They are
  buffers saved with the weights, set from the training split (:meth:`set_normalization`),
  and applied inside ``forward``, so callers always pass raw heat maps and dynamics.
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


def _as_tensor(x: Any, name: str) -> torch.Tensor:
    if isinstance(x, torch.Tensor):
        return x.float()
    if isinstance(x, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
    raise TypeError(f"{name} must be a numpy array or a torch tensor, got {type(x).__name__}")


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
        heat, dyn = _as_tensor(heatmaps, "heatmaps"), _as_tensor(dynamics, "dynamics")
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
        if text.endswith(".safetensors") or os.sep in text or "/" in text:
            path = Path(text)
        else:
            path = WEIGHTS_DIR / f"{text}.safetensors"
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


# ---------------------------------------------------------------------------------------
# Online use


class IncrementalEncoder:
    """Classify a stream of keyframes, encoding each new keyframe once.

    Each :meth:`push` runs the spatial CNN on the new keyframe only, appends its token to a
    cache of the last ``n_keyframes`` tokens, and reruns the (cheap) transformers; the
    result equals :meth:`ComplexityNet.predict` on the full window, to float32 rounding:
    it runs as :class:`envcomplex.inference.NumpyComplexityNet`, a numpy copy of the
    weights made here, faster than torch at batch 1 (1.2x in a loop, about 1.4x inside an
    env step, where the caches are cold; a model trained further afterwards needs a new
    encoder).

    Args:
        model: a ComplexityNet (put in eval mode).
        pad_with_first: before the window is full, fill it with copies of the first
            keyframe (as if the scene had been still) instead of returning None.

    Example:
        >>> net = ComplexityNet(ComplexityConfig(heatmap_size=(36, 64)))
        >>> enc = IncrementalEncoder(net, pad_with_first=True)
        >>> enc.push(np.zeros((36, 64), np.float32), np.zeros((40, 4), np.float32)).shape
        (5,)
    """

    def __init__(self, model: ComplexityNet, pad_with_first: bool = False) -> None:
        from envcomplex.inference import NumpyComplexityNet  # it reads this module's layers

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
        heat = _as_tensor(heatmaps, name).detach().numpy()  # float32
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
        dyn = _as_tensor(dynamics, "dynamics").numpy()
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


__all__ = ["BRANCHES", "ComplexityConfig", "ComplexityNet", "IncrementalEncoder"]
