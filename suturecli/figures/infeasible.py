"""infeasible.png: where a task could not be planned, against the robot's reach and the task's geometry.

Left, the scene in 3-D: tissue, body wall, trocar, the throws' ideal arcs, the arm and instrument at the
last configuration the planner had (when it had one) and the point it failed at. Right, the side view in
the vertical plane through the robot's base axis and the trocar: the arm's reach around its shoulder and
how far the shaft through the trocar reaches, so "out of reach" shows how far.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import INFEASIBLE_CATEGORIES, InfeasibleError
from ..model.geometry import plane_basis
from ..spec.task import LoadedTask, unit_normal
from .environment import draw_environment
from .kit import new_figure, save

TISSUE = "#e8a0a0"


def _robot(loaded: LoadedTask) -> Any:
    from ..model.robot import load_robot

    return load_robot(loaded.task.robot, loaded.source.parent if loaded.source else None)


def _chain(kin: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(arm polyline: base, joint origins, flange; instrument polyline: P, P_tool, yaw axis, jaw tip)."""
    import pinocchio as pin

    pose = kin.pose(q)
    arm = [np.zeros(3)] + [kin.data.oMi[j].translation.copy() for j in range(1, 7)]
    flange = pin.updateFramePlacement(kin.model, kin.data, kin.robot.frame_ids["flange"]).translation.copy()
    return np.array([*arm, flange, pose.p_base_P]), np.array([pose.p_base_P, pose.p_base_tool, pose.p_base_yaw,
                                                                pose.p_base_jaw])


def _arcs(loaded: LoadedTask) -> list[np.ndarray]:
    from ..planning.arc import plan_arc

    task = loaded.task
    out = []
    for st in task.stitches:
        arc = plan_arc(np.asarray(st.entry), np.asarray(st.exit), task.needle.radius, unit_normal(task),
                       math.radians(task.needle.overshoot_deg))
        out.append(arc.point(np.linspace(arc.theta_entry, arc.theta_end, 60)))
    return out


def _title(exc: InfeasibleError) -> str:
    w = exc.where
    where = ", ".join(x for x in (
        w.segment, f"waypoint {w.waypoint}/{w.waypoints}" if w.waypoint is not None else None,
        f"t = {w.time_s:.2f} s" if w.time_s is not None else None,
        f"{w.segment_time_s:.2f} s into it" if w.segment_time_s is not None and w.time_s is None else None) if x)
    head = f"infeasible: {exc.category} ({INFEASIBLE_CATEGORIES[exc.category]})"
    body = textwrap.fill(exc.message, 150)
    tail = f"\nremedy: {exc.remedy}" if exc.remedy else ""
    return f"{head}\nwhere: {where or 'before the first waypoint'}\n{body}{tail}"


def _scene(ax: Any, loaded: LoadedTask, exc: InfeasibleError, chain: tuple[np.ndarray, np.ndarray] | None) -> None:
    task = loaded.task
    trocar = np.asarray(task.trocar)
    pts = [trocar, np.zeros(3)]
    for i, arc in enumerate(_arcs(loaded)):
        ax.plot(*arc.T, color="#f2a35e", lw=3, label="ideal arcs" if i == 0 else None)
        pts.append(arc.mean(axis=0))
    for i, st in enumerate(task.stitches):
        ax.scatter(*np.asarray(st.entry), color="tab:green", s=20, depthshade=False, label="entry" if i == 0 else None)
        ax.scatter(*np.asarray(st.exit), color="tab:purple", s=20, depthshade=False, label="exit" if i == 0 else None)
    ax.scatter(*trocar, color="tab:red", s=50, depthshade=False, label="trocar")
    ax.scatter(0, 0, 0, color="k", marker="s", s=40, depthshade=False, label="robot base")
    if chain is not None:
        arm, tool = chain
        ax.plot(*arm.T, "o-", color="0.45", lw=2.5, ms=3, label="arm at the failure")
        ax.plot(*tool.T, "-", color="k", lw=2.0, label="instrument")
        pts += [arm.min(axis=0), arm.max(axis=0)]
    if exc.where.point_m is not None:
        ax.scatter(*exc.where.point_m, color="tab:red", marker="x", s=120, linewidths=3, depthshade=False,
                   label="fails here")
        pts.append(np.asarray(exc.where.point_m))
    P = np.array(pts)
    mid, half = 0.5 * (P.min(axis=0) + P.max(axis=0)), 0.55 * float(np.ptp(P, axis=0).max()) + 0.05
    draw_environment(ax, task, mid, half)  # a collision's place is drawn against the table, patient, obstacles
    c = np.asarray(task.stitches[0].entry)
    a, b = plane_basis(unit_normal(task))
    s = np.linspace(-0.08, 0.08, 2)
    A, B = np.meshgrid(s, s)
    ax.plot_surface(*(c[:, None, None] + a[:, None, None] * A + b[:, None, None] * B), color=TISSUE, alpha=0.3)
    for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        setter(mid[k] - half, mid[k] + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=7, frameon=False)
    ax.set_title("the task in the robot's base frame", fontsize=9)


def _side(ax: Any, loaded: LoadedTask, kin: Any, exc: InfeasibleError,
          chain: tuple[np.ndarray, np.ndarray] | None) -> None:
    from ..planning.reach import robot_reach

    rch = robot_reach(kin)
    task = loaded.task
    trocar = np.asarray(task.trocar)

    e = np.array([trocar[0], trocar[1], 0.0])
    e = e / np.linalg.norm(e) if np.linalg.norm(e) > 1e-9 else np.array([1.0, 0.0, 0.0])

    def rz(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Along the base's horizontal direction to the trocar, and height."""
        p = np.atleast_2d(p)
        return p @ e, p[:, 2]

    sh_r, sh_z = 0.0, float(rch.shoulder[2])
    th = np.linspace(0.0, 2.0 * math.pi, 200)
    for radius, style, label in ((rch.arm_m, {"color": "0.4", "ls": "-"}, f"flange reach {rch.arm_m:.2f} m"),
                                 (rch.arm_m + rch.adapter_m + rch.shaft_m, {"color": "tab:red", "ls": "--"},
                                  "farthest trocar (flange reach + instrument)")):
        ax.plot(sh_r + radius * np.cos(th), sh_z + radius * np.sin(th), lw=1.0, label=label, **style)
    ax.plot(sh_r, sh_z, "k^", ms=7, label="shoulder (joint_2)")
    r_t, z_t = rz(trocar)
    shaft_reach = rch.shaft_m + rch.wrist_m
    ax.plot(r_t + shaft_reach * np.cos(th), z_t + shaft_reach * np.sin(th), color="tab:blue", lw=0.8, ls=":",
            label=f"instrument past the trocar ({shaft_reach:.2f} m)")
    ax.plot(r_t, z_t, "o", color="tab:red", ms=7, label="trocar")
    for i, arc in enumerate(_arcs(loaded)):
        ax.plot(*rz(arc), color="#f2a35e", lw=3, label="throws" if i == 0 else None)
    if chain is not None:
        arm, tool = chain
        ax.plot(*rz(arm), "o-", color="0.45", lw=2.0, ms=3, label="arm at the failure")
        ax.plot(*rz(tool), "-", color="k", lw=1.8, label="instrument")
    if exc.where.point_m is not None:
        ax.plot(*rz(np.asarray(exc.where.point_m)), "x", color="tab:red", ms=12, mew=3, label="fails here")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("horizontal, from the base towards the trocar [m]")
    ax.set_ylabel("height above the base [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_title("side view: the vertical plane through the base and the trocar (points projected on it)",
                 fontsize=9)


def figure_infeasible(loaded: LoadedTask, exc: InfeasibleError, path: Path) -> Path:
    """Draw where and why the plan failed (the robot's parts are left out if its file cannot be read)."""
    from ..errors import TaskError
    from ..model.kinematics import Kinematics

    try:
        kin = Kinematics(_robot(loaded))
    except TaskError:
        kin = None
    chain = _chain(kin, np.asarray(exc.q, dtype=float)) if kin is not None and exc.q is not None else None
    fig = new_figure((15, 7.2))
    fig.suptitle(_title(exc), fontsize=9, ha="left", x=0.01, color="tab:red")
    left, right = fig.subfigures(1, 2, width_ratios=[1.0, 1.15])
    _scene(left.add_subplot(projection="3d"), loaded, exc, chain)
    if kin is not None:
        _side(right.add_subplot(), loaded, kin, exc, chain)
    return save(fig, path)
