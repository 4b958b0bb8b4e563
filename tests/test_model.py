"""Tests of envcomplex.model: shapes, gradients, the paper's pieces, saving."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from envcomplex import model as model_module
from envcomplex.model import (
    Attention,
    ComplexityConfig,
    ComplexityNet,
    InceptionResidual,
)

SMALL = dict(
    heatmap_size=(16, 32),
    head_dim=16,
    camera_layers=2,
    dynamics_layers=2,
    mlp_hidden=32,
    branch_dim=24,
    dynamics_conv_channels=8,
)


pytestmark = pytest.mark.usefixtures("one_thread")


def make_net(seed: int = 0, **overrides) -> ComplexityNet:
    torch.manual_seed(seed)
    return ComplexityNet(ComplexityConfig(**{**SMALL, **overrides}))


def inputs(batch: int, seed: int = 0, size=(16, 32)) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    heat = 5 * torch.rand(batch, 12, *size, generator=g)
    dyn = torch.randn(batch, 40, 4, generator=g) + torch.tensor([0.0, 20.0, 0.0, 0.0])
    return heat, dyn


def test_defaults_follow_the_paper() -> None:
    c = ComplexityConfig()
    assert (c.n_keyframes, c.camera_layers, c.branch_dim, c.n_classes) == (12, 6, 200, 5)
    assert c.spatial_size == (18, 32) and c.head_dim**-0.5 == 1 / 8
    net = ComplexityNet(c)
    assert len(net.camera.temporal.blocks) == 6
    linears = [m for m in net.camera.temporal.blocks[0].mlp.net if isinstance(m, torch.nn.Linear)]
    assert len(linears) == 3  # the 3-layer MLP feed-forward
    assert net.camera.temporal.blocks[-1].mlp.net[-2].out_features == 200


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"branches": "lidar"}, "branches must be one of"),
        ({"camera_layers": 0}, "camera_layers must be an int >= 1"),
        ({"heatmap_size": (70, 128)}, "divisible by input_pool"),
        ({"dropout": 1.0}, "dropout must be in"),
        ({"stem_channels": -1}, "stem_channels must be an int >= 0"),
    ],
)
def test_config_rejects_bad_values(change, message) -> None:
    with pytest.raises(ValueError, match=message):
        ComplexityConfig(**change)


def test_config_dict_round_trip_rejects_unknown_keys() -> None:
    c = ComplexityConfig(**SMALL)
    assert ComplexityConfig.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    with pytest.raises(ValueError, match="unknown ComplexityConfig key.*vehicle_count"):
        ComplexityConfig.from_dict({"vehicle_count": 3})


# the options beyond the paper: keyframe deltas, pre-norm layers, a patch stem
OPTIONS = {"keyframe_deltas": True, "norm_first": True, "stem_channels": 2}


@pytest.mark.parametrize(
    "branches, options",
    [("both", {}), ("camera", {}), ("dynamics", {}), ("both", {"keyframe_deltas": True})]
    + [("both", OPTIONS)],
)
def test_shapes_and_gradients_reach_every_parameter(branches, options) -> None:
    net = make_net(branches=branches, **options)
    deltas = options.get("keyframe_deltas", False)
    assert (net.camera is not None and net.camera.motion is not None) == deltas
    heat, dyn = inputs(3)
    logits, loss = net(heat, dyn, targets=torch.tensor([0, 2, 4]))
    assert logits.shape == (3, 5) and loss.shape == ()
    loss.backward()
    for name, p in net.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name
    assert (net.camera is None) == (branches == "dynamics")
    assert (net.dynamics is None) == (branches == "camera")


def test_ablated_branch_ignores_its_input() -> None:
    heat, dyn = inputs(2)
    camera_only, dynamics_only = (
        make_net(branches="camera").eval(),
        make_net(branches="dynamics").eval(),
    )
    torch.testing.assert_close(camera_only(heat, dyn)[0], camera_only(heat, dyn * 3)[0])
    torch.testing.assert_close(dynamics_only(heat, dyn)[0], dynamics_only(heat * 3, dyn)[0])
    both = make_net().eval()
    assert not torch.allclose(both(heat, dyn)[0], both(heat, dyn * 3)[0])
    assert not torch.allclose(both(heat, dyn)[0], both(heat * 3, dyn)[0])


def test_stem_is_a_strided_patch_convolution() -> None:
    """The stem's linear map of each 4x4 patch is a 4x4 convolution of stride 4."""
    net = make_net(stem_channels=3, heatmap_size=(16, 32))
    frames = torch.rand(2, 16, 32)
    captured = {}
    net.camera.inception.register_forward_hook(lambda m, args, out: captured.update(p=args[1]))
    net.camera.frame_tokens(frames)
    stem = net.camera.stem
    weight = stem.weight.view(3, 1, 4, 4)
    want = F.relu(F.conv2d(net.camera.normalize(frames).unsqueeze(1), weight, stem.bias, stride=4))
    torch.testing.assert_close(captured["p"], want)


def test_masked_convolution_equals_four_parallel_convolutions() -> None:
    torch.manual_seed(0)
    block = InceptionResidual(ComplexityConfig(branch_channels=2))
    x = torch.randn(3, 1, 18, 32)
    w, b = block.conv.weight * block.mask, block.conv.bias
    parts = []
    for g, (kh, kw) in enumerate([(3, 1), (1, 3), (3, 3), (5, 5)]):
        top, left = (5 - kh) // 2, (5 - kw) // 2
        kernel = w[2 * g : 2 * g + 2, :, top : top + kh, left : left + kw]
        assert torch.count_nonzero(w[2 * g : 2 * g + 2]) == torch.count_nonzero(kernel)
        parts.append(F.conv2d(x, kernel, b[2 * g : 2 * g + 2], padding=(kh // 2, kw // 2)))
    want = x + block.merge(F.relu(torch.cat(parts, 1)))
    torch.testing.assert_close(block(x), want, rtol=1e-5, atol=1e-5)


def test_attention_is_eq1_scaled_by_one_eighth() -> None:
    torch.manual_seed(0)
    attn = Attention(ComplexityConfig())
    x = torch.randn(2, 12, 64)
    q, k, v = attn.qkv(x).chunk(3, dim=-1)
    want = attn.out(torch.softmax(q @ k.transpose(1, 2) / 8, dim=-1) @ v)
    torch.testing.assert_close(attn(x), want, rtol=1e-5, atol=1e-5)


def test_normalisation_is_applied_inside_the_model() -> None:
    heat, dyn = inputs(2)
    plain, normalised = make_net().eval(), make_net().eval()
    dyn_mean, dyn_std = np.array([0.1, 20.0, -0.2, 0.01]), np.array([1.0, 5.0, 0.5, 0.1])
    normalised.set_normalization(2.0, 3.0, dyn_mean, dyn_std)
    want = plain(
        (heat - 2.0) / 3.0,
        (dyn - torch.tensor(dyn_mean, dtype=torch.float32))
        / torch.tensor(dyn_std, dtype=torch.float32),
    )[0]
    torch.testing.assert_close(normalised(heat, dyn)[0], want, rtol=1e-4, atol=1e-5)
    normalised.set_normalization(0.0, 0.0, np.zeros(4), np.zeros(4))  # constant inputs
    assert torch.isfinite(normalised(heat, dyn)[0]).all()
    with pytest.raises(ValueError, match="dynamics mean must be 4 finite values"):
        normalised.set_normalization(0.0, 1.0, [np.nan, 0, 0, 0], np.ones(4))


def test_bad_input_shapes_are_named() -> None:
    net = make_net()
    heat, dyn = inputs(2)
    with pytest.raises(
        ValueError, match=r"heatmaps must be \(B, 12, 16, 32\), got \(2, 12, 16, 30\)"
    ):
        net(heat[..., :30], dyn)
    with pytest.raises(ValueError, match=r"dynamics must be \(B, 40, 4\)"):
        net(heat, dyn[:, :39])
    with pytest.raises(ValueError, match="batch sizes differ"):
        net(heat, dyn[:1])
    with pytest.raises(TypeError, match="numpy array or a torch tensor"):
        net.predict([[0.0]], dyn)


def test_predict_gives_probabilities_batched_and_single() -> None:
    net = make_net()
    heat, dyn = inputs(3)
    probs = net.predict(heat.numpy(), dyn.numpy())
    assert probs.shape == (3, 5)
    np.testing.assert_allclose(probs.sum(1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(
        net.predict(heat[1].numpy(), dyn[1].numpy()), probs[1], rtol=1e-5, atol=1e-6
    )
    assert net.training  # predict restores the mode


def test_save_and_from_pretrained_round_trip(tmp_path, monkeypatch) -> None:
    net = make_net(seed=3).eval()
    net.set_normalization(1.5, 2.5, [0.0, 10.0, 0.0, 0.0], [1.0, 4.0, 1.0, 0.1])
    heat, dyn = inputs(2)
    path = net.save_pretrained(tmp_path / "tiny.safetensors", extra={"note": "test"})
    assert json.loads(path.with_suffix(".json").read_text())["note"] == "test"
    loaded = ComplexityNet.from_pretrained(path)
    assert not loaded.training and loaded.config == net.config
    torch.testing.assert_close(loaded(heat, dyn)[0], net(heat, dyn)[0], rtol=0, atol=0)
    monkeypatch.setattr(model_module, "WEIGHTS_DIR", tmp_path)
    by_name = ComplexityNet.from_pretrained("tiny")
    torch.testing.assert_close(by_name(heat, dyn)[0], net(heat, dyn)[0], rtol=0, atol=0)


def test_from_pretrained_errors_name_the_file(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="nothing.safetensors is missing"):
        ComplexityNet.from_pretrained(tmp_path / "nothing.safetensors")
    path = make_net().save_pretrained(tmp_path / "a.safetensors")
    config = json.loads(path.with_suffix(".json").read_text())
    config["config"]["branch_dim"] = 8
    path.with_suffix(".json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match="does not match its config"):
        ComplexityNet.from_pretrained(path)
    path.write_bytes(b"not safetensors")
    with pytest.raises(ValueError, match="not a readable safetensors file"):
        ComplexityNet.from_pretrained(path)
    with pytest.raises(ValueError, match=r"must end in \.safetensors"):
        make_net().save_pretrained(tmp_path / "a.pt")
