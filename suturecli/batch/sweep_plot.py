"""The sweep figure: tip and RCM error, and feasibility, against each swept value (matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

from .reports import Record

STATUS_STYLE = {"passed": ("tab:green", "o"), "failed": ("tab:orange", "s")}


def sweep_figure(records: list[Record], path: Path, title: str) -> None:
    """One panel per swept value: errors of runs that ran (log scale), red crosses for infeasible ones."""
    from ..figure_kit import pyplot, save

    names = list(dict.fromkeys(k for r in records for k in r.entry.values))
    fig, axes = pyplot().subplots(len(names), 1, figsize=(7.0, 2.8 * len(names)), squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        _panel(ax, records, name)
    feasible = sum(r.outcome.status != "error" for r in records)
    fig.suptitle(f"{title}: {feasible} of {len(records)} variants feasible")
    save(fig, path)


def _panel(ax, records: list[Record], name: str) -> None:  # ax: matplotlib Axes
    ran = [r for r in records if r.outcome.summary and name in r.entry.values]
    for status, (colour, marker) in STATUS_STYLE.items():
        rows = [r for r in ran if r.outcome.status == status]
        for key, fill in (("tip_error_max_m", colour), ("rcm_error_max_m", "none")):
            xs = [r.entry.values[name] for r in rows if key in r.outcome.summary]
            ys = [max(r.outcome.summary[key], 1e-15) for r in rows if key in r.outcome.summary]
            if xs:
                label = f"{key.split('_error')[0]} error, {status}"
                ax.scatter(xs, ys, marker=marker, facecolors=fill, edgecolors=colour, label=label, s=28)
    bad = [r.entry.values[name] for r in records if r.outcome.status == "error" and name in r.entry.values]
    if bad:
        # Infeasible variants have no error to plot; mark where they are along the bottom edge.
        ax.scatter(bad, [0.02] * len(bad), transform=ax.get_xaxis_transform(), marker="x", color="tab:red",
                   label="infeasible / error", s=36)
    if ran:
        ax.set_yscale("log")
    # markers on the axis transform do not take part in autoscaling: fit x to every swept value
    xs_all = [r.entry.values[name] for r in records if name in r.entry.values]
    if xs_all:
        lo, hi = min(xs_all), max(xs_all)
        pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo) * 0.05, 1e-6)
        ax.set_xlim(lo - pad, hi + pad)
    ax.set_xlabel(name)
    ax.set_ylabel("max error [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
