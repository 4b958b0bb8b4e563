"""Shared fixtures: where the real BDD100K info files are; one torch thread."""

from __future__ import annotations

from pathlib import Path

import pytest

_CANDIDATES = (
    Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bdd100k-info",
    Path("/work/shared/data/bdd100k-info"),
)


def find_bdd_info_dir() -> Path | None:
    """The folder of real BDD100K info files: beside the checkout, then /work/shared."""
    for folder in _CANDIDATES:
        if folder.is_dir() and any(folder.glob("*.json")):
            return folder
    return None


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
