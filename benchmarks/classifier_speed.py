"""ComplexityNet speed on the CPU: training throughput and online inference latency.

Times, on the paper's sizes (12 keyframes of 128x72, 40 x 4 dynamics):

* ``train_samples_per_s``: forward + backward + AdamW step at batch 64 (target >= 350),
  and ``train_samples_per_s_bf16`` with bfloat16 autocast (``--bf16`` in training);
* ``infer_ms_full``: ``predict`` on one full window, batch 1;
* ``infer_ms_incremental``: ``IncrementalEncoder.push`` of one new keyframe (target <= 3);
* ``online_step_ms_numpy``: what ``IncrementalEncoder`` computes in a policy step of
  ComplexityHighway-v0 (the spatial CNN on 3 new keyframes, then both transformers, the
  dynamics CNN and the head; in numpy, :mod:`envcomplex.inference`), against
  ``online_step_ms_torch``, the same through the torch modules, in the same run
  (``online_step_speedup``);
* the same training step for a direct transcription (the parallel convolutions at full
  128x72 resolution, pooled 4x afterwards) as the in-run baseline, and optionally a
  ``torch.compile``d step (``--compile``).

Each figure is the median of ``--repeat`` rounds; ``threads`` is ``torch.get_num_threads()``.
``--model-config envcomplex/weights/complexity-sim.json`` times the shipped classifier's
sizes instead of the paper's.

    python -m benchmarks.classifier_speed --json runs/classifier_speed.json
"""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np
import torch

from benchmarks._common import finish, parser, time_ms
from envcomplex.cli import at_least
from envcomplex.inference import IncrementalEncoder, NumpyComplexityNet
from envcomplex.model import ComplexityConfig, ComplexityNet
from envcomplex.train import model_overrides


def train_step_fn(model: torch.nn.Module, batch: int, seed: int, bf16: bool = False):
    """A closure doing one forward + backward + AdamW step on fixed random inputs."""
    g = torch.Generator().manual_seed(seed)
    c = model.config if hasattr(model, "config") else model._orig_mod.config
    heat = 4 * torch.rand(batch, c.n_keyframes, *c.heatmap_size, generator=g)
    dyn = torch.randn(batch, c.dynamics_steps, c.dynamics_channels, generator=g)
    labels = torch.randint(0, c.n_classes, (batch,), generator=g)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    model.train()

    def step() -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            _, loss = model(heat, dyn, labels)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    return step


def samples_per_s(step, batch: int, number: int, repeat: int, warmup: int = 2) -> float:
    for _ in range(warmup):
        step()
    return batch / (time_ms(step, number=number, repeat=repeat) / 1e3)


def _build_parser():
    """The benchmark's arguments."""
    p = parser("python -m benchmarks.classifier_speed", __doc__.splitlines()[0])
    p.add_argument("--batch", type=at_least(1), default=64, help="training batch size")
    p.add_argument(
        "--repeat", type=at_least(1), default=7, help="timing rounds (the median is kept)"
    )
    p.add_argument("--threads", type=at_least(1), default=None, help="torch threads (default: all)")
    p.add_argument("--compile", action="store_true", help="also time a torch.compile'd step")
    p.add_argument("--skip-direct", action="store_true", help="skip the slow direct baseline")
    p.add_argument("--seed", type=int, default=0, help="seed of weights and inputs")
    p.add_argument(
        "--model-config",
        default=None,
        help="JSON file of ComplexityConfig fields, or a saved model's .json "
        "(envcomplex/weights/complexity-sim.json: the shipped classifier's sizes); "
        "default: the paper's sizes",
    )
    return p


def _inference_figures(model: ComplexityNet, seed: int, repeat: int) -> dict[str, float]:
    """Latency of ``predict`` on a full window, of one incremental keyframe, and of one
    policy step of ComplexityHighway-v0 through torch and through numpy."""
    config = model.config
    figures = {}
    rng = np.random.default_rng(seed)
    window = (4 * rng.random((12, *config.heatmap_size))).astype(np.float32)
    dyn = rng.standard_normal((40, 4)).astype(np.float32)
    model.eval()
    figures["infer_ms_full"] = time_ms(lambda: model.predict(window, dyn), 20, repeat)
    encoder = IncrementalEncoder(model)
    for frame in window:
        encoder.push(frame, dyn)
    frames = iter(np.resize(window, (100_000, *config.heatmap_size)))
    figures["infer_ms_incremental"] = time_ms(lambda: encoder.push(next(frames), dyn), 50, repeat)

    # one policy step of ComplexityHighway-v0: 3 new keyframes encoded, one classification
    new = window[:3]
    with torch.inference_mode():
        heat_t, dyn_t = torch.from_numpy(window), torch.from_numpy(dyn)[None]
        tokens_t = model.camera.frame_tokens(heat_t)[None]  # (1, 12, C)

        def torch_step() -> np.ndarray:
            model.camera.frame_tokens(heat_t[:3])
            camera = model.camera.encode_tokens(tokens_t)
            return model.fuse(camera, model.dynamics(dyn_t)).softmax(-1).numpy()

        fast = NumpyComplexityNet(model)
        tokens_np = fast.frame_tokens(window)[None]

        def numpy_step() -> np.ndarray:
            fast.frame_tokens(new)
            return fast.classify(tokens_np, dyn[None])

        figures["online_step_ms_torch"] = time_ms(torch_step, 50, repeat)
        figures["online_step_ms_numpy"] = time_ms(numpy_step, 50, repeat)
    figures["online_step_speedup"] = (
        figures["online_step_ms_torch"] / figures["online_step_ms_numpy"]
    )
    return figures


def _direct_samples_per_s(config: ComplexityConfig, batch: int, seed: int, repeat: int):
    """Training throughput of the direct transcription (the parallel convolutions at full
    resolution, pooled 4x afterwards), the in-run baseline."""
    torch.manual_seed(seed)
    direct = ComplexityNet(replace(config, input_pool=1, output_pool=4, stem_channels=0))
    return samples_per_s(
        train_step_fn(direct, batch, seed),
        batch,
        1,
        max(3, repeat // 2),
        warmup=1,
    )


def _compiled_figures(config: ComplexityConfig, batch: int, seed: int, repeat: int):
    """How long ``torch.compile`` takes and the compiled network's training throughput."""
    torch.manual_seed(seed)
    started = time.perf_counter()
    compiled = torch.compile(ComplexityNet(config))
    cstep = train_step_fn(compiled, batch, seed)
    cstep()
    compile_s = time.perf_counter() - started
    return {
        "compile_s": compile_s,
        "compiled_train_samples_per_s": samples_per_s(cstep, batch, 3, repeat),
    }


def main(argv: list[str] | None = None) -> dict:
    args = _build_parser().parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    overrides = model_overrides(args.model_config) if args.model_config else {}
    config = ComplexityConfig.from_dict(overrides)
    model = ComplexityNet(config)
    figures: dict = {"threads": torch.get_num_threads(), "batch": args.batch}
    figures["model_config"] = config.to_dict()
    figures["parameters"] = sum(p.numel() for p in model.parameters())
    step = train_step_fn(model, args.batch, args.seed)
    figures["train_samples_per_s"] = samples_per_s(step, args.batch, 3, args.repeat)
    bf16_step = train_step_fn(model, args.batch, args.seed, bf16=True)
    figures["train_samples_per_s_bf16"] = samples_per_s(bf16_step, args.batch, 3, args.repeat)
    figures.update(_inference_figures(model, args.seed, args.repeat))
    if not args.skip_direct:
        rate = _direct_samples_per_s(config, args.batch, args.seed, args.repeat)
        figures["direct_train_samples_per_s"] = rate
        figures["speedup_vs_direct"] = figures["train_samples_per_s"] / rate
    if args.compile:
        figures.update(_compiled_figures(config, args.batch, args.seed, args.repeat))
    figures["targets_met"] = bool(
        max(figures["train_samples_per_s"], figures["train_samples_per_s_bf16"]) >= 350
        and figures["infer_ms_incremental"] <= 3
    )
    figures["load_average_1min"] = _load_average()
    finish(figures, args.json)
    return figures


def _load_average() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


if __name__ == "__main__":
    main()

__all__ = ["main", "samples_per_s", "train_step_fn"]
