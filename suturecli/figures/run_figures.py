"""Figures of a hardware run in the convention of `figure_kit`: measured joints against planned and the
limits, and the paper's Fig. 21/22 (tip and RCM error) against the run's acceptance limits."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..planning.planner import Plan


def run_figures(plan: Plan, path_t: np.ndarray, path_q: np.ndarray, tip_err: np.ndarray, rcm_err: np.ndarray,
                in_body: np.ndarray, folder: Path) -> list[Path]:
    """Write run_joints.png and run_errors.png; return their paths."""
    from ..analysis.evaluation import segment_at
    from .kit import joint_figure
    from .plan_figures import figure_errors

    lim = plan.robot.limits
    t_plan = plan.t - plan.t[0]
    q_plan = np.stack([np.interp(path_t, t_plan, plan.q[:, j]) for j in range(8)], axis=1)
    joints = joint_figure(path_t, [("measured", path_q, {"lw": 1.1, "color": "C0"}),
                                   ("planned", q_plan, {"lw": 2.2, "color": "0.7", "zorder": 1})],
                          lim.lower, lim.upper, f"run: {plan.loaded.name}, measured joints against the plan and "
                          f"the limits", folder / "run_joints.png", t_label="plan time [s]")
    a = plan.loaded.task.run.limits
    phase = np.array([plan.segments[i].phase for i in segment_at(plan, path_t + plan.t[0])])
    errors = figure_errors(path_t, phase, tip_err, rcm_err, np.asarray(in_body, dtype=bool),
                           (a.accept_tip_error_m, a.accept_rcm_error_m),
                           f"run: {plan.loaded.name}, errors of the measured motion (cf. paper Fig. 21, 22)",
                           folder / "run_errors.png", "plan time [s]")
    return [joints, errors]


def _mark(axes: list, marks: list[tuple[float, str]]) -> None:
    """A vertical line and a label per mark (the stop, the start of each recovery) on every panel."""
    for k, (t, label) in enumerate(marks):
        for i, ax in enumerate(axes):
            ax.axvline(t, color="C3" if "stop" in label else "C2", lw=1.2, ls="--", zorder=3,
                       label=label if i == 0 else None)
        axes[0].annotate(label, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -10 - 10 * k),
                         textcoords="offset points", fontsize=8, color="0.2")


def record_figures(name: str, t: np.ndarray, q: np.ndarray, tip_err: np.ndarray, rcm_err: np.ndarray,
                   in_body: np.ndarray, phase_names: np.ndarray, limits: tuple[float, float], joint_limits,
                   marks: list[tuple[float, str]], folder: Path) -> list[Path]:
    """run_joints.png and run_errors.png of a whole run record (a stopped run and its recoveries) over the
    log's time t_s [s], with the stop and each recovery marked."""
    from ..planning.segment import PHASES
    from .kit import draw_joints, save
    from .plan_figures import figure_errors

    phase = np.array([PHASES.index(str(p)) if str(p) in PHASES else 0 for p in phase_names])
    fig = draw_joints(t, [("measured", q, {"lw": 1.1, "color": "C0"})], joint_limits.lower, joint_limits.upper,
                      f"run: {name}, measured joints, the stop and the recovery", phase, t_label="run time t_s [s]")
    _mark(list(fig.axes), marks)
    joints = save(fig, folder / "run_joints.png")
    errors = figure_errors(t, phase, tip_err, rcm_err, in_body, limits,
                           f"run: {name}, errors of the measured motion with the stop and the recovery",
                           folder / "run_errors.png", t_label="run time t_s [s]",
                           decorate=lambda axes: _mark(axes, marks))
    return [joints, errors]
