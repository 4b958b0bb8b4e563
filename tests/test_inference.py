"""NumpyComplexityNet computes what the torch modules compute; IncrementalEncoder, running on it,
what ComplexityNet.predict gives on the full window."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_model import OPTIONS, SMALL, inputs, make_net  # the model tests' sizes and inputs

from envcomplex.inference import IncrementalEncoder, NumpyComplexityNet
from envcomplex.model import ComplexityConfig, ComplexityNet

pytestmark = pytest.mark.usefixtures("one_thread")


def random_net(seed: int, **overrides) -> ComplexityNet:
    """A network whose every weight, norm gain and position is far from its init (std 0.5),
    so that a layer computed wrongly shows in the output."""
    torch.manual_seed(seed)
    net = ComplexityNet(ComplexityConfig(**{**SMALL, **overrides})).eval()
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(0.0, 0.5)
    net.set_normalization(2.0, 1.5, [0.5, 20.0, -0.2, 0.01], [1.0, 3.0, 0.7, 0.05])
    return net


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"norm_first": True},
        {"n_heads": 2, "head_dim": 8},
        {"keyframe_deltas": True, "norm_first": True},
        {"dynamics_layers": 1, "camera_layers": 3},
        {"branches": "camera", "keyframe_deltas": True},
        {"branches": "dynamics"},
        {"dynamics_steps": 30, "dynamics_conv_channels": 5},
    ],
)
def test_numpy_transformers_equal_the_torch_modules(options) -> None:
    net = random_net(seed=len(str(options)), **options)
    config = net.config
    g = torch.Generator().manual_seed(1)
    tokens = torch.randn(3, config.n_keyframes, config.d_model, generator=g)
    dyn = torch.randn(3, config.dynamics_steps, 4, generator=g) * 2 + torch.tensor([0, 20, 0, 0])
    fast = NumpyComplexityNet(net)
    with torch.inference_mode():
        camera = net.camera.encode_tokens(tokens) if net.camera is not None else None
        dynamics = net.dynamics(dyn) if net.dynamics is not None else None
        want = net.fuse(camera, dynamics).softmax(-1).numpy()
    got = fast.classify(tokens.numpy() if camera is not None else None, dyn.numpy())
    assert got.dtype == np.float32 and got.shape == (3, 5)
    assert want.max() < 0.999  # the weights make a non-trivial prediction to compare
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6)
    if camera is not None:  # each branch on its own, unbatched too
        np.testing.assert_allclose(
            fast.encode_camera(tokens[0].numpy()), camera[0].numpy(), rtol=1e-4, atol=1e-5
        )
    if dynamics is not None:
        np.testing.assert_allclose(
            fast.encode_dynamics(dyn[0].numpy()), dynamics[0].numpy(), rtol=1e-4, atol=1e-5
        )


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"stem_channels": 4},
        {"input_pool": 2, "output_pool": 2, "stem_channels": 3, "branch_channels": 2},
        {"heatmap_size": (24, 40), "input_pool": 8, "stem_channels": 2},
    ],
)
def test_numpy_frame_tokens_equal_the_spatial_cnn(options) -> None:
    net = random_net(seed=3, **options)
    h, w = net.config.heatmap_size
    heat = 5 * torch.rand(4, h, w, generator=torch.Generator().manual_seed(2))
    with torch.inference_mode():
        want = net.camera.frame_tokens(heat).numpy()
    got = NumpyComplexityNet(net).frame_tokens(heat.numpy())
    assert got.shape == (4, net.config.d_model) and got.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4 * np.abs(want).max())


def test_frame_tokens_need_a_camera_branch() -> None:
    fast = NumpyComplexityNet(random_net(seed=0, branches="dynamics"))
    with pytest.raises(ValueError, match="no camera branch"):
        fast.frame_tokens(np.zeros((1, 16, 32), np.float32))


def test_the_weights_are_copied_when_built() -> None:
    net = random_net(seed=0)
    fast = NumpyComplexityNet(net)
    tokens = np.ones((12, net.config.d_model), np.float32)
    dyn = np.zeros((40, 4), np.float32)
    before = fast.classify(tokens, dyn)
    with torch.no_grad():
        net.head[3].bias.add_(5.0 * torch.arange(5.0))
    np.testing.assert_array_equal(fast.classify(tokens, dyn), before)
    assert not np.allclose(NumpyComplexityNet(net).classify(tokens, dyn), before)


@pytest.mark.parametrize(
    "branches, options",
    [("both", {}), ("camera", {}), ("camera", {"keyframe_deltas": True}), ("both", OPTIONS)],
)
def test_incremental_encoder_equals_the_full_window(branches, options) -> None:
    """Also with keyframe deltas: the oldest token of a window has no change, whatever
    keyframe came before it in the stream."""
    net = make_net(seed=1, branches=branches, **options)
    net.set_normalization(2.0, 1.5, [0.0, 20.0, 0.0, 0.0], [1.0, 2.0, 1.0, 1.0])
    heat, dyn = inputs(1, seed=5)
    frames = torch.cat([heat[0], 5 * torch.rand(6, 16, 32)])  # 18 keyframes in a row
    encoder = IncrementalEncoder(net)
    for t in range(len(frames)):
        window_dyn = dyn[0] + t  # the latest 4 s of dynamics at each step
        got = encoder.push(frames[t].numpy(), window_dyn.numpy())
        if t < 11:
            assert got is None and not encoder.ready
            continue
        want = net.predict(frames[t - 11 : t + 1].numpy(), window_dyn.numpy())
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    encoder.reset()
    assert encoder.push(frames[0], dyn[0]) is None


@pytest.mark.parametrize("pad", [False, True])
def test_extend_equals_one_add_per_keyframe(pad) -> None:
    net = make_net(seed=3)
    heat, dyn = inputs(1, seed=9)
    frames = torch.cat([heat[0], 5 * torch.rand(6, 16, 32)]).numpy()  # 18 keyframes
    one, batched = IncrementalEncoder(net, pad), IncrementalEncoder(net, pad)
    for start, stop in [(0, 1), (1, 3), (3, 6), (6, 20)]:  # chunks as policy steps give them
        for frame in frames[start:stop]:
            one.add(frame)
        batched.extend(frames[start:stop])
        assert batched.n_seen == one.n_seen and batched.ready == one.ready
        if one.ready:
            np.testing.assert_allclose(
                batched.classify(dyn[0]), one.classify(dyn[0]), rtol=1e-5, atol=1e-6
            )
    with pytest.raises(ValueError, match="heatmaps must be"):
        batched.extend(frames[0])


@pytest.mark.parametrize("options", [{}, OPTIONS])
def test_incremental_encoder_padding_and_batches(options) -> None:
    net = make_net(seed=2, **options)
    heat, dyn = inputs(2, seed=7)
    padded = IncrementalEncoder(net, pad_with_first=True)
    first = padded.push(heat[:, 0], dyn)  # (B, H, W) keyframes of two streams
    want = net.predict(heat[:, :1].repeat(1, 12, 1, 1), dyn)
    np.testing.assert_allclose(first, want, rtol=1e-5, atol=1e-6)
    for t in range(1, 12):
        out = padded.push(heat[:, t], dyn)
    np.testing.assert_allclose(out, net.predict(heat, dyn), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="heatmap must be"):
        padded.push(np.zeros((8, 8), np.float32), dyn[0])
