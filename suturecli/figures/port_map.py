"""ports.png: the port map over the body wall, in the wall's own (u, v) axes [mm].

Feasible cells are coloured by their score (`analysis.margins`), infeasible ones grey with a hatch per reason;
the task's trocar, the best candidate and the stitches (entry, exit) projected onto the wall are marked.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .kit import legend_outside, new_figure, save

HATCHES = ("//", "\\\\", "xx", "..", "++", "oo", "--", "||", "**", "OO", "//..", "\\\\..")


def ports_figure(result: Any, scores: list[float | None], own: Any, best: Any | None, path: Path) -> Path:
    """Write the port map of a `ports.mapping.PortsResult` to path.

    scores: each row's score (None where infeasible); own, best: the task's own row and the best one.
    """
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle

    rows, step_mm = result.rows, result.options.step_m * 1e3
    fig = new_figure((9.0, 7.0))
    ax = fig.add_subplot(1, 1, 1)
    feasible_scores = [sc for sc in scores if sc is not None]
    lo = min(feasible_scores, default=0.0)
    norm = Normalize(lo, max(feasible_scores) if len(feasible_scores) > 1 else lo + 1.0)
    cmap = colormaps["viridis"]
    reasons = sorted({r.reason for r in rows if not r.feasible})
    for r, score in zip(rows, scores):
        u, v = r.candidate.u_m * 1e3 - step_mm / 2, r.candidate.v_m * 1e3 - step_mm / 2
        if r.feasible:
            ax.add_patch(Rectangle((u, v), step_mm, step_mm, color=cmap(norm(score)), lw=0))
        else:
            hatch = HATCHES[reasons.index(r.reason) % len(HATCHES)]
            ax.add_patch(Rectangle((u, v), step_mm, step_mm, facecolor="#d9d9d9", edgecolor="#7f7f7f", lw=0.3,
                                   hatch=hatch, label=f"infeasible: {r.reason}"))
    sm = fig.colorbar(_mappable(cmap, norm), ax=ax, orientation="horizontal", shrink=0.7, pad=0.02, aspect=40)
    sm.set_label("score (combined margin, higher is better)")
    _marks(ax, result, own, best)
    r_mm = result.options.radius_m * 1e3
    stitches = [result.basis.project(np.asarray(p)) * 1e3 for st in result.loaded.task.stitches
                for p in (st.entry, st.exit)]
    half = max([r_mm, *(float(np.abs(p).max()) for p in stitches)]) + step_mm
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_xlabel(f"u along the wall [mm] (base {_axis(result.basis.u)})")
    ax.set_ylabel(f"v along the wall [mm] (base {_axis(result.basis.v)})")
    ax.grid(True, alpha=0.3)
    feasible = sum(r.feasible for r in rows)
    ax.set_title(f"ports: {result.loaded.name}: {feasible} of {len(rows)} candidate trocars feasible "
                 f"(step {step_mm:g} mm, radius {r_mm:g} mm)", fontsize=10)
    legend_outside(ax)
    return save(fig, path)


def _mappable(cmap, norm):
    from matplotlib.cm import ScalarMappable

    sm = ScalarMappable(norm=norm, cmap=cmap)
    sm.set_array(np.array([]))
    return sm


def _marks(ax: Any, result: Any, own: Any, best: Any | None) -> None:
    """The task's trocar, the best candidate and the stitches projected onto the wall."""
    ax.plot(0.0, 0.0, "P", ms=11, mfc="none", mec="black", mew=1.6,
            label=f"task's trocar ({'feasible' if own.feasible else 'infeasible: ' + own.reason})")
    if best is not None:
        ax.plot(best.candidate.u_m * 1e3, best.candidate.v_m * 1e3, "*", ms=15, mfc="tab:red", mec="white", mew=0.8,
                label=f"best: {[round(x, 4) for x in best.candidate.point_m]} m")
    for k, st in enumerate(result.loaded.task.stitches):
        f, g = (result.basis.project(np.asarray(p)) * 1e3 for p in (st.entry, st.exit))
        ax.plot([f[0], g[0]], [f[1], g[1]], "-", color="tab:orange", lw=1.5, label="stitch (projected)" if k == 0 else None)
        ax.plot(*f, "o", ms=5, color="tab:orange", label="entry" if k == 0 else None)
        ax.plot(*g, "s", ms=5, mfc="white", mec="tab:orange", label="exit" if k == 0 else None)


def _axis(vec: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.2f}" for x in vec) + "]"
