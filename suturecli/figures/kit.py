"""The one figure convention of plan, sim and run, and what every PNG shares.

- Errors in mm on a log axis with the acceptance limit as a red dashed line; legends outside the data.
- Joints in degrees against their position limits: the range beyond each limit shaded red and always in
  view, the margin of each joint in its title, the joint with the least margin marked.
- Phases of the sequence (insert, suture, transfer, retract) as the same background colours everywhere.
- Time series decimated to what a screen shows (a min/max envelope keeps every spike).

Figures are drawn on matplotlib's object API (Figure + the Agg canvas): no pyplot global state, safe in
threads and in batch workers.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import joint_margins
from ..model.robot import JOINT_NAMES
from ..planning.segment import INSERT, PHASES, RETRACT, SUTURE, TRANSFER

SCREEN_BUCKETS = 1500  # a series is drawn as min/max pairs of this many buckets (~3000 points)
SCREEN_POINTS = 5000  # a smooth 3D path is drawn through at most about this many of its samples
FLOOR_MM = 1e-9  # log axes cannot show exact zeros: errors are drawn no lower than this [mm] ...
DECADES_BELOW = 1e-6  # ... or than a millionth of their acceptance limit
PHASE_COLOURS = {INSERT: "#e6f3e6", SUTURE: "#f9e8e8", TRANSFER: "#efefef", RETRACT: "#eee7f5"}
LIMIT_STYLE = {"color": "tab:red", "ls": "--", "lw": 1.0}
BAND_COLOUR = "#f4c7c3"


def new_figure(figsize: tuple[float, float]) -> Any:
    """A matplotlib Figure with an Agg canvas and constrained layout (legends outside fit)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Any, path: Path, dpi: int = 110) -> Path:
    """Write a figure as PNG, atomically (a temporary name, then renamed: never a half PNG)."""
    from ..files.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    return path


def thin(points: np.ndarray, max_points: int = SCREEN_POINTS) -> np.ndarray:
    """Every k-th row of a smooth (C2, planned) path and its last row, at most about max_points of them.

    A 3D line of every 1 kHz sample costs matplotlib memory in proportion (224 000 points for 20 throws)
    and draws no differently; noisy series use `envelope`, which keeps every spike.
    """
    points = np.asarray(points)
    step = max(1, -(-len(points) // max_points))
    if step == 1:
        return points
    keep = np.arange(0, len(points), step)
    return points[keep] if keep[-1] == len(points) - 1 else points[np.append(keep, len(points) - 1)]


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = SCREEN_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) decimated to each bucket's minimum and maximum, in time order (NaN gaps are kept)."""
    t, y = np.asarray(t), np.asarray(y, dtype=float)
    n = len(t)
    if n <= 2 * buckets:
        return t, y
    edges = np.linspace(0, n, buckets + 1).astype(int)
    lo_y, hi_y = np.where(np.isnan(y), np.inf, y), np.where(np.isnan(y), -np.inf, y)
    keep = []
    for a, b in itertools.pairwise(edges):
        i, j = a + int(np.argmin(lo_y[a:b])), a + int(np.argmax(hi_y[a:b]))
        keep.extend((i, j) if i <= j else (j, i))
    idx = np.unique(np.asarray(keep))
    return t[idx], y[idx]


def plot_series(ax: Any, t: np.ndarray, y: np.ndarray, **style: Any) -> Any:
    """A time series drawn as the screen shows it: one line through its `envelope` (every bucket's extremes,
    so a spike of one sample still shows); returns the line. Every time series of every figure goes through
    here: a line of every 1 kHz sample of a long plan costs matplotlib tens of MB and draws no differently."""
    return ax.plot(*envelope(t, y), **style)[0]


def legend_outside(ax: Any, **kw: Any) -> None:
    """The axes' legend to the right of the data, without duplicate labels."""
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    if unique:
        ax.legend(unique.values(), unique.keys(), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                  frameon=False, **kw)


def phase_spans(ax: Any, t: np.ndarray, phase: np.ndarray, label: bool = True) -> None:
    """Background colour of each phase of the sequence over time (dock unshaded)."""
    if len(phase) == 0:
        return
    starts = np.concatenate([[0], np.flatnonzero(np.diff(phase)) + 1])
    ends = np.concatenate([starts[1:], [len(phase)]])
    for a, b in zip(starts, ends):
        code = int(phase[a])
        if code in PHASE_COLOURS:
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color=PHASE_COLOURS[code], lw=0, zorder=0,
                       label=PHASES[code] if label else None)


def _decades(lo: float, hi: float) -> tuple[float, float]:
    return 10.0 ** np.floor(np.log10(lo)), 10.0 ** np.ceil(np.log10(hi))


def error_panel(ax: Any, t: np.ndarray, err_m: np.ndarray, limit_m: float | None, label: str, colour: str = "C0",
                shown: np.ndarray | None = None) -> None:
    """One error over time in mm on a log axis, with its acceptance limit; `shown` masks the samples where
    the error is a constraint (the others are left out)."""
    floor = limit_m * 1e3 * DECADES_BELOW if limit_m is not None else FLOOR_MM
    y = np.maximum(np.asarray(err_m, dtype=float) * 1e3, floor)
    if shown is not None:
        y = np.where(shown, y, np.nan)
    yd = plot_series(ax, t, y, lw=0.9, color=colour, label=label).get_ydata()
    ax.set_yscale("log")
    finite = yd[np.isfinite(yd)]
    top = max(float(finite.max()) if len(finite) else floor, (limit_m or 0.0) * 1e3)
    if limit_m is not None:
        ax.axhline(limit_m * 1e3, **LIMIT_STYLE, label=f"acceptance {limit_m * 1e3:g} mm")
    ax.set_ylim(*_decades(floor, top * 1.5))
    ax.set_ylabel(f"{label} [mm]")
    ax.grid(True, which="major", alpha=0.3)


def margins(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: the smallest distance to a position limit over the motion [rad], and the sample where."""
    return joint_margins(q, lower, upper)


def joint_figure(t: np.ndarray, series: list[tuple[str, np.ndarray, dict[str, Any]]], lower: np.ndarray,
                 upper: np.ndarray, title: str, path: Path, phase: np.ndarray | None = None,
                 t_label: str = "time [s]") -> Path:
    """Write `draw_joints` to path."""
    return save(draw_joints(t, series, lower, upper, title, phase, t_label), path)


def draw_joints(t: np.ndarray, series: list[tuple[str, np.ndarray, dict[str, Any]]], lower: np.ndarray,
                upper: np.ndarray, title: str, phase: np.ndarray | None = None, t_label: str = "time [s]") -> Any:
    """Each joint in degrees against its limits, 4 x 2 panels (q1..q4 left, q5..q8 right).

    series: (label, q (N, 8) [rad], plot style); the first is the one whose margins are shown. The range
    beyond each limit is shaded, so the limits are always in view; the least margin is marked.
    """
    fig = new_figure((11, 9.5))
    grid = fig.subplots(4, 2, sharex=True)
    axes = list(grid.T.ravel())
    m, k = margins(series[0][1], lower, upper)
    worst = int(np.argmin(m))
    for j, ax in enumerate(axes):
        lo, hi = np.degrees(lower[j]), np.degrees(upper[j])
        pad = 0.12 * (hi - lo)
        if phase is not None:
            phase_spans(ax, t, phase, label=j == 0)
        ax.axhspan(lo - pad, lo, color=BAND_COLOUR, lw=0, zorder=0.5, label="beyond the limit" if j == 0 else None)
        ax.axhspan(hi, hi + pad, color=BAND_COLOUR, lw=0, zorder=0.5)
        for label, q, style in series:
            plot_series(ax, t, np.degrees(q[:, j]), label=label if j == 0 else None, **style)
        ax.plot(t[k[j]], np.degrees(series[0][1][k[j], j]), "o", ms=4, mfc="none", color="tab:red",
                label="least margin of the joint" if j == 0 else None)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel("deg", fontsize=8)
        ax.grid(True, alpha=0.3)
        least = j == worst
        ax.set_title(f"q{j + 1} {JOINT_NAMES[j]}: margin {np.degrees(m[j]):.1f} deg (limits +-{hi:.0f})"
                     + ("  <- least" if least else ""), fontsize=9, color="tab:red" if least else "black",
                     fontweight="bold" if least else "normal")
    for ax in grid[-1]:
        ax.set_xlabel(t_label)
    fig.suptitle(f"{title}\nleast margin {np.degrees(m[worst]):.1f} deg: {JOINT_NAMES[worst]} at t = "
                 f"{t[k[worst]]:.2f} s", fontsize=11)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(dict(zip(labels, handles)).values(), dict(zip(labels, handles)).keys(), loc="outside lower center",
               ncol=min(8, len(labels)), fontsize=8, frameon=False)
    return fig


def integer_ticks(axis: Any) -> None:
    """Integer tick labels only (iteration counts)."""
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True))
