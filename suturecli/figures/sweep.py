"""The sweep figure: a feasibility map over two swept values (or one value against the tip error).

Each variant is one marker at its swept values: feasible ones coloured by their largest tip error (a
circle when within the acceptance limits, a square when outside), infeasible ones as a cross in the
colour of their category, malformed or crashed ones grey.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

CATEGORY_COLOURS = ("tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "black", "tab:blue",
                    "tab:orange")


def _category_colour(categories: list[str]) -> dict[str, str]:
    return {c: CATEGORY_COLOURS[i % len(CATEGORY_COLOURS)] for i, c in enumerate(sorted(set(categories)))}


def _tip_mm(r: Any) -> float | None:
    """A row's largest tip error [mm], None when it has none (infeasible, malformed, every metric missing)."""
    value = (r.outcome.summary or {}).get("tip_error_max_m")
    return None if not isinstance(value, (int, float)) else max(float(value), 1e-15) * 1e3


def sweep_figure(records: list[Any], path: Path, title: str) -> None:
    """The map of a sweep's variants (the first two swept values as axes; one: against the tip error).

    records: `batch.reports.Record`s (each an `entry` with its swept `values` and an `outcome`). Every
    marker is labelled with its variant number; the axes' ticks are the swept values (up to 12 of them).
    """
    from .kit import new_figure, save

    names = list(dict.fromkeys(k for r in records for k in r.entry.values))
    fig = new_figure((9.0, 6.0))
    ax = fig.add_subplot()
    feasible = [r for r in records if r.outcome.status in ("passed", "failed") and _tip_mm(r) is not None]
    infeasible = [r for r in records if r.outcome.status == "failed" and r not in feasible]
    broken = [r for r in records if r.outcome.status == "error"]
    x_name = names[0] if names else "variant"
    y_name = names[1] if len(names) > 1 else None
    one_d = y_name is None

    def x_of(rows: list[Any]) -> np.ndarray:
        return np.array([r.entry.values.get(x_name, np.nan) for r in rows], dtype=float)

    def xy(rows: list[Any]) -> tuple[np.ndarray, np.ndarray]:
        if not one_d:
            return x_of(rows), np.array([r.entry.values.get(y_name, np.nan) for r in rows], dtype=float)
        return x_of(rows), np.array([_tip_mm(r) for r in rows], dtype=float)

    # 1-D: rows without a tip error sit on a strip at the bottom of the axes (axes coordinates in y)
    strip: dict[str, Any] = {"transform": ax.get_xaxis_transform()} if one_d else {}

    def place(rows: list[Any]) -> tuple[np.ndarray, np.ndarray]:
        return (x_of(rows), np.full(len(rows), 0.04)) if one_d else xy(rows)

    if feasible:
        _feasible(fig, ax, feasible, xy, one_d)
        _labels(ax, feasible, *xy(feasible), {})
    colours = _category_colour([r.outcome.category for r in infeasible])
    for category, colour in colours.items():
        rows = [r for r in infeasible if r.outcome.category == category]
        x, y = place(rows)
        ax.scatter(x, y, marker="X", s=90, color=colour, label=f"infeasible: {category}", **strip)
        _labels(ax, rows, x, y, strip)
    if broken:
        x, y = place(broken)
        ax.scatter(x, y, marker="s", s=50, color="0.6", label="malformed / error", **strip)
        _labels(ax, broken, x, y, strip)
    _fit_axes(ax, records, x_name, y_name)
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name if y_name is not None else "tip error max [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8, frameon=False)
    ok = sum(r in feasible for r in records)
    others = f"; other swept values: {', '.join(names[2:])}" if len(names) > 2 else ""
    fig.suptitle(f"{title}: {ok} of {len(records)} variants feasible{others}; markers: variant number",
                 fontsize=10)
    save(fig, path)


def _labels(ax: Any, rows: list[Any], x: np.ndarray, y: np.ndarray, kw: dict[str, Any]) -> None:
    """Each marker's variant number beside it (its swept values are the axes' ticks)."""
    for r, xv, yv in zip(rows, x, y):
        if np.isfinite(xv) and np.isfinite(yv):
            ax.annotate(f"{r.entry.variant}", (xv, yv), xytext=(5, 4), textcoords="offset points", fontsize=7,
                        color="0.25", xycoords=kw.get("transform", "data"))


def _feasible(fig: Any, ax: Any, rows: list[Any], xy: Any, one_d: bool) -> None:
    from matplotlib.colors import LogNorm

    errs = np.array([max(r.outcome.summary["tip_error_max_m"], 1e-15) * 1e3 for r in rows])
    norm = LogNorm(vmin=float(errs.min()) / 2.0, vmax=float(errs.max()) * 2.0)
    sc = None
    for status, marker, label in (("passed", "o", "within the limits"), ("failed", "s", "outside the limits")):
        sel = [i for i, r in enumerate(rows) if r.outcome.status == status]
        if not sel:
            continue
        x, y = xy([rows[i] for i in sel])
        sc = ax.scatter(x, y, c=errs[sel], cmap="viridis", norm=norm, marker=marker, s=70, edgecolors="k",
                        linewidths=0.5, label=label)
    if one_d:
        ax.set_yscale("log")
    if sc is not None:
        bar = fig.colorbar(sc, ax=ax, location="right", shrink=0.8)
        bar.set_label("tip error max [mm]")


def _fit_axes(ax: Any, records: list[Any], x_name: str, y_name: str | None) -> None:
    # markers drawn in axis coordinates take no part in autoscaling: fit x (and y) to every swept value
    for name, setter in ((x_name, ax.set_xlim), (y_name, ax.set_ylim)):
        if name is None:
            continue
        vals = [r.entry.values[name] for r in records if name in r.entry.values]
        if vals:
            lo, hi = min(vals), max(vals)
            pad = 0.08 * (hi - lo) if hi > lo else max(abs(lo) * 0.05, 1e-6)
            setter(lo - pad, hi + pad)
            ticks = sorted(set(vals))
            if len(ticks) <= 12:  # the swept values themselves, as written
                (ax.set_xticks if name == x_name else ax.set_yticks)(ticks, [f"{v:g}" for v in ticks])
