"""Tests of envcomplex.train: learning a toy store, checkpoints, resume, the command line."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

import envcomplex.train as train_module
from envcomplex.data import Sample, SampleStore, SampleWriter, StoreSpec
from envcomplex.data.toy import make_toy_store, toy_sample
from envcomplex.folds import grouped_holdout
from envcomplex.heatmap import heat_map
from envcomplex.model import ComplexityNet
from envcomplex.train import (
    TrainConfig,
    WeightAverage,
    class_weights,
    fit,
    input_statistics,
    main,
    mirror,
    model_config_for,
    model_overrides,
    predict_indices,
    validation_split,
)

SMALL = dict(
    head_dim=16,
    camera_layers=2,
    dynamics_layers=2,
    mlp_hidden=32,
    branch_dim=32,
    dynamics_conv_channels=16,
)
SPEC = StoreSpec(heatmap_shape=(12, 16, 32))


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    path = tmp_path_factory.mktemp("toy") / "store"
    return make_toy_store(path, 30, 10, spec=SPEC, class_shares=(0.2,) * 5, seed=0)


def test_class_weights() -> None:
    labels = np.array([0] * 80 + [1] * 20)
    w = class_weights(labels, 3, "inverse")
    assert w[2] == 0 and w[1] / w[0] == pytest.approx(4.0)
    assert (w[labels]).mean() == pytest.approx(1.0)
    assert class_weights(labels, 3, "sqrt_inverse")[1] / class_weights(labels, 3, "sqrt_inverse")[
        0
    ] == pytest.approx(2.0)
    assert class_weights(labels, 3, "none").tolist() == [1, 1, 1]
    with pytest.raises(ValueError, match="class weighting must be one of"):
        class_weights(labels, 3, "focal")


def test_mirror_is_the_heat_map_of_mirrored_boxes() -> None:
    rng = np.random.default_rng(0)
    size, boxes = (640, 360), []
    for _ in range(2):  # two clips of 3 keyframes, boxes at arbitrary sub-cell positions
        x1, y1 = rng.uniform(-20, 600, (3, 4)), rng.uniform(100, 300, (3, 4))
        w, h = rng.uniform(3, 90, (3, 4)), rng.uniform(3, 60, (3, 4))
        boxes.append(np.stack([x1, y1, x1 + w, y1 + h], -1))
    kinds = ["car", "car", "obstacle", "car"]

    def heat(clip):
        return np.stack([heat_map(frame, kinds, size) for frame in clip])

    heat_t = torch.from_numpy(np.stack([heat(clip) for clip in boxes]))
    dyn = torch.from_numpy(rng.normal(size=(2, 40, 4)).astype(np.float32))
    dyn0 = dyn.clone()
    mirror(heat_t, dyn, torch.tensor([False, True]))
    flipped = boxes[1].copy()
    flipped[..., [0, 2]] = size[0] - boxes[1][..., [2, 0]]
    np.testing.assert_allclose(heat_t[1].numpy(), heat(flipped), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(heat_t[0].numpy(), heat(boxes[0]))  # not selected
    assert torch.equal(dyn[0], dyn0[0])
    assert torch.equal(dyn[1, :, :2], dyn0[1, :, :2])  # a_x and v stay
    assert torch.equal(dyn[1, :, 2:], -dyn0[1, :, 2:])  # a_y and yaw rate change sign


def test_weight_average_ramps_its_decay_up() -> None:
    net = torch.nn.Linear(2, 1)
    with torch.no_grad():
        net.weight.fill_(0.0)
    average = WeightAverage(net, decay=0.5)
    want = 0.0
    for n, value in enumerate([10.0, 20.0, 30.0, 40.0]):
        with torch.no_grad():
            net.weight.fill_(value)
        average.update(net)
        decay = min(0.5, (1 + n) / (10 + n))  # 0.1, 0.18, 0.25, 0.31: not yet 0.5
        want = decay * want + (1 - decay) * value
        assert average.state["weight"][0, 0].item() == pytest.approx(want)
    assert average.updates == 4 and net.weight[0, 0].item() == 40.0  # the model is untouched


def test_input_statistics_match_numpy(toy) -> None:
    idx = np.arange(0, len(toy), 3)
    heat, dyn, _ = toy.batch(idx)
    h_mean, h_std, d_mean, d_std = input_statistics(toy, idx, chunk=7)
    assert h_mean == pytest.approx(heat.mean(), rel=1e-5) and h_std == pytest.approx(
        heat.std(), rel=1e-4
    )
    np.testing.assert_allclose(d_mean, dyn.reshape(-1, 4).mean(0), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(d_std, dyn.reshape(-1, 4).std(0), rtol=1e-4)


def test_train_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="unknown TrainConfig key.*learning_rate"):
        TrainConfig.from_dict({"learning_rate": 1e-3})
    with pytest.raises(ValueError, match="class_weighting must be one of"):
        TrainConfig(class_weighting="balanced")
    with pytest.raises(ValueError, match="epochs must be an int >= 1"):
        TrainConfig(epochs=0)
    with pytest.raises(ValueError, match="lr_decay must be in"):
        TrainConfig(lr_decay=0.0)
    with pytest.raises(ValueError, match="mirror must be in"):
        TrainConfig(mirror=1.5)
    with pytest.raises(ValueError, match="ema must be in"):
        TrainConfig(ema=1.0)
    with pytest.raises(ValueError, match="schedule must be one of"):
        TrainConfig(schedule="linear")
    with pytest.raises(
        ValueError, match=r"val_fraction must be in \(0, 0.5\) with schedule 'plateau'"
    ):
        TrainConfig(val_fraction=0.0)
    with pytest.raises(ValueError, match=r"val_fraction must be in \[0, 0.5\)"):
        TrainConfig(schedule="cosine", val_fraction=0.5)
    assert TrainConfig(schedule="cosine", val_fraction=0.0).val_fraction == 0.0


def test_the_learning_rate_drops_on_every_plateau(toy, tmp_path) -> None:
    """Every ``lr_patience`` epochs without a better val loss multiply the rate by
    ``lr_decay``; a better epoch restarts the count."""
    train_idx, val_idx = grouped_holdout(toy.labels, toy.groups, 0.2, seed=0)
    config = model_config_for(toy, **SMALL)
    tc = TrainConfig(epochs=8, patience=8, lr=5e-2, lr_decay=0.5, lr_patience=1, seed=0)
    result = fit(toy, train_idx, val_idx, config, tc, tmp_path / "run", progress=False)
    lr, best = 5e-2, math.inf
    for row in result.history:
        assert row["lr"] == pytest.approx(lr)
        if row["val_loss"] < best - 1e-6:
            best = row["val_loss"]
        else:
            lr *= 0.5
    assert result.history[-1]["lr"] < 5e-2  # some epoch was no better


def test_learns_the_toy_store_to_95_percent_on_held_out_videos(toy, tmp_path) -> None:
    train_idx, val_idx = grouped_holdout(toy.labels, toy.groups, 0.2, seed=0)
    config = model_config_for(toy, **SMALL)
    tc = TrainConfig(epochs=25, patience=25, lr=5e-3, lr_decay=1.0, seed=0)
    result = fit(toy, train_idx, val_idx, config, tc, tmp_path / "run", progress=False)
    accuracy = (predict_indices(result.model, toy, val_idx).argmax(1) == toy.labels[val_idx]).mean()
    assert accuracy >= 0.95
    assert result.history[result.best_epoch]["val_loss"] == min(
        r["val_loss"] for r in result.history
    )
    stats = result.model.camera.normalize
    assert stats.mean.item() == pytest.approx(input_statistics(toy, train_idx)[0], rel=1e-5)


def test_cosine_trains_every_epoch_on_every_video_and_keeps_the_last(
    toy, tmp_path, monkeypatch
) -> None:
    """``schedule="cosine"``: the rate of epoch e is lr * (1 + cos(pi e / E)) / 2, all E
    epochs run (no early stopping), the last epoch's weights are the model, and with
    ``val_fraction=0`` there is no validation at all; an interrupted run resumes to the
    same weights, and a resume may not change the epochs (they set the schedule)."""
    tc = TrainConfig(epochs=4, patience=1, lr=5e-3, schedule="cosine", val_fraction=0.0, seed=2)
    train_idx, val_idx = validation_split(toy, np.arange(len(toy)), tc, seed=2)
    assert len(train_idx) == len(toy) and len(val_idx) == 0
    config = model_config_for(toy, **SMALL)
    whole = fit(toy, train_idx, val_idx, config, tc, tmp_path / "whole", progress=False)
    lrs = [5e-3 * (1 + math.cos(math.pi * e / 4)) / 2 for e in range(4)]
    assert [r["lr"] for r in whole.history] == pytest.approx(lrs)
    assert whole.best_epoch == 3 and "val_loss" not in whole.history[-1]
    last = _weights(tmp_path / "whole" / "checkpoint" / "model.safetensors")
    kept = _weights(tmp_path / "whole" / "model.safetensors")
    for key in kept:
        torch.testing.assert_close(kept[key], last[key], rtol=0, atol=0, msg=key)
    accuracy = (predict_indices(whole.model, toy, train_idx).argmax(1) == toy.labels).mean()
    assert accuracy > 0.5  # it learnt (5 balanced classes: chance is 0.2)
    parts, save = tmp_path / "parts", train_module._save_checkpoint

    def save_then_stop(folder, model, optimizer, best, state, average):
        save(folder, model, optimizer, best, state, average)
        if state["epoch"] == 1:
            raise KeyboardInterrupt  # stopped after 2 of 4 epochs

    monkeypatch.setattr(train_module, "_save_checkpoint", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
        fit(toy, train_idx, val_idx, config, tc, parts, progress=False)
    monkeypatch.setattr(train_module, "_save_checkpoint", save)
    with pytest.raises(ValueError, match="another train_config"):  # the epochs set the rates
        fit(toy, train_idx, val_idx, config, replace(tc, epochs=6), parts, resume=True,
            progress=False)  # fmt: skip
    resumed = fit(toy, train_idx, val_idx, config, tc, parts, resume=True, progress=False)
    assert [r["lr"] for r in resumed.history] == pytest.approx(lrs)
    again = _weights(parts / "model.safetensors")
    for key in kept:
        torch.testing.assert_close(again[key], kept[key], rtol=0, atol=1e-6, msg=key)
    with pytest.raises(ValueError, match="need training and validation samples"):
        fit(toy, train_idx, val_idx, config, TrainConfig(epochs=1), tmp_path / "p", progress=False)


def _weights(path):
    return {k: v for k, v in load_file(path).items()}


def test_resume_continues_from_the_saved_epoch_and_matches_one_run(toy, tmp_path) -> None:
    train_idx, val_idx = grouped_holdout(toy.labels, toy.groups, 0.2, seed=1)
    config = model_config_for(toy, **SMALL)
    # mirrored samples and the weights' average replay too
    tc = TrainConfig(epochs=3, patience=10, seed=1, mirror=0.5, ema=0.9)
    whole = fit(toy, train_idx, val_idx, config, tc, tmp_path / "whole", progress=False)
    first = fit(
        toy,
        train_idx,
        val_idx,
        config,
        TrainConfig(epochs=1, patience=10, seed=1, mirror=0.5, ema=0.9),
        tmp_path / "parts",
        progress=False,
    )
    assert [r["epoch"] for r in first.history] == [0]
    with pytest.raises(FileExistsError, match="pass --resume"):
        fit(toy, train_idx, val_idx, config, tc, tmp_path / "parts", progress=False)
    with pytest.raises(ValueError, match="another val"):
        fit(
            toy,
            train_idx,
            val_idx[:-1],
            config,
            tc,
            tmp_path / "parts",
            resume=True,
            progress=False,
        )
    resumed = fit(
        toy, train_idx, val_idx, config, tc, tmp_path / "parts", resume=True, progress=False
    )
    assert [r["epoch"] for r in resumed.history] == [0, 1, 2]
    state = json.loads((tmp_path / "parts" / "checkpoint" / "state.json").read_text())
    assert state["epoch"] == 2
    a = _weights(tmp_path / "whole" / "checkpoint" / "model.safetensors")
    b = _weights(tmp_path / "parts" / "checkpoint" / "model.safetensors")
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=1e-6, msg=key)
    assert [r["val_loss"] for r in whole.history] == pytest.approx(
        [r["val_loss"] for r in resumed.history], abs=1e-5
    )


def test_resume_reads_a_checkpoint_made_before_newer_settings(toy, tmp_path) -> None:
    """A checkpoint whose identity lacks settings added since (as ``ema``, ``mirror``,
    ``stem_channels``) resumes as if they had their defaults, and only then."""
    train_idx, val_idx = grouped_holdout(toy.labels, toy.groups, 0.2, seed=0)
    config = model_config_for(toy, **SMALL)
    fit(toy, train_idx, val_idx, config, TrainConfig(epochs=1), tmp_path, progress=False)
    path = tmp_path / "checkpoint" / "state.json"
    state = json.loads(path.read_text())
    for key in ("ema", "mirror"):
        del state["identity"]["train_config"][key]
    for key in ("keyframe_deltas", "norm_first", "stem_channels"):
        del state["identity"]["model_config"][key]
    path.write_text(json.dumps(state))
    again = fit(toy, train_idx, val_idx, config, TrainConfig(epochs=2), tmp_path, resume=True,
                progress=False)  # fmt: skip
    assert [r["epoch"] for r in again.history] == [0, 1]
    with pytest.raises(ValueError, match="another train_config"):
        fit(toy, train_idx, val_idx, config, TrainConfig(epochs=3, mirror=0.5), tmp_path,
            resume=True, progress=False)  # fmt: skip


def test_checkpoint_round_trip_gives_identical_logits(toy, tmp_path) -> None:
    train_idx, val_idx = grouped_holdout(toy.labels, toy.groups, 0.2, seed=0)
    result = fit(
        toy,
        train_idx,
        val_idx,
        model_config_for(toy, **SMALL),
        TrainConfig(epochs=1),
        tmp_path,
        progress=False,
    )
    loaded = ComplexityNet.from_pretrained(tmp_path / "model.safetensors")
    heat, dyn, _ = toy.batch(val_idx[:8])
    heat, dyn = torch.from_numpy(heat), torch.from_numpy(dyn)
    with torch.no_grad():
        torch.testing.assert_close(loaded(heat, dyn)[0], result.model(heat, dyn)[0], rtol=0, atol=0)
    meta = json.loads((tmp_path / "model.json").read_text())
    assert meta["best_epoch"] == 0 and meta["train_config"]["epochs"] == 1


def test_command_line_writes_its_outputs(toy, tmp_path, capsys) -> None:
    cfg = tmp_path / "small.json"
    cfg.write_text(json.dumps(SMALL))
    out = tmp_path / "out"
    args = ["--data", str(toy.root), "--out", str(out), "--model-config", str(cfg), "--epochs", "2"]
    main(args)
    for name in (
        "model.safetensors",
        "model.json",
        "history.json",
        "val_report.json",
        "val_report.md",
        "val_report_confusion.png",
    ):
        assert (out / name).is_file(), name
    assert list((out / "tb").glob("events.out.tfevents.*"))
    report = json.loads((out / "val_report.json").read_text())
    assert np.asarray(report["confusion"]).sum() > 0
    assert f"wrote {out}" in capsys.readouterr().out
    main([*args, "--resume", "--epochs", "3"])  # extends the run by one epoch
    assert len(json.loads((out / "history.json").read_text())) == 3
    with pytest.raises(SystemExit):
        main(["--data", str(toy.root), "--out", str(out), "--class-weighting", "bogus"])
    with pytest.raises(SystemExit):  # plateaus need validation: a usage error, named
        main(["--data", str(toy.root), "--out", str(out), "--val-fraction", "0"])
    assert "val_fraction must be in (0, 0.5) with schedule 'plateau'" in capsys.readouterr().err
    # a saved model's .json as --model-config trains its config again
    like = tmp_path / "like"
    main(["--data", str(toy.root), "--out", str(like), "--model-config", str(out / "model.json"),
          "--epochs", "1"])  # fmt: skip
    config = json.loads((out / "model.json").read_text())["config"]
    assert json.loads((like / "model.json").read_text())["config"] == config
    assert "heatmap_size" not in model_overrides(out / "model.json")  # the store's shapes
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"bad\.json: expected a JSON object"):
        model_overrides(bad)


def test_bf16_autocast_trains_close_to_float32(toy, tmp_path) -> None:
    train_idx, val_idx = grouped_holdout(toy.labels, toy.groups, 0.2, seed=0)
    config = model_config_for(toy, **SMALL)
    runs = [
        fit(
            toy,
            train_idx,
            val_idx,
            config,
            TrainConfig(epochs=1, bf16=bf16),
            tmp_path / str(bf16),
            progress=False,
        ).history[0]
        for bf16 in (False, True)
    ]
    assert runs[1]["train_loss"] == pytest.approx(runs[0]["train_loss"], rel=0.05)


def test_init_starts_from_saved_weights_and_takes_their_config(toy, tmp_path, capsys) -> None:
    cfg = tmp_path / "small.json"
    cfg.write_text(json.dumps(SMALL))
    base = ["--data", str(toy.root), "--epochs", "1", "--schedule", "cosine"]
    main([*base, "--out", str(tmp_path / "first"), "--model-config", str(cfg)])
    saved = tmp_path / "first" / "model.safetensors"
    # a learning rate too small to move them: the weights stay the saved ones
    tuned = tmp_path / "tuned"
    main([*base, "--out", str(tuned), "--init", str(saved), "--lr", "1e-12", "--seed", "3"])
    before, after = _weights(saved), _weights(tuned / "model.safetensors")
    assert before.keys() == after.keys()
    for name in before:
        torch.testing.assert_close(after[name], before[name], atol=1e-6, rtol=0, msg=name)
    config = json.loads((tuned / "model.json").read_text())["config"]
    assert config == json.loads((tmp_path / "first" / "model.json").read_text())["config"]
    fresh = tmp_path / "fresh"  # the same run from random weights ends elsewhere
    main([*base, "--out", str(fresh), "--model-config", str(cfg), "--lr", "1e-12", "--seed", "3"])
    assert any(
        not torch.allclose(_weights(fresh / "model.safetensors")[k], before[k]) for k in before
    )


def test_init_with_other_shapes_or_flags_is_a_usage_error(toy, tmp_path, capsys) -> None:
    base = ["--data", str(toy.root), "--out", str(tmp_path / "out"), "--epochs", "1"]
    with pytest.raises(SystemExit) as caught:  # a bare name: the shipped weights, 72x128
        main([*base, "--init", "complexity-sim"])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "--init complexity-sim" in err
    assert "heatmap_size (72, 128) (store: (16, 32))" in err
    with pytest.raises(SystemExit):
        main([*base, "--init", "no-such-weights"])
    assert "no-such-weights.safetensors is missing" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*base, "--init", "complexity-sim", "--branches", "camera"])
    assert "drop --model-config and --branches" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def half_without_dynamics(tmp_path_factory):
    """A toy store of 20 videos, the odd ones' samples without dynamics (zeros, "none")."""
    path = tmp_path_factory.mktemp("nodyn") / "store"
    writer = SampleWriter(path, SPEC)
    rng = np.random.default_rng(0)
    for v in range(20):
        samples = []
        for k in range(6):
            s = toy_sample(int(rng.integers(0, 5)), f"v{v:02d}", SPEC, rng)
            if v % 2:
                s = Sample(s.heatmaps, np.zeros_like(s.dynamics), s.label, s.group,
                           {**s.meta, "dynamics_source": "none", "start_s": 4.0 * k})  # fmt: skip
            samples.append(s)
        writer.write_shard(f"v{v:02d}", samples)
    return SampleStore(path)


def test_statistics_and_fallback_leave_samples_without_dynamics_out(half_without_dynamics):
    store = half_without_dynamics
    real = np.flatnonzero(store.has_dynamics)
    everything = np.arange(len(store))
    _, _, dyn_mean, dyn_std = input_statistics(store, everything)
    _, dyn, _ = store.batch(real)
    np.testing.assert_allclose(dyn_mean, dyn.reshape(-1, 4).mean(0), rtol=1e-5)
    np.testing.assert_allclose(dyn_std, dyn.reshape(-1, 4).std(0), rtol=1e-4)
    assert dyn_mean[1] > 1.0  # a speed, not the zeros of the samples without
    model = ComplexityNet(model_config_for(store, **SMALL)).eval()
    model.set_normalization(0.1, 1.0, dyn_mean, dyn_std)
    missing = np.flatnonzero(~store.has_dynamics)[:3]
    heat, _, _ = store.batch(missing)
    stand_in = np.broadcast_to(dyn_mean.astype(np.float32), (3, 40, 4))
    np.testing.assert_allclose(
        predict_indices(model, store, missing), model.predict(heat, stand_in), atol=1e-6
    )


def test_the_weights_say_what_they_were_trained_on(half_without_dynamics, tmp_path, capsys):
    store = half_without_dynamics
    cfg = tmp_path / "small.json"
    cfg.write_text(json.dumps(SMALL))
    out = tmp_path / "out"
    main(["--data", str(store.root), "--out", str(out), "--model-config", str(cfg),
          "--epochs", "1", "--schedule", "cosine", "--val-fraction", "0"])  # fmt: skip
    assert "dynamics: 60 of 120 samples have real dynamics (synthetic 60); 60 without" in (
        capsys.readouterr().out
    )
    meta = json.loads((out / "model.json").read_text())
    data = meta["training_data"]
    assert data["store"] == str(store.root.resolve()) and data["segments"] == 120
    assert data["videos"] == 20 and data["base_weights"] is None
    assert data["dynamics_sources"] == {"none": 60, "synthetic": 60}
    assert meta["trained_on"].startswith(f"120 segments of 20 videos in {store.root.resolve()}")
    assert meta["trained_on"].endswith("from random weights")
    reach = meta["reach"]
    assert reach["segments"] == 120 and set(reach["classes"]) <= {"car", "person", "truck"}
    assert len(reach["feature_mean"]) == SMALL["branch_dim"]


def test_withheld_dynamics_train_as_videos_without(toy, tmp_path, capsys) -> None:
    from envcomplex.train import withhold_dynamics

    view = withhold_dynamics(toy, np.arange(len(toy)), 0.5, seed=0)
    gone = sorted(set(toy.groups[~view.has_dynamics].tolist()))
    assert len(gone) == 15 and toy.has_dynamics.all()  # the store itself is untouched
    assert set(view.dynamics_sources[~view.has_dynamics]) == {"none"}
    again = withhold_dynamics(view, np.arange(len(toy)), 0.5, seed=0)
    assert (again.has_dynamics == view.has_dynamics).all()  # the same seeded videos
    cfg = tmp_path / "small.json"
    cfg.write_text(json.dumps(SMALL))
    main(["--data", str(toy.root), "--out", str(tmp_path / "out"), "--model-config", str(cfg),
          "--epochs", "1", "--schedule", "cosine", "--val-fraction", "0",
          "--withhold-dynamics", "0.5"])  # fmt: skip
    assert "150 of 300 samples have real dynamics" in capsys.readouterr().out
    meta = json.loads((tmp_path / "out" / "model.json").read_text())
    assert meta["train_config"]["withhold_dynamics"] == 0.5
    assert meta["training_data"]["dynamics_sources"]["none"] == 150


def test_init_fine_tunes_by_default_and_a_given_flag_wins() -> None:
    parser = train_module.build_parser()
    base = ["--data", "d", "--out", "o"]
    plain = train_module.train_config_from_args(parser.parse_args(base))
    assert plain == TrainConfig()  # from random weights: TrainConfig's defaults
    tuned = train_module.train_config_from_args(parser.parse_args([*base, "--init", "w"]))
    assert {k: getattr(tuned, k) for k in train_module.FINE_TUNE} == train_module.FINE_TUNE
    assert tuned.batch_size == TrainConfig().batch_size  # what FINE_TUNE leaves alone
    given = parser.parse_args([*base, "--init", "w", "--lr", "1e-5", "--val-fraction", "0.2"])
    given = train_module.train_config_from_args(given)
    assert (given.lr, given.val_fraction, given.epochs) == (1e-5, 0.2, 12)


def test_min_steps_repeats_few_samples_within_an_epoch(toy, tmp_path) -> None:
    """Eight samples, batch 4, two epochs: ``min_steps`` 12 shows each sample three times
    an epoch (6 steps an epoch), and the loss of those steps is what the history holds."""
    config = TrainConfig(epochs=2, batch_size=4, schedule="cosine", val_fraction=0.0,
                         min_steps=12)  # fmt: skip
    assert config.repeats_for(8) == 3 and TrainConfig().repeats_for(8) == 1
    with pytest.raises(ValueError, match="min_steps must be an int >= 0"):
        TrainConfig(min_steps=-1)
    seen = []
    real = train_module.iterate_batches

    def counting(store, order, *args, **kwargs):
        seen.append(len(order))
        return real(store, order, *args, **kwargs)

    model_config = train_module.model_config_for(toy, **SMALL)
    idx = np.arange(8)
    try:
        train_module.iterate_batches = counting
        train_module.fit(toy, idx, np.zeros(0, np.int64), model_config, config, tmp_path,
                         progress=False)  # fmt: skip
    finally:
        train_module.iterate_batches = real
    assert seen[:2] == [24, 24]
