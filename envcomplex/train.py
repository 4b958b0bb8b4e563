"""Train ComplexityNet on a sample store: AdamW, class weights, a learning rate that drops on
plateaus with early stopping, or a fixed cosine schedule; checkpoints.

    python -m envcomplex.train --data runs/toy-store --out runs/train-toy

The validation split is grouped by video (no video on both sides) and stratified. Every
epoch writes a checkpoint atomically (weights and optimizer state as safetensors, the rest
as JSON; nothing is pickled); ``--resume`` continues after the last saved epoch and, since
each epoch's shuffle and dropout are seeded from (seed, epoch), gives the same weights as a
run that was never interrupted. The output folder holds ``model.safetensors`` +
``model.json`` (the best epoch, loadable with ``ComplexityNet.from_pretrained``),
``history.json``, ``val_report.{json,md}``, ``val_confusion.png`` and TensorBoard scalars
under ``tb/``. ``--schedule cosine`` trains exactly ``--epochs`` epochs with the learning
rate falling as a half cosine and keeps the last epoch; with ``--val-fraction 0`` it trains
on every video of the store (no validation, no val report). Optional: ``--ema`` validates
and keeps a moving average of the weights (checkpointed with them), ``--mirror`` mirrors a
share of the clips left-right each epoch; ``--init complexity-sim`` (or a ``.safetensors``
path) fine-tunes saved weights, whose network config it then takes.
A checkpoint made before a setting existed resumes as if it had that setting's default.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from envcomplex.cli import ArgumentParser, at_least, make_out_dir, run
from envcomplex.data.samples import DYNAMICS_COLUMNS, SampleStore, SampleStoreError
from envcomplex.folds import grouped_holdout
from envcomplex.io import atomic_directory, atomic_write_json, atomic_write_text
from envcomplex.metrics import classification_report, plot_confusion
from envcomplex.model import ComplexityConfig, ComplexityNet, fallback_dynamics
from envcomplex.seeding import seed_everything

log = logging.getLogger(__name__)
WEIGHTINGS = ("none", "inverse", "sqrt_inverse")
SCHEDULES = ("plateau", "cosine")


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings; every field is also a command-line flag."""

    epochs: int = field(
        default=40, metadata={"help": "most epochs to train (cosine: exactly this many)"}
    )
    batch_size: int = field(default=64, metadata={"help": "samples per step"})
    lr: float = field(default=1e-3, metadata={"help": "AdamW learning rate"})
    weight_decay: float = field(default=0.05, metadata={"help": "AdamW weight decay"})
    patience: int = field(
        default=6, metadata={"help": "stop after this many epochs without a better val loss"}
    )
    lr_decay: float = field(
        default=0.3,
        metadata={"help": "multiply the learning rate by this on a plateau (1: constant)"},
    )
    lr_patience: int = field(
        default=2, metadata={"help": "epochs without a better val loss that make a plateau"}
    )
    val_fraction: float = field(
        default=0.15,
        metadata={
            "help": "share of videos held out for early stopping (cosine: for monitoring "
            "only, and 0 trains on every video)"
        },
    )
    schedule: str = field(
        default="plateau",
        metadata={
            "help": "plateau: the learning rate drops on validation plateaus and the best "
            "epoch is kept (early stopping); cosine: lr * (1 + cos(pi * epoch / epochs)) / 2 "
            "each epoch, every epoch trained, the last one kept",
            "choices": SCHEDULES,
        },
    )
    class_weighting: str = field(
        default="sqrt_inverse",
        metadata={"help": "cross-entropy class weights", "choices": WEIGHTINGS},
    )
    grad_clip: float = field(default=1.0, metadata={"help": "gradient-norm clip (0: none)"})
    seed: int = field(default=0, metadata={"help": "seed of init, split, shuffles, dropout"})
    bf16: bool = field(
        default=False,
        metadata={"help": "bfloat16 autocast for training steps (not faster on the dev CPU)"},
    )
    ema: float = field(
        default=0.0,
        metadata={
            "help": "decay of a moving average of the weights, which is validated and kept "
            "instead of the weights themselves (0: off)"
        },
    )
    mirror: float = field(
        default=0.0,
        metadata={
            "help": "share of training samples mirrored left-right each epoch (heat maps "
            "flipped, a_y and yaw rate negated)"
        },
    )
    min_steps: int = field(
        default=0,
        metadata={
            "help": "at least this many optimiser steps however few the samples: each epoch "
            "shows every sample repeats_for(n) times (0: once), so a few hundred labels "
            "still train (and checkpoint once an epoch, not hundreds of times)"
        },
    )
    withhold_dynamics: float = field(
        default=0.0,
        metadata={
            "help": "share of the training videos trained as if they had no dynamics (the "
            "fallback in their place), to measure what missing dynamics cost"
        },
    )

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "patience", "lr_patience"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"TrainConfig.{name} must be an int >= 1, got {value!r}")
        n = self.min_steps
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"TrainConfig.min_steps must be an int >= 0, got {n!r}")
        if not 0.0 < self.lr_decay <= 1.0:
            raise ValueError(f"TrainConfig.lr_decay must be in (0, 1], got {self.lr_decay}")
        if self.lr <= 0 or self.weight_decay < 0 or self.grad_clip < 0:
            raise ValueError(
                f"TrainConfig needs lr > 0, weight_decay >= 0, grad_clip >= 0, got "
                f"{self.lr}, {self.weight_decay}, {self.grad_clip}"
            )
        if self.schedule not in SCHEDULES:
            raise ValueError(
                f"TrainConfig.schedule must be one of {SCHEDULES}, got {self.schedule!r}"
            )
        cosine = self.schedule == "cosine"  # needs no validation; plateaus do
        if not (0.0 <= self.val_fraction < 0.5 and (cosine or self.val_fraction > 0)):
            raise ValueError(
                f"TrainConfig.val_fraction must be in {'[0' if cosine else '(0'}, 0.5) with "
                f"schedule {self.schedule!r}, got {self.val_fraction}"
            )
        if self.class_weighting not in WEIGHTINGS:
            raise ValueError(
                f"TrainConfig.class_weighting must be one of {WEIGHTINGS}, got "
                f"{self.class_weighting!r}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"TrainConfig.seed must be an int >= 0, got {self.seed!r}")
        if not 0.0 <= self.ema < 1.0:
            raise ValueError(f"TrainConfig.ema must be in [0, 1), got {self.ema}")
        if not 0.0 <= self.mirror <= 1.0:
            raise ValueError(f"TrainConfig.mirror must be in [0, 1], got {self.mirror}")
        if not 0.0 <= self.withhold_dynamics <= 1.0:
            raise ValueError(
                f"TrainConfig.withhold_dynamics must be in [0, 1], got {self.withhold_dynamics}"
            )

    def repeats_for(self, n: int) -> int:
        """How often an epoch shows each of ``n`` samples: once, or as often as it takes
        to reach ``min_steps`` steps in ``epochs`` epochs."""
        return max(1, -(-self.min_steps * self.batch_size // (self.epochs * max(n, 1))))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"unknown TrainConfig key(s): {', '.join(unknown)}")
        return cls(**data)


@dataclass
class FitResult:
    """The best model of a run and how it got there."""

    model: ComplexityNet
    best_epoch: int
    history: list[dict[str, float]]
    out_dir: Path


# ---------------------------------------------------------------------------------------
# Pieces


def class_weights(labels: np.ndarray, n_classes: int, mode: str) -> np.ndarray:
    """Cross-entropy weights ``(n_classes,)``: ``(1/share)**p`` (p = 1 or 0.5), scaled so
    the mean weight over the samples is 1; classes absent from ``labels`` get 0."""
    if mode not in WEIGHTINGS:
        raise ValueError(f"class weighting must be one of {WEIGHTINGS}, got {mode!r}")
    counts = np.bincount(np.asarray(labels, np.int64), minlength=n_classes).astype(np.float64)
    if mode == "none":
        return np.ones(n_classes, np.float32)
    power = 1.0 if mode == "inverse" else 0.5
    weights = np.zeros(n_classes)
    present = counts > 0
    weights[present] = (counts.sum() / counts[present]) ** power
    weights /= (weights * counts).sum() / counts.sum()
    return weights.astype(np.float32)


_LATERAL = [DYNAMICS_COLUMNS.index("a_y"), DYNAMICS_COLUMNS.index("yaw_rate")]


def mirror(heat: torch.Tensor, dyn: torch.Tensor, which: torch.Tensor) -> None:
    """Mirror the samples ``which`` (a bool mask over the batch) left-right, in place.

    A mirrored clip is another clip of the same complexity: the heat map of mirrored
    boxes is the heat map mirrored, exactly (the cells of ``heatmap`` are symmetric about
    the image's centre), and the ego turns and accelerates sideways the other way, so
    ``a_y`` and the yaw rate change sign while ``a_x`` and ``v`` stay.
    """
    if which.any():
        heat[which] = heat[which].flip(-1)
        lateral = dyn[which]
        lateral[..., _LATERAL] *= -1
        dyn[which] = lateral


class WeightAverage:
    """An exponential moving average of a model's weights and buffers.

    The decay ramps up as ``min(decay, (1 + n) / (10 + n))`` over the first updates ``n``
    (as timm's ``ModelEmaV2`` warm-up), so the average soon forgets the initialisation.
    """

    def __init__(self, model: torch.nn.Module, decay: float, state=None, updates: int = 0):
        self.decay, self.updates = decay, updates
        self.state = state or {k: v.detach().clone() for k, v in model.state_dict().items()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        decay = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for key, value in model.state_dict().items():
            if value.dtype.is_floating_point:
                self.state[key].lerp_(value, 1.0 - decay)
            else:
                self.state[key].copy_(value)
        self.updates += 1


def input_statistics(
    store: SampleStore, indices: np.ndarray, max_samples: int = 2048, chunk: int = 128
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Heat-map mean and std (all pixels) and per-column dynamics mean and std over
    ``indices`` (at most ``max_samples`` of them, evenly spaced); the dynamics' over the
    samples that have real dynamics only (mean 0 and std 1 where none has)."""
    indices = np.asarray(indices, np.int64)
    if len(indices) == 0:
        raise ValueError("input statistics need at least one sample")
    if len(indices) > max_samples:
        indices = indices[np.linspace(0, len(indices) - 1, max_samples).round().astype(int)]
    heat_sum = heat_sq = 0.0
    heat_n = 0
    dyn_sum = np.zeros(store.spec.dynamics_shape[1])
    dyn_sq = np.zeros_like(dyn_sum)
    dyn_n = 0
    for start in range(0, len(indices), chunk):
        part = indices[start : start + chunk]
        heat, dyn, _ = store.batch(part)
        h = heat.astype(np.float64)
        heat_sum, heat_sq, heat_n = heat_sum + h.sum(), heat_sq + (h * h).sum(), heat_n + h.size
        real = dyn[store.has_dynamics[part]]
        d = real.reshape(-1, dyn.shape[-1]).astype(np.float64)
        dyn_sum, dyn_sq, dyn_n = dyn_sum + d.sum(0), dyn_sq + (d * d).sum(0), dyn_n + len(d)
    heat_mean = heat_sum / heat_n
    heat_std = float(np.sqrt(max(heat_sq / heat_n - heat_mean**2, 0.0)))
    if dyn_n == 0:
        return float(heat_mean), heat_std, np.zeros_like(dyn_sum), np.ones_like(dyn_sum)
    dyn_mean = dyn_sum / dyn_n
    dyn_std = np.sqrt(np.maximum(dyn_sq / dyn_n - dyn_mean**2, 0.0))
    return float(heat_mean), heat_std, dyn_mean, dyn_std


def iterate_batches(
    store: SampleStore, indices: np.ndarray, batch_size: int, fallback: np.ndarray | None = None
) -> Iterator[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
    """``(heat, dyn, labels)`` tensors of consecutive slices of ``indices``; the next batch
    is read in a background thread while the current one is used. Samples without dynamics
    get ``fallback`` (:meth:`SampleStore.batch`)."""
    starts = range(0, len(indices), batch_size)
    if not starts:
        return
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(store.batch, indices[0:batch_size], fallback)
        for start in starts:
            heat, dyn, labels = pending.result()
            nxt = start + batch_size
            if nxt < len(indices):
                pending = pool.submit(store.batch, indices[nxt : nxt + batch_size], fallback)
            yield torch.from_numpy(heat), torch.from_numpy(dyn), torch.from_numpy(labels)


@torch.inference_mode()
def predict_indices(
    model: ComplexityNet, store: SampleStore, indices: np.ndarray, batch_size: int = 256
) -> np.ndarray:
    """Class probabilities ``(len(indices), n_classes)`` of the samples ``indices``; those
    without dynamics get the model's fallback, as ``predict`` gives them."""
    model.eval()
    fallback = fallback_dynamics(model)
    batches = iterate_batches(store, np.asarray(indices, np.int64), batch_size, fallback)
    out = [model(heat, dyn)[0].softmax(-1).numpy() for heat, dyn, _ in batches]
    return np.concatenate(out) if out else np.zeros((0, model.config.n_classes), np.float32)


def withhold_dynamics(
    store: SampleStore, indices: np.ndarray, share: float, seed: int
) -> SampleStore:
    """A view of ``store`` in which a seeded ``share`` of the videos of ``indices`` have no
    dynamics (as if they had come without; the stored rows stay as they are)."""
    import copy

    groups = sorted(set(store.groups[np.asarray(indices, np.int64)].tolist()))
    rng = np.random.default_rng([seed, 7919])
    chosen = {groups[i] for i in rng.permutation(len(groups))[: round(share * len(groups))]}
    view = copy.copy(store)
    view.has_dynamics = store.has_dynamics & ~np.isin(store.groups, list(chosen))
    sources = store.dynamics_sources.copy()
    sources[~view.has_dynamics] = "none"
    view.dynamics_sources = sources
    return view


_STORE_SHAPED = ("n_keyframes", "heatmap_size", "dynamics_steps", "dynamics_channels", "n_classes")


def model_overrides(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ComplexityConfig fields a ``--model-config`` file sets: a JSON object of fields,
    or a saved model's ``.json``, whose config minus the store-shaped sizes it gives."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"--model-config {path}: not a readable JSON file ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"--model-config {path}: expected a JSON object, got {type(data).__name__}"
        )
    if isinstance(data.get("config"), dict):  # a saved model's .json
        return {k: v for k, v in data["config"].items() if k not in _STORE_SHAPED}
    return data


def init_config(init: str | os.PathLike[str], store: SampleStore) -> ComplexityConfig:
    """The network config of the saved weights ``init`` (a bare name resolves as
    :meth:`ComplexityNet.from_pretrained` does), checked against the store's input shapes.

    Raises:
        ValueError: the weights are unreadable, or their heat-map, dynamics or class sizes
            differ from the store's (both are named).
        FileNotFoundError: ``init`` names no saved weights.
    """
    config = ComplexityNet.from_pretrained(init).config
    store_shapes = model_config_for(store)
    differ = [
        f"{name} {getattr(config, name)!r} (store: {getattr(store_shapes, name)!r})"
        for name in _STORE_SHAPED
        if getattr(config, name) != getattr(store_shapes, name)
    ]
    if differ:
        raise ValueError(
            f"--init {init}: the weights do not fit the store {store.root}: " + ", ".join(differ)
        )
    return config


def model_config_for(store: SampleStore, **overrides: Any) -> ComplexityConfig:
    """A ComplexityConfig whose input shapes are the store's, plus ``overrides``."""
    k, h, w = store.spec.heatmap_shape
    t, c = store.spec.dynamics_shape
    base = {
        "n_keyframes": k,
        "heatmap_size": (h, w),
        "dynamics_steps": t,
        "dynamics_channels": c,
        "n_classes": store.spec.n_classes,
    }
    return ComplexityConfig.from_dict({**base, **overrides})


def validation_split(
    store: SampleStore, indices: np.ndarray, train_config: TrainConfig, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Positions in ``indices`` of the (training, validation) samples: a grouped,
    stratified hold-out of ``val_fraction`` of the videos, or all and none for 0."""
    indices = np.asarray(indices, np.int64)
    if train_config.val_fraction == 0:
        return np.arange(len(indices)), np.zeros(0, np.int64)
    labels, groups = store.labels[indices], store.groups[indices]
    return grouped_holdout(labels, groups, train_config.val_fraction, seed)


def _defaults(cls) -> dict[str, Any]:
    """A config dataclass's defaults as JSON would hold them (tuples as lists)."""
    out = {}
    for f in fields(cls):
        out[f.name] = list(f.default) if isinstance(f.default, tuple) else f.default
    return out


def _fingerprint(indices: np.ndarray) -> str:
    return hashlib.sha256(np.asarray(indices, np.int64).tobytes()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------
# Checkpoints: safetensors for tensors, JSON for everything else


def _save_checkpoint(
    folder: Path, model, optimizer, best_state, state: dict, average: WeightAverage | None
) -> None:
    from safetensors.torch import save_file

    opt = optimizer.state_dict()
    opt_tensors = {
        f"{i}.{k}": v.contiguous() for i, s in opt["state"].items() for k, v in s.items()
    }
    with atomic_directory(folder) as tmp:
        save_file(
            {k: v.contiguous() for k, v in model.state_dict().items()}, tmp / "model.safetensors"
        )
        save_file(best_state, tmp / "best.safetensors")
        save_file(opt_tensors, tmp / "optimizer.safetensors")
        if average is not None:
            save_file(average.state, tmp / "average.safetensors")
            state = {**state, "average_updates": average.updates}
        groups = [{**g, "betas": list(g["betas"])} for g in opt["param_groups"]]
        (tmp / "state.json").write_text(json.dumps({**state, "param_groups": groups}, indent=1))


def _load_checkpoint(folder: Path, model, optimizer) -> tuple[dict, dict, dict | None]:
    from safetensors.torch import load_file

    try:
        state = json.loads((folder / "state.json").read_text())
        model.load_state_dict(load_file(folder / "model.safetensors"))
        best_state = load_file(folder / "best.safetensors")
        flat = load_file(folder / "optimizer.safetensors")
        average = None
        if "average_updates" in state:
            average = load_file(folder / "average.safetensors")
    except (OSError, ValueError, RuntimeError) as e:
        raise ValueError(f"checkpoint {folder} is damaged: {e}") from None
    per_param: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in flat.items():
        i, name = key.split(".", 1)
        per_param.setdefault(int(i), {})[name] = value
    groups = [{**g, "betas": tuple(g["betas"])} for g in state.pop("param_groups")]
    optimizer.load_state_dict({"state": per_param, "param_groups": groups})
    return state, best_state, average


# ---------------------------------------------------------------------------------------
# The loop


def _validate(
    model: ComplexityNet, store: SampleStore, val_idx: np.ndarray, weights: torch.Tensor
) -> dict[str, float]:
    """Weighted cross entropy, accuracy and macro recall of ``model`` on ``val_idx``."""
    probs = predict_indices(model, store, val_idx)
    y_val = torch.from_numpy(store.labels[val_idx])
    log_probs = torch.from_numpy(probs).clamp_min(1e-12).log()
    report = classification_report(y_val.numpy(), probs.argmax(1), model.config.n_classes)
    return {
        "val_loss": float(F.cross_entropy(log_probs, y_val, weight=weights)),
        "val_accuracy": report.accuracy,
        "val_macro_recall": report.macro_recall,
    }


def _identity(
    store: SampleStore,
    train_idx: np.ndarray,
    val_idx: np.ndarray,
    model_config: ComplexityConfig,
    tc: TrainConfig,
    init: str | os.PathLike[str] | None,
) -> dict[str, Any]:
    """What a checkpoint must have been made with to be resumed: the data and settings."""
    cosine = tc.schedule == "cosine"
    identity = {
        "store": str(store.root.resolve()),
        "train": _fingerprint(train_idx),
        "val": _fingerprint(val_idx),
        "model_config": model_config.to_dict(),
        # epochs and patience may change between runs: a resume can extend training (not
        # a cosine one, whose schedule the epochs set)
        "train_config": {
            k: v
            for k, v in asdict(tc).items()
            if k not in (("patience",) if cosine else ("epochs", "patience"))
        },
    }
    if init is not None:
        identity["init"] = str(init)
    return identity


def _resume_checkpoint(
    ckpt: Path, model, optimizer, identity: dict[str, Any]
) -> tuple[dict, dict, dict | None]:
    """Load the checkpoint ``ckpt`` into ``model`` and ``optimizer`` and return its
    (state, best weights, averaged weights), after checking it was made with ``identity``
    (settings added since it was made count as their defaults)."""
    state, best_state, average_state = _load_checkpoint(ckpt, model, optimizer)
    saved = dict(state["identity"])
    if isinstance(saved.get("train_config"), dict):  # settings added since: defaults
        saved["train_config"] = {**_defaults(TrainConfig), **saved["train_config"]}
        saved["train_config"] = {
            k: v for k, v in saved["train_config"].items() if k in identity["train_config"]
        }
    if isinstance(saved.get("model_config"), dict):
        saved["model_config"] = {**_defaults(ComplexityConfig), **saved["model_config"]}
    for key, value in identity.items():
        if saved.get(key) != value:
            raise ValueError(
                f"{ckpt} was made with another {key}: {saved.get(key)!r}, now {value!r}"
            )
    log.info("resuming %s after epoch %d", ckpt.parent, state["epoch"])
    return state, best_state, average_state


def _start_fresh(
    model: ComplexityNet,
    store: SampleStore,
    train_idx: np.ndarray,
    init: str | os.PathLike[str] | None,
    identity: dict[str, Any],
) -> tuple[dict, dict]:
    """Set up ``model`` for a new run (normalisation from ``train_idx``, or the weights
    ``init``) and return the run's first (state, best weights)."""
    if init is None:
        model.set_normalization(*input_statistics(store, train_idx))
    else:
        pretrained = ComplexityNet.from_pretrained(init)
        if pretrained.config != model.config:
            raise ValueError(f"init {init}: its config {pretrained.config} is not {model.config}")
        model.load_state_dict(pretrained.state_dict())
    best_state = {k: v.clone() for k, v in model.state_dict().items()}
    state = {
        "identity": identity,
        "epoch": -1,
        "best_epoch": -1,
        "best_val_loss": None,
        "bad_epochs": 0,
        "history": [],
    }
    return state, best_state


def _train_epoch(
    model: ComplexityNet,
    optimizer: torch.optim.Optimizer,
    average: WeightAverage | None,
    batches: Iterator[tuple[torch.Tensor, torch.Tensor, torch.Tensor]],
    rng: np.random.Generator,
    tc: TrainConfig,
    weights: torch.Tensor,
) -> dict[str, float]:
    """One pass over ``batches`` (``rng`` picks the mirrored samples); the epoch's training
    loss, accuracy and speed."""
    model.train()
    loss_sum = correct = seen = 0.0
    started = time.perf_counter()
    for heat, dyn, labels in batches:
        if tc.mirror > 0:
            mirror(heat, dyn, torch.from_numpy(rng.random(len(labels)) < tc.mirror))
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=tc.bf16):
            logits, loss = model(heat, dyn, labels, class_weights=weights)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if tc.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), tc.grad_clip)
        optimizer.step()
        if average is not None:
            average.update(model)
        loss_sum += float(loss.detach()) * len(labels)
        correct += float((logits.argmax(-1) == labels).sum())
        seen += len(labels)
        batches.set_postfix(loss=f"{loss_sum / seen:.3f}", acc=f"{correct / seen:.3f}")
    train_s = time.perf_counter() - started
    return {
        "train_loss": loss_sum / seen,
        "train_accuracy": correct / seen,
        "samples_per_s": seen / train_s,
    }


def _keep_best(
    state: dict, row: dict[str, float], model, optimizer, tc: TrainConfig, best_state: dict
) -> dict:
    """Update ``state`` after the epoch ``row``: with cosine every epoch is kept, else a
    better val loss is, and a plateau lowers the learning rate. Returns the best weights."""
    epoch = row["epoch"]
    if tc.schedule == "cosine":  # the schedule decides: every epoch is the best so far
        state.update(best_val_loss=row.get("val_loss"), best_epoch=epoch)
        return {k: v.detach().clone() for k, v in model.state_dict().items()}
    if state["best_val_loss"] is None or row["val_loss"] < state["best_val_loss"] - 1e-6:
        state.update(best_val_loss=row["val_loss"], best_epoch=epoch, bad_epochs=0)
        return {k: v.detach().clone() for k, v in model.state_dict().items()}
    state["bad_epochs"] += 1
    if state["bad_epochs"] % tc.lr_patience == 0:  # a plateau: a smaller step
        for group in optimizer.param_groups:
            group["lr"] *= tc.lr_decay
    return best_state


_SCALARS = (  # history key, TensorBoard tag
    ("train_loss", "losses/train"),
    ("val_loss", "losses/val"),
    ("train_accuracy", "charts/train_accuracy"),
    ("val_accuracy", "eval/val_accuracy"),
    ("val_macro_recall", "eval/val_macro_recall"),
    ("samples_per_s", "charts/samples_per_s"),
)


def _check_sample_counts(train_idx: np.ndarray, val_idx: np.ndarray, cosine: bool) -> None:
    """Refuse a run without training samples, or without validation ones but cosine's."""
    if len(train_idx) == 0 or (len(val_idx) == 0 and not cosine):
        raise ValueError(
            f"need training and validation samples, got {len(train_idx)}, {len(val_idx)} "
            "(only schedule 'cosine' trains without validation)"
        )


def _write_scalars(writer, row: dict[str, float]) -> None:
    """The TensorBoard scalars of one epoch's history ``row``."""
    for key, tag in _SCALARS:
        if key in row:
            writer.add_scalar(tag, row[key], row["epoch"])


def _start(
    ckpt: Path,
    resume: bool,
    model: ComplexityNet,
    optimizer: torch.optim.Optimizer,
    store: SampleStore,
    train_idx: np.ndarray,
    init: str | os.PathLike[str] | None,
    identity: dict[str, Any],
    tc: TrainConfig,
) -> tuple[dict, dict, WeightAverage | None]:
    """The run's (state, best weights, weight average): from the checkpoint ``ckpt`` when
    there is one (which needs ``resume``), else fresh."""
    if (ckpt / "state.json").exists():
        if not resume:
            raise FileExistsError(f"{ckpt} holds a checkpoint: pass --resume, or another --out")
        state, best_state, average_state = _resume_checkpoint(ckpt, model, optimizer, identity)
    else:
        state, best_state = _start_fresh(model, store, train_idx, init, identity)
        average_state = None
    average = None
    if tc.ema > 0:
        average = WeightAverage(model, tc.ema, average_state, state.get("average_updates", 0))
    return state, best_state, average


def _epoch_batches(store, order, tc: TrainConfig, fallback, epoch: int, progress: bool):
    """The training batches of ``order``, behind a progress bar."""
    from tqdm import tqdm

    return tqdm(
        iterate_batches(store, order, tc.batch_size, fallback),
        total=-(-len(order) // tc.batch_size),
        desc=f"epoch {epoch}",
        disable=not progress,
        leave=False,
        unit="batch",
    )


@contextmanager
def _averaged(model: ComplexityNet, average: WeightAverage | None) -> Iterator[None]:
    """Within the block ``model`` holds the average's weights, when there is an average
    (validated and kept instead of the weights themselves)."""
    if average is None:
        yield
        return
    current = {k: v.detach().clone() for k, v in model.state_dict().items()}
    model.load_state_dict(average.state)
    yield
    model.load_state_dict(current)


def fit(
    store: SampleStore,
    train_idx: np.ndarray,
    val_idx: np.ndarray,
    model_config: ComplexityConfig,
    train_config: TrainConfig,
    out_dir: str | os.PathLike[str],
    resume: bool = False,
    progress: bool = True,
    init: str | os.PathLike[str] | None = None,
) -> FitResult:
    """Train on ``train_idx``, early-stop on ``val_idx``, checkpoint under ``out_dir``.

    ``init`` (saved weights, see :func:`init_config`) starts the network from those
    weights, their input normalisation included, instead of from random ones; its config
    must be ``model_config``.

    With ``schedule="cosine"`` every epoch is trained and the last is kept; ``val_idx`` is
    then only monitored, and may be empty.

    Raises:
        FileExistsError: ``out_dir`` holds a checkpoint and ``resume`` is False.
        ValueError: the checkpoint was made with other data or settings, or is damaged.
    """
    from torch.utils.tensorboard import SummaryWriter

    train_idx, val_idx = np.asarray(train_idx, np.int64), np.asarray(val_idx, np.int64)
    out_dir, tc = Path(out_dir), train_config
    if tc.withhold_dynamics > 0:
        store = withhold_dynamics(store, train_idx, tc.withhold_dynamics, tc.seed)
    cosine = tc.schedule == "cosine"
    _check_sample_counts(train_idx, val_idx, cosine)
    ckpt = out_dir / "checkpoint"
    identity = _identity(store, train_idx, val_idx, model_config, tc, init)
    seed_everything(tc.seed)
    model = ComplexityNet(model_config)
    optimizer = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    weights = torch.from_numpy(
        class_weights(store.labels[train_idx], model_config.n_classes, tc.class_weighting)
    )
    state, best_state, average = _start(
        ckpt, resume, model, optimizer, store, train_idx, init, identity, tc
    )
    fallback = fallback_dynamics(model)  # for samples without dynamics, as predict's
    writer = SummaryWriter(str(out_dir / "tb"), purge_step=state["epoch"] + 1)
    try:
        for epoch in range(state["epoch"] + 1, tc.epochs):
            if state["bad_epochs"] >= tc.patience and not cosine:
                break  # stopped early
            if cosine:  # this epoch's rate, from the epoch alone (a resume recomputes it)
                for group in optimizer.param_groups:
                    group["lr"] = tc.lr * 0.5 * (1.0 + math.cos(math.pi * epoch / tc.epochs))
            torch.manual_seed(tc.seed * 100_003 + epoch)  # this epoch's dropout, replayable
            rng = np.random.default_rng([tc.seed, epoch])
            order = rng.permutation(np.repeat(train_idx, tc.repeats_for(len(train_idx))))
            batches = _epoch_batches(store, order, tc, fallback, epoch, progress)
            row = {
                "epoch": epoch,
                **_train_epoch(model, optimizer, average, batches, rng, tc, weights),
            }
            row["lr"] = optimizer.param_groups[0]["lr"]  # this epoch's
            with _averaged(model, average):
                if len(val_idx):
                    row.update(_validate(model, store, val_idx, weights))
                state["history"].append(row)
                best_state = _keep_best(state, row, model, optimizer, tc, best_state)
            state["epoch"] = epoch
            _save_checkpoint(ckpt, model, optimizer, best_state, state, average)
            _write_scalars(writer, row)
            log.info("epoch %d: %s", epoch, row)
    finally:
        writer.close()
    model.load_state_dict(best_state)
    model.eval()
    extra = {"best_epoch": state["best_epoch"], "train_config": asdict(tc)}
    model.save_pretrained(out_dir / "model.safetensors", extra=extra)
    atomic_write_json(out_dir / "history.json", state["history"])
    return FitResult(model, state["best_epoch"], state["history"], out_dir)


# ---------------------------------------------------------------------------------------
# Command line


# What ``--init`` trains with where these flags are left unset: fine-tuning a trained
# network on a campaign's few labels. All labels train (no validation split), a cosine
# schedule at a third of the rate from scratch, 12 epochs of at least 150 steps in all, the
# weights averaged and half the samples mirrored, as the shipped classifier was trained.
# benchmarks.label_efficiency measures it (docs/own-classifier.md, "How many labels").
FINE_TUNE: dict[str, Any] = {
    "lr": 3e-4,
    "epochs": 12,
    "min_steps": 150,
    "schedule": "cosine",
    "val_fraction": 0.0,
    "ema": 0.995,
    "mirror": 0.5,
}


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one flag per TrainConfig field, plus --branches, --model-config and --threads;
    the flags of :data:`FINE_TUNE` default to None, filled by :func:`train_config_from_args`."""
    for f in fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        default = None if f.name in FINE_TUNE else f.default
        help_ = f.metadata["help"]
        if f.name in FINE_TUNE:
            help_ += f" (default: {f.default}; with --init: {FINE_TUNE[f.name]})"
        if f.type == "bool":
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=default, help=help_
            )
            continue
        kind = {"int": int, "float": float, "str": str}[str(f.type)]
        parser.add_argument(
            flag, type=kind, default=default, choices=f.metadata.get("choices"), help=help_
        )
    parser.add_argument(
        "--branches",
        default="both",
        choices=("both", "camera", "dynamics"),
        help="which input branches the network has",
    )
    parser.add_argument(
        "--model-config",
        type=Path,
        default=None,
        help="JSON file of ComplexityConfig fields to override, or a saved model's .json "
        "(e.g. envcomplex/weights/complexity-sim.json) to train its config",
    )
    parser.add_argument(
        "--init",
        default=None,
        metavar="NAME|PATH",
        help="start from saved weights (a bare name like complexity-sim is one shipped in "
        "envcomplex/weights, or a .safetensors path) and their network config; default: "
        "random weights",
    )
    parser.add_argument(
        "--threads", type=at_least(1), default=None, help="torch CPU threads (default: all)"
    )


def train_config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig that the flags of :func:`add_train_arguments` describe; a flag of
    :data:`FINE_TUNE` left unset is its value with ``--init``, else TrainConfig's default."""
    fine_tune = bool(getattr(args, "init", None))
    values = {}
    for f in fields(TrainConfig):
        value = getattr(args, f.name, None)
        if value is None:
            value = FINE_TUNE[f.name] if fine_tune and f.name in FINE_TUNE else f.default
        values[f.name] = value
    return TrainConfig.from_dict(values)


def configs_from_args(
    args: argparse.Namespace, store: SampleStore
) -> tuple[ComplexityConfig, TrainConfig]:
    """The model and training configs the parsed flags describe (with ``--init``, the
    network config is that of the saved weights).

    Raises:
        ValueError: ``--init`` with ``--model-config`` or ``--branches``, or weights that do
            not fit the store (:func:`init_config`).
    """
    if getattr(args, "init", None):
        if args.model_config or args.branches != "both":
            raise ValueError(
                "--init takes the network config from the weights: drop "
                "--model-config and --branches"
            )
        return init_config(args.init, store), train_config_from_args(args)
    overrides = model_overrides(args.model_config) if args.model_config else {}
    overrides.setdefault("branches", args.branches)
    return model_config_for(store, **overrides), train_config_from_args(args)


def write_report(report, out_dir: Path, stem: str, title: str) -> None:
    """``<stem>.json``, ``<stem>.md`` and ``<stem>_confusion.png`` of one report."""
    atomic_write_json(out_dir / f"{stem}.json", report.to_dict())
    atomic_write_text(out_dir / f"{stem}.md", f"# {title}\n\n{report.to_markdown()}\n")
    plot_confusion(report, out_dir / f"{stem}_confusion.png", title=title)


def parse_with_store(
    parser: argparse.ArgumentParser, argv: list[str] | None
) -> tuple[argparse.Namespace, SampleStore]:
    """Parse a command's arguments (a bad combination of training flags is a usage error,
    before any data is read), apply ``--threads`` and open ``--data`` (a folder that is no
    sample store is a usage error too)."""
    args = parser.parse_args(argv)
    try:
        train_config_from_args(args)
    except ValueError as e:
        parser.error(str(e))
    if args.threads:
        torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    try:
        store = SampleStore(args.data)
    except SampleStoreError as e:  # no store there: a usage error, not a traceback
        parser.error(str(e))
    return args, store


def build_parser() -> argparse.ArgumentParser:
    """The ``train`` command's arguments."""
    p = ArgumentParser(prog="python -m envcomplex.train", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True, help="sample store folder")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue the checkpoint in --out")
    add_train_arguments(p)
    return p


def training_record(
    store: SampleStore, train_idx: np.ndarray, val_idx: np.ndarray, init: str | None
) -> dict[str, Any]:
    """What weights trained on ``train_idx`` of ``store`` were trained on, for their JSON:
    ``trained_on`` (``"simulator"`` for a store of the simulator, else a sentence naming the
    store, segments, videos, labels file and base weights) and ``training_data``."""
    attrs = store.attrs
    videos = sorted(set(store.groups[train_idx].tolist()))
    labels = attrs.get("labels")
    data = {
        "store": str(store.root.resolve()),
        "segments": len(train_idx),
        "videos": len(videos),
        "validation_segments": len(val_idx),
        "labels_file": labels,
        "labels_sha256": attrs.get("labels_sha256"),
        "detector": (attrs.get("settings") or {}).get("detector_settings", attrs.get("detector")),
        "base_weights": init,
        "dynamics_sources": store.dynamics_counts(train_idx),
    }
    if attrs.get("source") == "simulator":
        trained_on = "simulator"
    else:
        labelled = f"labels {Path(labels).name}" if labels else "labels not recorded"
        if data["labels_sha256"]:
            labelled += f" (sha256 {data['labels_sha256'][:12]})"
        start = f"fine-tuned from {init}" if init else "from random weights"
        trained_on = (
            f"{len(train_idx)} segments of {len(videos)} videos in {data['store']}, "
            f"{labelled}, {start}"
        )
    return {"trained_on": trained_on, "training_data": data}


def write_weights_record(result: FitResult, store: SampleStore, train_idx, val_idx, init) -> Path:
    """Add to the saved weights' JSON what they were trained on and their reach
    (:mod:`envcomplex.reach`), measured on ``train_idx``."""
    from envcomplex.inference import NumpyComplexityNet
    from envcomplex.reach import REACH_KEY, measure

    path = result.out_dir / "model.json"
    meta = json.loads(path.read_text())
    meta.update(training_record(store, train_idx, val_idx, init))
    network = NumpyComplexityNet(result.model.eval())
    reach = measure(network, store, train_idx, fallback_dynamics(result.model))
    meta[REACH_KEY] = reach.to_json()
    return atomic_write_json(path, meta)


def main(argv: list[str] | None = None) -> FitResult:
    parser = build_parser()
    args, store = parse_with_store(parser, argv)
    try:
        model_config, tc = configs_from_args(args, store)
    except (ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    make_out_dir(args.out)
    train_idx, val_idx = validation_split(store, np.arange(len(store)), tc, tc.seed)
    print(
        f"{len(train_idx)} training and {len(val_idx)} validation samples "
        f"({len(set(store.groups[val_idx]))} held-out videos), {torch.get_num_threads()} threads"
    )
    if tc.withhold_dynamics > 0:  # the samples as training sees them
        store = withhold_dynamics(store, train_idx, tc.withhold_dynamics, tc.seed)
    print(f"dynamics: {store.describe_dynamics()}")
    result = fit(
        store, train_idx, val_idx, model_config, tc, args.out, resume=args.resume, init=args.init
    )
    write_weights_record(result, store, train_idx, val_idx, args.init)
    if len(val_idx) == 0:
        print(f"trained {tc.epochs} epochs on every video (no validation); wrote {args.out}")
        return result
    probs = predict_indices(result.model, store, val_idx)
    report = classification_report(store.labels[val_idx], probs.argmax(1), model_config.n_classes)
    write_report(report, args.out, "val_report", f"validation, best epoch {result.best_epoch}")
    print(report.to_markdown())
    print(
        f"best epoch {result.best_epoch}: val accuracy {100 * report.accuracy:.2f} %, "
        f"macro recall {100 * report.macro_recall:.2f} %"
    )
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    raise SystemExit(run(main))

__all__ = [
    "FINE_TUNE",
    "FitResult",
    "TrainConfig",
    "WeightAverage",
    "add_train_arguments",
    "build_parser",
    "class_weights",
    "configs_from_args",
    "fit",
    "init_config",
    "input_statistics",
    "iterate_batches",
    "mirror",
    "model_config_for",
    "model_overrides",
    "predict_indices",
    "train_config_from_args",
    "training_record",
    "validation_split",
    "withhold_dynamics",
    "write_report",
    "write_weights_record",
]
