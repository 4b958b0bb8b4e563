"""Tests of envcomplex.data.sources: a BDD100K root or any folder, and each video's dynamics."""

from __future__ import annotations

import pytest

from envcomplex.data.sources import find_folder_videos, find_sources


def _touch(path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"")


def test_a_folder_is_searched_recursively_with_each_videos_dynamics(tmp_path) -> None:
    for name in ("b/x.mp4", "a/deep/y.MOV", "z.mp4", "notes.txt", "a/deep/y.json",
                 "z.dynamics.csv", "b/x.csv"):  # fmt: skip
        _touch(tmp_path / name)
    sources = find_sources(videos=tmp_path)
    assert [(s.name, s.split) for s in sources] == [("x", "b"), ("y", "a/deep"), ("z", "")]
    assert [s.dynamics_path and s.dynamics_path.name for s in sources] == [
        None,
        "y.json",
        "z.dynamics.csv",
    ]  # fmt: skip  (b/x.csv is not x's: only <stem>.dynamics.csv is)


def test_bdd_roots_take_info_files_and_csvs_beside(tmp_path) -> None:
    for name in ("videos/train/a.mov", "info/train/a.json", "videos/val/b.mov",
                 "videos/val/b.dynamics.csv", "videos/val/c.mov"):  # fmt: skip
        _touch(tmp_path / name)
    sources = {s.name: s for s in find_sources(bdd_root=tmp_path)}
    assert sources["a"].dynamics_path == tmp_path / "info/train/a.json"
    assert sources["b"].dynamics_path == tmp_path / "videos/val/b.dynamics.csv"
    assert sources["c"].dynamics_path is None and sources["c"].split == "val"


def test_bad_roots_are_named(tmp_path) -> None:
    with pytest.raises(ValueError, match="not a folder"):
        find_folder_videos(tmp_path / "nothing")
    with pytest.raises(ValueError, match="no 'videos' folder"):
        find_sources(bdd_root=tmp_path)
    with pytest.raises(ValueError, match="give one of"):
        find_sources()
    _touch(tmp_path / "one" / "clip.mp4")
    _touch(tmp_path / "two" / "clip.mov")
    with pytest.raises(ValueError, match="video name 'clip' also at"):
        find_sources(videos=tmp_path)
