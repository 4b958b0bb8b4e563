"""Tests of envcomplex.io (atomic writes) and envcomplex.seeding."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from envcomplex.io import atomic_directory, atomic_write_json, atomic_write_text
from envcomplex.seeding import seed_everything


def test_atomic_write_replaces_and_leaves_no_temporaries(tmp_path) -> None:
    path = tmp_path / "sub" / "a.txt"
    atomic_write_text(path, "one")
    atomic_write_text(path, "two")
    assert path.read_text() == "two"
    assert [p.name for p in path.parent.iterdir()] == ["a.txt"]


def test_atomic_outputs_get_ordinary_permissions(tmp_path) -> None:
    import os
    import stat

    mask = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "a.txt", "x")
        with atomic_directory(tmp_path / "d") as tmp:
            (tmp / "x").write_text("y")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755


def test_json_writes_nan_as_null_and_numpy_as_python(tmp_path) -> None:
    path = atomic_write_json(
        tmp_path / "f.json", {"a": math.nan, "b": np.float32(1.5), "c": np.arange(2)}
    )
    assert json.loads(path.read_text()) == {"a": None, "b": 1.5, "c": [0, 1]}


def test_atomic_directory_keeps_the_old_one_on_failure(tmp_path) -> None:
    target = tmp_path / "d"
    with atomic_directory(target) as tmp:
        (tmp / "x").write_text("first")
    with pytest.raises(RuntimeError), atomic_directory(target) as tmp:
        (tmp / "x").write_text("second")
        raise RuntimeError("crash")
    assert (target / "x").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


def test_seed_everything_repeats_numbers() -> None:
    import torch

    a = (seed_everything(7).random(3), np.random.random(), torch.rand(2))
    b = (seed_everything(7).random(3), np.random.random(), torch.rand(2))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and torch.equal(a[2], b[2])
    with pytest.raises(TypeError):
        seed_everything(1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        seed_everything(-1)
