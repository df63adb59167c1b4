"""robust.png: each error's distribution over the trials against its acceptance limit, and a tornado chart of
the Spearman sensitivities of the tip and RCM errors to each drawn value."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .kit import LIMIT_STYLE, new_figure, save

PANELS = (("tip_error_max_m", "largest tip error", "accept_tip_error_m"),
          ("rcm_error_max_m", "largest RCM error at the true trocar", "accept_rcm_error_m"),
          ("entry_error_m", "worst entry error", None),
          ("exit_error_m", "worst exit error", None))


def _histogram(ax: Any, values: np.ndarray, limit_m: float | None, title: str) -> None:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)] * 1e3
    if v.size:
        ax.hist(v, bins=max(5, min(40, v.size // 4)), color="C0", alpha=0.8)
    if limit_m is not None:
        ax.axvline(limit_m * 1e3, label=f"limit {limit_m * 1e3:g} mm", **LIMIT_STYLE)
        ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("mm")
    ax.set_ylabel("trials")


def _tornado(ax: Any, sensitivity: list[dict[str, Any]]) -> None:
    rows = sensitivity[:10][::-1]  # strongest at the top
    y = np.arange(len(rows))
    for k, (key, colour, label) in enumerate((("rho_tip_error_max_m", "C0", "tip error"),
                                              ("rho_rcm_error_max_m", "C3", "RCM error"))):
        rho = [r.get(key) or 0.0 for r in rows]
        ax.barh(y + (k - 0.5) * 0.4, rho, height=0.4, color=colour, label=label)
    ax.set_yticks(y, [r["value"] for r in rows], fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlim(-1.0, 1.0)
    ax.set_xlabel("Spearman rank correlation")
    ax.set_title("sensitivity (strongest first)", fontsize=9)
    if rows:
        ax.legend(fontsize=8, loc="lower right")


def robust_figure(path: Path, errors: dict[str, np.ndarray], summary: dict[str, Any]) -> Path:
    """Draw robust.png from each error over the trials [m] and the run's summary.json content."""
    fig = new_figure((12.0, 6.5))
    grid = fig.add_gridspec(2, 3)
    for k, (key, title, limit_key) in enumerate(PANELS):
        ax = fig.add_subplot(grid[k // 2, k % 2])
        _histogram(ax, errors[key], summary["limits"].get(limit_key) if limit_key else None, title)
    _tornado(fig.add_subplot(grid[:, 2]), summary["sensitivity"])
    low, high = summary["success_ci95"]
    fig.suptitle(f"{summary['task']}: {summary['trials']} trials ({summary['trial_command']}), success "
                 f"{summary['success_probability']:.3f} (95 % CI {low:.3f}..{high:.3f}; "
                 f"required >= {summary['min_success']:g})", fontsize=10)
    return save(fig, path)
