"""PNG figures of a simulated run, in the convention of `figure_kit` (shared with plan and run)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..model.robot import JOINT_NAMES
from ..planning.segment import SUTURE
from ..sim.results import Evaluated
from ..sim.runner import SimResult
from .kit import joint_figure, legend_outside, new_figure, plot_series, save
from .pool import FigureJob

if TYPE_CHECKING:
    from ..planning.planner import Plan

FIGURES = ("sim_errors.png", "sim_joints.png", "sim_tracking.png", "sim_torques.png", "sim_snapshot.png",
           "sim_tissue.png")
THROW_MARGIN_S = 0.3  # shown before the first throw starts and after the last one ends
T_LABEL = "time [s] (negative: the lead-in hold at the start pose)"


def _joint_grid(title: str):
    fig = new_figure((11, 9))
    grid = fig.subplots(4, 2, sharex=True)
    for ax in grid[-1]:
        ax.set_xlabel(T_LABEL, fontsize=8)
    fig.suptitle(title)
    return fig, list(grid.T.ravel())


def plot_errors(result: SimResult, ev: Evaluated, limits: dict[str, float], path: Path) -> Path:
    """Needle-tip and RCM error over time against the acceptance limits (paper Fig. 21, 22)."""
    from .plan_figures import figure_errors

    s = ev.summary
    title = (f"{s['task']}: simulated {s['control']} control, tip max {s.get('tip_error_max_m', np.nan) * 1e3:.3g} mm, "
             f"RCM max {s.get('rcm_error_max_m', np.nan) * 1e3:.3g} mm")
    return figure_errors(result.log.t, ev.phase, ev.tip_error, ev.trace.rcm_error, ev.in_body,
                         (limits["tip_error_m"], limits["rcm_error_m"]), title, path, T_LABEL)


def plot_joints(result: SimResult, plan: Plan, path: Path) -> Path:
    """Simulated joints against their limits, with the reference they tracked."""
    log, lim = result.log, plan.robot.limits
    return joint_figure(log.t, [("simulated", log.q, {"lw": 1.2, "color": "C0"}),
                                ("reference q_d", log.q_d, {"lw": 0.8, "ls": "--", "color": "0.3"})],
                        lim.lower, lim.upper, f"sim: {plan.loaded.name}, joints against their limits", path,
                        t_label=T_LABEL)


def plot_tracking(result: SimResult, path: Path) -> Path:
    """Joint tracking error q_d - q per joint [mrad]."""
    log = result.log
    fig, axes = _joint_grid("joint tracking error of computed torque (eq. 18), q_d - q")
    for j, ax in enumerate(axes):
        plot_series(ax, log.t, (log.q_d[:, j] - log.q[:, j]) * 1e3, lw=0.7)
        ax.set_title(JOINT_NAMES[j], fontsize=9)
        ax.set_ylabel("mrad", fontsize=8)
        ax.grid(True, alpha=0.3)
    return save(fig, path, dpi=100)


def plot_torques(result: SimResult, effort: np.ndarray, path: Path) -> Path:
    """Applied joint torques against the URDF effort limits, saturated samples marked."""
    log = result.log
    fig, axes = _joint_grid("joint torques against the effort limits (red dashed)")
    for j, ax in enumerate(axes):
        plot_series(ax, log.t, log.tau[:, j], lw=0.7)
        for s in (-1.0, 1.0):
            ax.axhline(s * effort[j], color="tab:red", ls="--", lw=0.8)
        sat = log.saturated[:, j]
        share = float(sat.mean()) * 100.0 if len(sat) else 0.0
        if sat.any():
            ax.plot(log.t[sat], log.tau[sat, j], "r.", ms=2, label="saturated")
        ax.set_title(f"{JOINT_NAMES[j]}: limit {effort[j]:g} N m, saturated {share:.1f} % of the time", fontsize=9,
                     color="tab:red" if sat.any() else "black")
        ax.set_ylabel("tau [N m]", fontsize=8)
        ax.grid(True, alpha=0.3)
    return save(fig, path, dpi=100)


def plot_tissue(result: SimResult, ev: Evaluated, path: Path) -> Path | None:
    """Needle force and swept tissue area over the throws, with the tip's entries and exits marked."""
    log = result.log
    throw = np.flatnonzero(ev.phase == SUTURE)
    if len(throw) == 0:
        return None
    t0, t1 = log.t[throw[0]] - THROW_MARGIN_S, log.t[throw[-1]] + THROW_MARGIN_S
    shown = (log.t >= t0) & (log.t <= t1)
    t = log.t[shown]
    force = np.linalg.norm(log.wrench[shown, :3], axis=1)
    fig = new_figure((10, 5.8))
    ax_f, ax_a = fig.subplots(2, 1, sharex=True)
    plot_series(ax_f, t, force, lw=0.9, color="C0", label="|force| on the needle")
    plot_series(ax_a, t, log.swept_area[shown] * 1e6, lw=0.9, color="C1", label="area swept off the track")
    for ax in (ax_f, ax_a):
        for i, te in enumerate(ev.entries_s):
            ax.axvline(te, color="g", ls="--", lw=0.8, label="tip enters the tissue" if i == 0 else None)
        for i, tx in enumerate(ev.exits_s):
            ax.axvline(tx, color="r", ls=":", lw=1.0, label="tip leaves the tissue" if i == 0 else None)
        ax.grid(True, alpha=0.3)
        legend_outside(ax)
    ax_f.set_ylabel("force [N]")
    ax_a.set_ylabel("swept area [mm$^2$]")
    ax_a.set_xlabel("time [s]")
    s = ev.summary
    fig.suptitle(f"{s['task']}: needle-tissue load, peak {s['needle_force_max_n']:.3g} N, swept area "
                 f"{s['tissue_swept_area_m2'] * 1e6:.3g} mm$^2$ (needle radius x {s['plant']['needle_radius_scale']:g})")
    return save(fig, path)


def save_snapshot(image: np.ndarray, caption: str, path: Path) -> Path:
    """The rendered image with its caption above it."""
    h, w = image.shape[:2]
    fig = new_figure((w / 100, h / 100 + 0.45))
    fig.set_layout_engine("none")
    ax = fig.add_axes((0.0, 0.0, 1.0, h / (h + 45)))
    ax.imshow(image)
    ax.axis("off")
    fig.text(0.5, 1.0 - 22 / (h + 45), caption, ha="center", va="center", fontsize=10)
    return save(fig, path, dpi=100)


def sim_figure_jobs(result: SimResult, ev: Evaluated, limits: dict[str, float], plan: Plan, folder: Path,
                    snapshot_time_s: float | None = None) -> list[FigureJob]:
    """Every figure that has data as a (relative cost, draw) job writing into folder."""
    paths = {name: folder / name for name in FIGURES}
    if len(result.log.t) == 0:
        return []
    jobs: list[FigureJob] = [
        (1.0, lambda: plot_errors(result, ev, limits, paths["sim_errors.png"])),
        (1.2, lambda: plot_joints(result, plan, paths["sim_joints.png"])),
        (1.2, lambda: plot_tracking(result, paths["sim_tracking.png"])),
        (1.2, lambda: plot_torques(result, plan.robot.limits.effort, paths["sim_torques.png"])),
    ]
    if result.snapshot is not None:
        when = f" at t = {snapshot_time_s:.2f} s (the needle at its deepest)" if snapshot_time_s is not None else ""
        title = (f"{plan.loaded.name}{when}: the robot (left) and the needle in the tissue (right); trocar: red ring. "
                 f"PyBullet TinyRenderer")
        jobs.append((0.5, lambda: save_snapshot(result.snapshot, title, paths["sim_snapshot.png"])))
    if ev.summary.get("tissue_model", "none") != "none" and (ev.phase == SUTURE).any():
        jobs.append((0.8, lambda: plot_tissue(result, ev, paths["sim_tissue.png"])))
    return jobs
