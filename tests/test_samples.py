"""Tests of envcomplex.data.samples: round trip, resume, atomicity and damage reports."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envcomplex.data import Sample, SampleStore, SampleStoreError, SampleWriter, StoreSpec

SPEC = StoreSpec(heatmap_shape=(12, 9, 16), dynamics_shape=(40, 4))


def make_samples(video: str, n: int, seed: int) -> list[Sample]:
    rng = np.random.default_rng(seed)
    return [
        Sample(
            heatmaps=rng.random((12, 9, 16), dtype=np.float32),
            dynamics=rng.standard_normal((40, 4)).astype(np.float32),
            label=int(rng.integers(0, 5)),
            group=video,
            meta={"video": video, "start_s": 4.0 * k, "detector": "none"},
        )
        for k in range(n)
    ]


def test_round_trip(tmp_path) -> None:
    writer = SampleWriter(tmp_path / "store", SPEC, attrs={"source": "test"})
    a, b = make_samples("video-a", 3, 0), make_samples("video-b", 2, 1)
    assert writer.write_shard("video-a", a) == 3
    writer.write_shard("video-b", b)
    store = SampleStore(tmp_path / "store")
    assert len(store) == 5
    assert store.spec == SPEC and store.attrs == {"source": "test"}
    for got, want in zip([store[i] for i in range(5)], a + b):
        np.testing.assert_array_equal(got.heatmaps, want.heatmaps)
        np.testing.assert_array_equal(got.dynamics, want.dynamics)
        assert (got.label, got.group, got.meta) == (want.label, want.group, want.meta)
    assert store[-1].group == "video-b"
    assert store.labels.tolist() == [s.label for s in a + b]
    assert list(store.groups) == ["video-a"] * 3 + ["video-b"] * 2
    heat, dyn, labels = store.batch([4, 0])
    assert heat.shape == (2, 12, 9, 16) and dyn.shape == (2, 40, 4)
    np.testing.assert_array_equal(heat[0], b[1].heatmaps)
    assert labels.tolist() == [b[1].label, a[0].label]
    with pytest.raises(IndexError, match="out of range"):
        store[5]


def test_reopening_resumes_and_replacing_a_shard(tmp_path) -> None:
    SampleWriter(tmp_path, SPEC).write_shard("v1", make_samples("v1", 2, 0))
    writer = SampleWriter(tmp_path, SPEC)
    assert writer.has_shard("v1") and not writer.has_shard("v2")
    writer.write_shard("v2", make_samples("v2", 4, 1))
    writer.write_shard("v1", make_samples("v1", 1, 2))  # replaced, not duplicated
    store = SampleStore(tmp_path)
    assert len(store) == 5 and sorted(store.shard_names) == ["v1", "v2"]


def test_writer_refuses_another_spec_or_a_foreign_folder(tmp_path) -> None:
    SampleWriter(tmp_path / "s", SPEC)
    with pytest.raises(SampleStoreError, match="cannot add"):
        SampleWriter(tmp_path / "s", StoreSpec())
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(SampleStoreError, match="not empty and is not a store"):
        SampleWriter(tmp_path / "other", SPEC)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"heatmaps": np.zeros((12, 8, 16), np.float32)}, "heatmaps shape"),
        ({"dynamics": np.zeros((39, 4), np.float32)}, "dynamics shape"),
        (
            {"dynamics": np.full((40, 4), np.nan, np.float32)},
            "heatmaps or dynamics hold NaN or inf",
        ),
        ({"label": 5}, "label 5 outside 0..4"),
        ({"label": 1.0}, "label must be an int"),
        ({"group": ""}, "group must be a non-empty str"),
        ({"meta": {"x": object()}}, "meta is not JSON-serialisable"),
    ],
)
def test_bad_samples_are_rejected_naming_them(tmp_path, change, message) -> None:
    good = make_samples("v", 2, 0)
    bad = Sample(**{**good[1].__dict__, **change})
    with pytest.raises(SampleStoreError, match=f"shard 'v', sample 1: {message}"):
        SampleWriter(tmp_path, SPEC).write_shard("v", [good[0], bad])
    assert len(SampleStore(tmp_path)) == 0


@pytest.mark.parametrize("name", ["../escape", "a/b", "", ".hidden", "manifest.json"])
def test_bad_shard_names(tmp_path, name) -> None:
    with pytest.raises(SampleStoreError, match="shard name"):
        SampleWriter(tmp_path, SPEC).write_shard(name, make_samples("v", 1, 0))


def test_crash_while_writing_leaves_the_store_as_it_was(tmp_path, monkeypatch) -> None:
    writer = SampleWriter(tmp_path, SPEC)
    writer.write_shard("v1", make_samples("v1", 2, 0))
    calls = {"n": 0}
    real_save = np.save

    def failing_save(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt  # Ctrl-C halfway through a shard
        return real_save(*args, **kwargs)

    monkeypatch.setattr(np, "save", failing_save)
    with pytest.raises(KeyboardInterrupt):
        writer.write_shard("v2", make_samples("v2", 3, 1))
    monkeypatch.undo()
    store = SampleStore(tmp_path)
    store.verify()
    assert store.shard_names == ["v1"] and len(store) == 2
    assert not (tmp_path / "v2").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_truncated_shard_names_the_shard(tmp_path) -> None:
    SampleWriter(tmp_path, SPEC).write_shard("v1", make_samples("v1", 2, 0))
    path = tmp_path / "v1" / "heatmaps.npy"
    path.write_bytes(path.read_bytes()[:1000])
    store = SampleStore(tmp_path)  # the manifest alone is fine
    assert len(store) == 2
    with pytest.raises(SampleStoreError, match=r"shard 'v1': .*heatmaps.npy is damaged"):
        store[0]


def test_missing_shard_names_the_shard(tmp_path) -> None:
    SampleWriter(tmp_path, SPEC).write_shard("v1", make_samples("v1", 2, 0))
    (tmp_path / "v1" / "dynamics.npy").unlink()
    with pytest.raises(SampleStoreError, match=r"shard 'v1': .*dynamics.npy is missing"):
        SampleStore(tmp_path).verify()


def test_shard_of_wrong_shape_names_the_shard(tmp_path) -> None:
    SampleWriter(tmp_path, SPEC).write_shard("v1", make_samples("v1", 2, 0))
    np.save(tmp_path / "v1" / "labels.npy", np.zeros(3, np.int64))
    with pytest.raises(SampleStoreError, match=r"shard 'v1': .*labels.npy holds int64\[3\]"):
        SampleStore(tmp_path).verify()


def test_damaged_or_missing_manifest(tmp_path) -> None:
    with pytest.raises(SampleStoreError, match="manifest.json is missing"):
        SampleStore(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(SampleStoreError, match="manifest.json is damaged"):
        SampleStore(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(SampleStoreError, match="not an envcomplex-samples manifest"):
        SampleStore(tmp_path)


def test_store_spec_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match="dynamics_shape"):
        StoreSpec(dynamics_shape=(40, 3))
    with pytest.raises(ValueError, match="heatmap_shape"):
        StoreSpec(heatmap_shape=(12, 72))


def test_batch_matches_single_reads_in_any_order(tmp_path) -> None:
    writer = SampleWriter(tmp_path, SPEC)
    for k in range(3):
        writer.write_shard(f"v{k}", make_samples(f"v{k}", 3, k))
    store = SampleStore(tmp_path)
    order = [8, 0, 4, 3, -1, 5, 0]
    heat, dyn, labels = store.batch(order)
    for b, i in enumerate(order):
        np.testing.assert_array_equal(heat[b], store[i].heatmaps)
        np.testing.assert_array_equal(dyn[b], store[i].dynamics)
        assert labels[b] == store[i].label
    heat, dyn, labels = store.batch(np.array([], dtype=np.int64))
    assert heat.shape == (0, 12, 9, 16) and labels.shape == (0,)
    with pytest.raises(IndexError, match="sample 9 out of range"):
        store.batch([0, 9])
    with pytest.raises(TypeError, match="ints"):
        store.batch([0.5])


def test_each_samples_dynamics_source_and_the_fallback(tmp_path) -> None:
    samples = make_samples("v", 4, 0)
    sources = ["info", "none", "csv", "none"]
    samples = [
        Sample(
            s.heatmaps,
            s.dynamics * (src != "none"),
            s.label,
            s.group,
            {**s.meta, "dynamics_source": src},
        )  # fmt: skip
        for s, src in zip(samples, sources)
    ]
    SampleWriter(tmp_path, SPEC).write_shard("v", samples)
    store = SampleStore(tmp_path)
    assert store.dynamics_sources.tolist() == sources
    assert store.has_dynamics.tolist() == [True, False, True, False]
    assert store.dynamics_counts() == {"csv": 1, "info": 1, "none": 2}
    assert store.dynamics_counts([0, 1]) == {"info": 1, "none": 1}
    assert store.describe_dynamics() == (
        "2 of 4 samples have real dynamics (csv 1, info 1); 2 without get the fallback "
        "(the training mean)"
    )
    _, dyn, _ = store.batch([1, 0])
    assert not dyn[0].any()  # the stored zeros
    row = np.arange(4, dtype=np.float32)
    _, dyn, _ = store.batch([1, 0, 3], fallback=row)
    np.testing.assert_array_equal(dyn[0], np.broadcast_to(row, (40, 4)))
    np.testing.assert_array_equal(dyn[2], np.broadcast_to(row, (40, 4)))
    np.testing.assert_array_equal(dyn[1], samples[0].dynamics)  # real ones are kept


def test_a_store_written_before_sources_were_recorded_reads_as_given(tmp_path) -> None:
    SampleWriter(tmp_path, SPEC).write_shard("v", make_samples("v", 2, 0))
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    for entry in manifest["shards"]:
        del entry["dynamics_sources"]
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    store = SampleStore(tmp_path)
    assert store.dynamics_sources.tolist() == ["given", "given"] and store.has_dynamics.all()
