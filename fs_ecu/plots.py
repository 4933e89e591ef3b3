"""Saving matplotlib figures: one place for the folder, the atomic write and closing the figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fs_ecu.model.atomic import atomic_output

__all__ = ["save_figure"]


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """Write `fig` to `path` (format from the suffix, PNG by default) atomically, then close it.

    Closing matters in long runs (the HIL, the reliability report): pyplot keeps every open
    figure alive otherwise.
    """
    import matplotlib.pyplot as plt  # lazily: importing pyplot costs ~0.3 s

    path = Path(path)
    fmt = path.suffix[1:].lower() or "png"
    try:
        with atomic_output(path, suffix=f".{fmt}") as fh:
            fig.savefig(fh, dpi=dpi, format=fmt)
    finally:
        plt.close(fig)
    return path
