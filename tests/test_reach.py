"""Tests of envcomplex.reach: a classifier's training segments, and segments outside them."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from envcomplex.classifier import Classifier, fallback_dynamics
from envcomplex.data import StoreSpec
from envcomplex.data.toy import make_toy_store
from envcomplex.inference import NumpyComplexityNet
from envcomplex.model import ComplexityNet
from envcomplex.reach import Reach, heat_stats, main, measure
from envcomplex.train import input_statistics, model_config_for

SPEC = StoreSpec(heatmap_shape=(12, 16, 32))
SMALL = dict(head_dim=16, camera_layers=1, dynamics_layers=1, mlp_hidden=16, branch_dim=24,
             dynamics_conv_channels=8)  # fmt: skip


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    path = tmp_path_factory.mktemp("toy") / "store"
    return make_toy_store(path, 40, 10, spec=SPEC, seed=0)


@pytest.fixture(scope="module")
def weights(toy, tmp_path_factory):
    """An untrained network with the toy store's statistics, saved as weights."""
    model = ComplexityNet(model_config_for(toy, **SMALL)).eval()
    model.set_normalization(*input_statistics(toy, np.arange(len(toy))))
    path = tmp_path_factory.mktemp("weights") / "toy.safetensors"
    model.save_pretrained(path, extra={"trained_on": "toy"})
    return path


def test_heat_stats() -> None:
    heat = np.zeros((2, 12, 4, 4))
    heat[0, 0] = 1.0  # one keyframe with 16 units of heat: mean mass 16 / 12
    heat[1, 3, 2, 2] = 7.0
    mass, peak = heat_stats(heat)
    np.testing.assert_allclose(mass, [16 / 12, 7 / 12])
    np.testing.assert_allclose(peak, [1.0, 7.0])


def test_training_segments_lie_within_and_others_do_not(toy, weights) -> None:
    classifier = Classifier.load(weights)
    everything = np.arange(len(toy))
    reach = measure(classifier.network, toy, everything, fallback_dynamics(classifier.model))
    assert reach.segments == len(toy) and set(reach.classes) == {"car", "person", "truck"}
    flagged = 0
    for i in everything:
        s = toy[int(i)]
        probs, features = classifier.assess(s.heatmaps, s.dynamics)
        mass, peak = heat_stats(s.heatmaps)
        reasons = reach.check(s.meta["boxes"], float(mass), float(peak), features)
        assert not any("never seen" in r or "heat" in r for r in reasons)
        flagged += bool(reasons)
    assert flagged <= 0.005 * len(toy) + 1  # the distance limit is the 99.5th percentile
    s = toy[0]
    mass, peak = heat_stats(s.heatmaps * 40)
    far = reach.feature_mean + 5 * reach.feature_std  # a z-score of 5 in every unit
    reasons = reach.check({"bus": 3, "car": 2}, float(mass), float(peak), far)
    assert reasons[0] == "classes never seen: bus"
    assert reasons[1].startswith("heat mass") and reasons[2].startswith("heat peak")
    assert reasons[3] == (
        f"feature distance 5.00 > {reach.distance_limit:.2f} (training 99.5th percentile)"
    )
    assert reach.check({"car": 1}, 0.0, 0.0, reach.feature_mean) == []
    # heat where the training keyframes never had it: farther than most training segments
    column = np.zeros_like(s.heatmaps) + (np.arange(32) == 3) * 5.0
    _, features = classifier.assess(column.astype(np.float32), s.dynamics)
    assert float(reach.distance(features)) > reach.distance_median


def test_json_round_trip_and_malformed_entries(toy, weights) -> None:
    classifier = Classifier.load(weights)
    reach = measure(classifier.network, toy, np.arange(50), None)
    again = Reach.from_json(json.loads(json.dumps(reach.to_json())), "here")
    assert again.segments == 50 and again.classes == reach.classes
    np.testing.assert_allclose(again.feature_std, reach.feature_std, rtol=1e-5)
    assert abs(again.distance_limit - reach.distance_limit) < 1e-9
    with pytest.raises(ValueError, match="here: malformed 'reach' entry"):
        Reach.from_json({"segments": 3}, "here")


def test_the_command_writes_the_reach_into_the_weights_json(toy, weights, tmp_path, capsys):
    copy = tmp_path / "w.safetensors"
    shutil.copy(weights, copy)
    shutil.copy(weights.with_suffix(".json"), copy.with_suffix(".json"))
    assert Classifier.load(copy).reach is None
    assert main(["--classifier", str(copy), "--data", str(toy.root)]) == 0
    assert f"{len(toy)} training segments; classes car, person, truck" in capsys.readouterr().out
    meta = json.loads(copy.with_suffix(".json").read_text())
    assert meta["trained_on"] == "toy" and meta["reach"]["store"] == str(toy.root)
    assert Classifier.load(copy).reach.segments == len(toy)
    assert main(["--classifier", str(copy), "--data", str(tmp_path / "none")]) == 2
    assert "is not a sample store" in capsys.readouterr().err
    assert main(["--classifier", "no-such", "--data", str(toy.root)]) == 2
    assert "no-such.safetensors is missing" in capsys.readouterr().err


def test_numpy_features_give_the_networks_probabilities(toy, weights) -> None:
    classifier = Classifier.load(weights)
    s = toy[3]
    network = NumpyComplexityNet(classifier.model)
    tokens = network.frame_tokens(s.heatmaps)[None]
    features = network.features(tokens, s.dynamics[None])
    assert features.shape == (1, SMALL["branch_dim"])
    np.testing.assert_allclose(
        network.probabilities(features)[0], classifier.model.predict(s.heatmaps, s.dynamics),
        atol=1e-5,
    )  # fmt: skip
