"""Matplotlib without a screen, and figures written as PNG files atomically."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

from envcomplex.io import atomic_write_bytes


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed), imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig: Any, path: str | os.PathLike[str], dpi: float | None = None) -> Path:
    """Write a matplotlib figure to ``path`` as a PNG, atomically, and close it."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    pyplot().close(fig)
    return atomic_write_bytes(path, buffer.getvalue())


__all__ = ["pyplot", "save_png"]
