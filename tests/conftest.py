"""Shared fixtures: where the real data of ``../shared/data`` is; one torch thread."""

from __future__ import annotations

from pathlib import Path

import pytest

_DATA_ROOTS = (
    Path(__file__).resolve().parents[1].parent / "shared" / "data",
    Path("/work/shared/data"),
)
_CANDIDATES = tuple(root / "bdd100k-info" for root in _DATA_ROOTS)


def find_shared_data(name: str, pattern: str = "*") -> Path | None:
    """The folder ``name`` of the shared real data (beside the checkout, then /work/shared)
    holding files matching ``pattern``, or None."""
    for root in _DATA_ROOTS:
        folder = root / name
        if folder.is_dir() and any(folder.glob(pattern)):
            return folder
    return None


def find_bdd_info_dir() -> Path | None:
    """The folder of real BDD100K info files: beside the checkout, then /work/shared."""
    return find_shared_data("bdd100k-info", "*.json")


def _shared_or_skip(name: str, pattern: str) -> Path:
    folder = find_shared_data(name, pattern)
    if folder is None:
        roots = ", ".join(str(r / name) for r in _DATA_ROOTS)
        pytest.skip(f"shared data {name}/ not found; looked in {roots}")
    return folder


@pytest.fixture(scope="session")
def real_dashcam_dir() -> Path:
    """The two real Udacity dashcam clips (960x540 and 1280x720, 25 fps, with audio)."""
    return _shared_or_skip("real-dashcam", "*.mp4")


@pytest.fixture(scope="session")
def yolov3_tiny_dir() -> Path:
    """The original Darknet YOLOv3-tiny (COCO): yolov3-tiny.cfg, .weights, coco.names."""
    return _shared_or_skip("yolov3-tiny", "*.weights")


@pytest.fixture(scope="session")
def bdd_info_dir() -> Path:
    folder = find_bdd_info_dir()
    if folder is None:
        pytest.skip(
            "real BDD100K info files not found; looked in " + ", ".join(str(c) for c in _CANDIDATES)
        )
    return folder


@pytest.fixture
def one_thread():
    """Tiny tensors run fastest, and steadiest on a shared machine, on one thread."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
