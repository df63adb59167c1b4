"""scene.png: the set-up in 3-D (dock to dock, with the table, the patient, the obstacles and the closest
approach), the needle at work, and each throw's cross-section in its stitch plane (ideal arc against the tip
path, the surface, the bite depth)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import ShaftTrace
from ..model.geometry import plane_basis
from ..model.kinematics import Kinematics
from ..planning.planner import Plan
from ..planning.segment import INSERT, RETRACT, SUTURE, TRANSFER
from ..spec.task import surface_point, unit_normal
from .environment import draw_closest, draw_environment
from .kit import SCREEN_POINTS, new_figure, save, thin

MAX_SECTIONS = 6  # cross-sections drawn (the first ones; the rest are named in the caption)
IDEAL = {"color": "#f2a35e", "lw": 5.0, "alpha": 0.55, "solid_capstyle": "round"}  # wide, light, underneath
TIP = {"color": "#1f3b73", "lw": 1.2}  # thin, dark, on top
TISSUE = "#e8a0a0"


def _patch(centre: np.ndarray, normal: np.ndarray, size: float, through: np.ndarray) -> tuple[np.ndarray, ...]:
    """A square of the plane through `through` with `normal`, centred near `centre`."""
    a, b = plane_basis(normal)
    c = centre - ((centre - through) @ normal) * normal
    s = np.linspace(-size, size, 2)
    A, B = np.meshgrid(s, s)
    pts = c[:, None, None] + a[:, None, None] * A + b[:, None, None] * B
    return pts[0], pts[1], pts[2]


def _body_wall(ax: Any, plan: Plan) -> None:
    """The body wall: a disc of body.radius_m in the wall plane through the trocar."""
    from ..planning.body import body_of

    body = body_of(plan.loaded.task)
    a, b = plane_basis(body.normal)
    r, th = np.meshgrid(np.linspace(0.0, body.radius_m, 2), np.linspace(0.0, 2 * np.pi, 48))
    pts = body.trocar[:, None, None] + a[:, None, None] * (r * np.cos(th)) + b[:, None, None] * (r * np.sin(th))
    ax.plot_surface(pts[0], pts[1], pts[2], color="tab:red", alpha=0.08, linewidth=0)


def _needle_snapshots(plan: Plan, rows: np.ndarray, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(needle points, jaw polyline P_tool -> yaw axis -> jaw tip) at `count` of the plan's samples `rows`,
    evenly spread, by forward kinematics."""
    from ..model.kinematics import needle_points

    kin = Kinematics(plan.robot)
    body = needle_points(plan.loaded.task.needle)
    out = []
    for k in rows[np.linspace(0, len(rows) - 1, count).astype(int)]:
        pose = kin.pose(plan.q[k])
        out.append((pose.p_base_jaw + body @ pose.R_base_jaw.T,
                    np.stack([pose.p_base_tool, pose.p_base_yaw, pose.p_base_jaw])))
    return out


def _overview(ax: Any, plan: Plan, trace: ShaftTrace) -> None:
    centre = np.mean([a.center for a in plan.arcs], axis=0)
    size = 0.6 * float(np.linalg.norm(trace.p_P[0] - centre))
    mid = 0.5 * (centre + trace.p_P[0])
    ax.plot_surface(*_patch(centre, unit_normal(plan.loaded.task), 0.08, surface_point(plan.loaded.task)),
                    color=TISSUE, alpha=0.3)
    _body_wall(ax, plan)
    colours = {INSERT: "tab:green", SUTURE: "0.35", TRANSFER: "0.35", RETRACT: "tab:purple"}
    for k in np.linspace(0, len(trace.tip) - 1, 13).astype(int):
        colour = colours.get(int(plan.phase[min(k, len(plan.phase) - 1)]), "0.35")
        ax.plot(*np.stack([trace.p_P[k], trace.p_tool[k]]).T, color=colour, lw=0.9, alpha=0.8)
    dock = Kinematics(plan.robot).pose(plan.q[0])
    ax.plot(*np.stack([dock.p_base_P, dock.p_base_tool, dock.p_base_jaw]).T, color="k", lw=2.2, label="dock pose")
    line = next(s.line for s in plan.segments if s.line is not None)
    depth = float((trace.p_tool[len(trace.tip) // 2] - plan.trocar) @ line.u)
    ax.plot(*np.stack([line.point(-0.12), line.point(depth)]).T, color="tab:green", ls="--", lw=1.2,
            label="insertion line")
    ax.plot(*thin(trace.tip).T, color="tab:blue", lw=1.0, label="needle tip")
    ax.scatter(*plan.trocar, color="tab:red", s=40, depthshade=False, label="trocar")
    draw_environment(ax, plan.loaded.task, mid, size)
    if plan.clearance is not None:
        draw_closest(ax, plan.clearance.scene)
    ax.set_xlim(mid[0] - size, mid[0] + size)
    ax.set_ylim(mid[1] - size, mid[1] + size)
    ax.set_zlim(mid[2] - size, mid[2] + size)
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    ax.set_title("dock -> insert (green) -> suture (grey) -> retract (purple);\nbody wall around the trocar (red), "
                 "the patient, the obstacles and the closest approach", fontsize=9)


def _at_work(ax: Any, plan: Plan, trace: ShaftTrace) -> None:
    task = plan.loaded.task
    r = task.needle.radius
    near = plan.phase == SUTURE
    work = trace.tip[near]
    span = max(1.6 * r, 0.6 * float(np.max(np.ptp(work, axis=0))))
    centre = 0.5 * (work.min(axis=0) + work.max(axis=0)) + 0.8 * r * unit_normal(task)
    ax.plot_surface(*_patch(centre, unit_normal(task), span, surface_point(task)), color=TISSUE, alpha=0.18)
    for needle_pts, jaw in _needle_snapshots(plan, np.flatnonzero(near), 7 * len(task.stitches)):
        ax.plot(*needle_pts.T, color="0.55", lw=0.8, alpha=0.7, axlim_clip=True)
        ax.plot(*jaw.T, color="0.15", lw=2.0, axlim_clip=True)
    for i, arc in enumerate(plan.arcs):
        ax.plot(*arc.point(np.linspace(arc.theta_entry, arc.theta_end, 200)).T, **IDEAL, axlim_clip=True,
                label="ideal arc (eq. 28)" if i == 0 else None)
    breaks = np.flatnonzero(np.diff(np.flatnonzero(near)) > 1) + 1
    for i, piece in enumerate(np.split(work, breaks)):
        ax.plot(*thin(piece, max(2, SCREEN_POINTS // len(task.stitches))).T, **TIP, zorder=6, axlim_clip=True,
                label="needle tip" if i == 0 else None)
    for i, st in enumerate(task.stitches):
        ax.scatter(*np.asarray(st.entry), color="tab:green", s=30, depthshade=False, zorder=7,
                   label="entry" if i == 0 else None)
        ax.scatter(*np.asarray(st.exit), color="tab:purple", s=30, depthshade=False, zorder=7,
                   label="exit" if i == 0 else None)
    ax.plot([], [], color="0.55", label="needle")
    ax.plot([], [], color="0.15", lw=2.0, label="wrist and jaw")
    ax.set_xlim(centre[0] - span, centre[0] + span)
    ax.set_ylim(centre[1] - span, centre[1] + span)
    ax.set_zlim(centre[2] - span, centre[2] + span)
    ax.legend(loc="upper left", fontsize=8, frameon=False, ncol=2)
    ax.set_title("the needle at work (throws only)", fontsize=9)


def _section(ax: Any, plan: Plan, trace: ShaftTrace, i: int) -> None:
    """Throw i in its stitch plane: along the stitch (b1) against height above the surface (t), in mm."""
    arc = plan.arcs[i]
    st = plan.loaded.task.stitches[i]
    f, g = np.asarray(st.entry), np.asarray(st.exit)
    mid = 0.5 * (f + g)
    along = arc.b1 if float((g - f) @ arc.b1) > 0.0 else -arc.b1  # the tip travels left to right

    def uv(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rel = np.atleast_2d(p) - mid
        return rel @ along * 1e3, rel @ arc.b2 * 1e3

    rows = np.flatnonzero((plan.phase == SUTURE) & np.isin(plan.segment_of, [k for k, s in enumerate(plan.segments)
                                                                               if s.kind == "stitch" and s.stitch == i]))
    half = 1.25 * arc.radius * 1e3
    ax.axhspan(-2.2 * arc.radius * 1e3, 0.0, color=TISSUE, alpha=0.25, lw=0)
    ax.axhline(0.0, color="#b05050", lw=1.0)
    th = np.linspace(arc.theta_entry, arc.theta_end, 200)
    ax.plot(*uv(arc.point(th)), **IDEAL, label="ideal arc")
    ax.plot(*uv(thin(trace.tip[rows])), **TIP, label="needle tip")
    for p, colour, name in ((f, "tab:green", "entry"), (g, "tab:purple", "exit")):
        ax.plot(*uv(p), "o", color=colour, ms=5, label=name)
    heights = uv(trace.tip[rows])[1]
    deepest = float(-heights.min()) if len(heights) else 0.0
    ax.annotate("", xy=(0.0, -arc.bite_depth * 1e3), xytext=(0.0, 0.0),
                arrowprops={"arrowstyle": "<->", "color": "k", "lw": 0.8})
    ax.text(0.04 * half, -0.5 * arc.bite_depth * 1e3, f"bite {deepest:.2f} mm\n(planned {arc.bite_depth * 1e3:.2f})",
            fontsize=7, va="center")
    ax.set_xlim(-half, half)
    ax.set_ylim(-1.15 * arc.bite_depth * 1e3 - 1.0, 0.6 * half)
    ax.set_aspect("equal")
    ax.set_title(f"stitch {i + 1}: chord {arc.chord * 1e3:.1f} mm, r {arc.radius * 1e3:.2f} mm", fontsize=9)
    ax.set_xlabel("along the stitch [mm]", fontsize=8)
    ax.set_ylabel("above the surface [mm]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.3)


def figure_scene(plan: Plan, trace: ShaftTrace, path: Path) -> Path:
    """The plan's scene: overview, the needle at work, and each throw's cross-section (up to MAX_SECTIONS)."""
    n = len(plan.arcs)
    shown = min(n, MAX_SECTIONS)
    fig = new_figure((16, max(6.5, 2.6 * shown)))
    left, middle, right = fig.subfigures(1, 3, width_ratios=[1.25, 1.25, 0.8])
    ax = left.add_subplot(projection="3d")
    _overview(ax, plan, trace)
    ax2 = middle.add_subplot(projection="3d")
    _at_work(ax2, plan, trace)
    for a in (ax, ax2):
        a.set_xlabel("x [m]")
        a.set_ylabel("y [m]")
        a.set_zlabel("z [m]")
        a.tick_params(labelsize=7)
    sections = right.subplots(shown, 1, squeeze=False)[:, 0]
    for i, sax in enumerate(sections):
        _section(sax, plan, trace, i)
    sections[0].legend(loc="upper right", fontsize=7, frameon=False, ncol=2)
    more = f" (first {shown} of {n})" if n > shown else ""
    right.suptitle(f"each throw in its stitch plane{more}", fontsize=10)
    fig.suptitle(f"{plan.loaded.name}: the set-up, the needle at work and the bites (base frame, metres)")
    return save(fig, path, dpi=110)
