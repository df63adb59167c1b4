"""PNG figures of a plan: scene and throw cross-sections, errors, joints against limits, compensation
(the paper's Fig. 13) and the surgical sequence, in the convention of `figure_kit`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import ShaftTrace
from ..planning.planner import Plan
from .kit import error_panel, integer_ticks, joint_figure, legend_outside, new_figure, phase_spans, plot_series, save
from .pool import FigureJob

PLAN_FIGURES = ("scene.png", "errors.png", "joints.png", "compensation.png", "sequence.png")


def figure_errors(t: np.ndarray, phase: np.ndarray, tip_err: np.ndarray, rcm_err: np.ndarray, in_body: np.ndarray,
                  limits: tuple[float, float], title: str, path: Path, t_label: str = "time [s]",
                  decorate: Callable[[list[Any]], None] | None = None) -> Path:
    """Needle-tip and RCM error over time (mm, log), against the acceptance limits (paper Fig. 21/22).

    The RCM error is drawn where the instrument is in the body, the only place it is a constraint.
    `decorate(axes)` adds to both panels before their legends (a run record's stop and recovery marks)."""
    fig = new_figure((10, 6))
    ax_tip, ax_rcm = fig.subplots(2, 1, sharex=True)
    for ax in (ax_tip, ax_rcm):
        phase_spans(ax, t, phase, label=ax is ax_tip)
    error_panel(ax_tip, t, tip_err, limits[0], "needle-tip error", "C0")
    error_panel(ax_rcm, t, rcm_err, limits[1], "RCM error", "C2", shown=in_body)
    ax_rcm.text(0.0, -0.28, "RCM error shown while the instrument is in the body (outside it, it is no constraint)",
                transform=ax_rcm.transAxes, fontsize=8, color="0.35")
    if decorate is not None:
        decorate([ax_tip, ax_rcm])
    ax_rcm.set_xlabel(t_label)
    for ax in (ax_tip, ax_rcm):
        legend_outside(ax)
    ax_tip.set_title(title)
    return save(fig, path)


def figure_compensation(plan: Plan, path: Path) -> Path:
    """Jaw-tip error after each compensation iteration, every waypoint (the paper's Fig. 13)."""
    fig = new_figure((11.5, 4.4))
    ax1, ax2 = fig.subplots(1, 2)
    tol = plan.loaded.task.compensation.tol_m
    all_err = [e for s in plan.segments for e in s.comp_errors]
    kmax = max(len(e) for e in all_err)
    for e in all_err[:: max(1, len(all_err) // 60)]:
        ax1.semilogy(np.arange(1, len(e) + 1), np.maximum(e, 1e-15) * 1e3, color="tab:blue", alpha=0.25, lw=0.8)
    worst = np.array([max(e[k] for e in all_err if len(e) > k) for k in range(kmax)])
    ax1.semilogy(np.arange(1, kmax + 1), worst * 1e3, "o-", color="tab:red", label="worst waypoint")
    ax1.plot([], [], color="tab:blue", alpha=0.5, label="waypoints (a sample)")
    ax1.axhline(tol * 1e3, color="k", ls="--", lw=1.0, label=f"tolerance {tol * 1e3:g} mm")
    ax1.set_xlabel("iteration k (eq. 37-38)")
    ax1.set_ylabel("|e_k| [mm]")
    ax1.set_title("tip error after each iteration")
    integer_ticks(ax1.xaxis)
    ax1.legend(fontsize=8, loc="upper right")
    ax1.grid(True, which="major", alpha=0.3)
    x0, xs, final, iters = 0, [], [], []
    for s in plan.segments:
        n = len(s.comp_errors)
        xs.extend(x0 + np.arange(n))
        final.extend(e[-1] for e in s.comp_errors)
        iters.extend(len(e) for e in s.comp_errors)
        x0 += n
    ax2.semilogy(xs, np.maximum(final, 1e-15) * 1e3, ".", ms=2, color="tab:blue", label="final |e| per waypoint")
    ax2.set_xlabel("waypoint (every segment that has a jaw path, in order)")
    ax2.set_ylabel("final |e| [mm]")
    ax3 = ax2.twinx()
    ax3.plot(xs, iters, color="tab:orange", lw=0.8, label="iterations")
    ax3.set_ylabel("iterations", color="tab:orange")
    integer_ticks(ax3.yaxis)
    lo, hi = min(iters), max(iters)
    ax3.set_ylim(lo - 1, hi + 1)
    ax2.set_title("converged error and iterations along the path")
    ax2.grid(True, which="major", alpha=0.3)
    handles = ax2.get_legend_handles_labels()[0] + ax3.get_legend_handles_labels()[0]
    ax2.legend(handles, [h.get_label() for h in handles], fontsize=8, loc="lower right")
    return save(fig, path, dpi=120)


def figure_sequence(plan: Plan, trace: ShaftTrace, path: Path) -> Path:
    """The surgical sequence over time: how far the wrist is past the trocar, and the wrist angles."""
    from ..planning.body import insertion_depth

    fig = new_figure((10, 5.8))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    depth = insertion_depth(plan.trocar, trace.p_P, trace.p_tool)
    cannula = plan.loaded.task.docking.cannula_m
    for ax in (ax1, ax2):
        phase_spans(ax, plan.t, plan.phase, label=ax is ax1)
    plot_series(ax1, plan.t, depth * 1e3, color="k", lw=1.2, label="wrist-pitch axis past the trocar")
    ax1.axhline(0.0, color="tab:red", lw=1.0, label="trocar (body wall)")
    ax1.axhline(cannula * 1e3, color="tab:red", ls="--", lw=1.0, label=f"cannula ({cannula * 1e3:.0f} mm)")
    ax1.set_ylabel("depth [mm]")
    ax1.set_title(f"{plan.loaded.name}: dock -> insert -> suture -> retract -> dock")
    lim = np.degrees(plan.robot.limits.upper[6])
    for j, name in ((6, "wrist pitch q7"), (7, "wrist yaw q8")):
        plot_series(ax2, plan.t, np.degrees(plan.q[:, j]), lw=1.1, label=name)
    for s in (-1.0, 1.0):
        ax2.axhline(s * lim, color="tab:red", ls="--", lw=1.0, label=f"wrist limits +-{lim:.0f} deg")
    ax2.set_ylim(-1.15 * lim, 1.15 * lim)
    ax2.set_ylabel("wrist [deg]")
    ax2.set_xlabel("time [s]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        legend_outside(ax)
    return save(fig, path, dpi=120)


def plan_figure_jobs(plan: Plan, trace: ShaftTrace, tip_err: np.ndarray, in_body: np.ndarray,
                     folder: Path) -> list[FigureJob]:
    """Every plan figure as a (relative cost, draw) job writing into folder (costs measured on three-throw)."""
    from .scene import figure_scene

    a = plan.loaded.task.acceptance
    paths = [folder / n for n in PLAN_FIGURES]
    lim = plan.robot.limits
    return [
        (2.0, lambda: figure_scene(plan, trace, paths[0])),
        (1.0, lambda: figure_errors(plan.t, plan.phase, tip_err, trace.rcm_error, in_body,
                                    (a.tip_error_m, a.rcm_error_m), f"plan: {plan.loaded.name}", paths[1])),
        (1.15, lambda: joint_figure(plan.t, [("planned", plan.q, {"lw": 1.2, "color": "C0"})], lim.lower, lim.upper,
                                    f"plan: {plan.loaded.name}, joints against their limits", paths[2])),
        (1.1, lambda: figure_compensation(plan, paths[3])),
        (0.6, lambda: figure_sequence(plan, trace, paths[4])),
    ]
