"""What every PNG figure shares: matplotlib on the Agg backend, the 4x2 per-joint grid, saving."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .robot import JOINT_NAMES


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (headless; imported only when a figure is drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def joint_grid(figsize: tuple[float, float] = (10, 8)) -> tuple[Any, list[Any]]:
    """A figure with one panel per joint, q1..q4 down the left column and q5..q8 down the right,
    titled with the joint names and a time axis on the bottom row; returns (fig, axes in q order)."""
    fig, axes = pyplot().subplots(4, 2, figsize=figsize, sharex=True)
    ordered = list(axes.T.ravel())
    for name, ax in zip(JOINT_NAMES, ordered):
        ax.set_title(name, fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return fig, ordered


def save(fig: Any, path: Path, dpi: int = 110) -> Path:
    """Lay out, write and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path
