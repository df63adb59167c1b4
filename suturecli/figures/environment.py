"""Drawing the task's environment in 3-D: the table, the patient and the obstacles (wireframes), and the
closest approach of the arm to them (scene.png, infeasible.png)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from ..spec.environment import obstacle_name
from ..spec.task import Task, patient_box

TABLE_RGBA = (0.55, 0.45, 0.35, 0.18)
PATIENT = "#c46f6f"
OBSTACLE = "#6a5acd"


def _box_edges(center: Any, size: Any) -> list[np.ndarray]:
    c, h = np.asarray(center, dtype=float), 0.5 * np.asarray(size, dtype=float)
    corners = {s: c + h * np.array(s) for s in itertools.product((-1, 1), repeat=3)}
    return [np.stack([corners[a], corners[b]]) for a, b in itertools.combinations(corners, 2)
            if sum(x != y for x, y in zip(a, b)) == 1]


def _cylinder_edges(center: Any, axis: Any, radius: float, length: float) -> list[np.ndarray]:
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    a = np.cross(u, [1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.cross(u, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    th = np.linspace(0.0, 2.0 * np.pi, 40)
    ring = radius * (np.cos(th)[:, None] * a + np.sin(th)[:, None] * b)
    c = np.asarray(center, dtype=float)
    ends = [c + s * 0.5 * length * u + ring for s in (-1.0, 1.0)]
    sides = [np.stack([ends[0][k], ends[1][k]]) for k in range(0, 40, 10)]
    return [*ends, *sides]


def draw_environment(ax: Any, task: Task, around: np.ndarray, half: float) -> None:
    """The table top (a square `half` wide each way around `around`), the patient and the obstacles."""
    z = float(task.environment.table_z_m)
    s = np.array([-half, half])
    X, Y = np.meshgrid(around[0] + s, around[1] + s)
    ax.plot_surface(X, Y, np.full_like(X, z), color=TABLE_RGBA, linewidth=0)
    ax.plot([], [], color=TABLE_RGBA[:3], lw=4, label=f"table (z = {z:g} m)")
    box = patient_box(task)
    for i, e in enumerate(_box_edges(box.center_m, box.size_m)):
        ax.plot(*e.T, color=PATIENT, lw=1.0, axlim_clip=True, label="patient" if i == 0 else None)
    for k, ob in enumerate(task.environment.obstacles):
        edges = (_box_edges(ob.box.center_m, ob.box.size_m) if ob.box is not None else
                 _cylinder_edges(ob.cylinder.center_m, ob.cylinder.axis, ob.cylinder.radius_m, ob.cylinder.length_m))
        for i, e in enumerate(edges):
            ax.plot(*e.T, color=OBSTACLE, lw=1.2, axlim_clip=True,
                    label=obstacle_name(ob, k) if i == 0 else None)


def draw_closest(ax: Any, closest: Any) -> None:
    """The closest approach (planning.collision.Closest): the segment between the two bodies and its length."""
    if closest is None:
        return
    a, b = np.asarray(closest.point_m), np.asarray(closest.other_m)
    ax.plot(*np.stack([a, b]).T, color="tab:orange", lw=2.5, zorder=8,
            label=f"closest: {closest.pair[0]} - {closest.pair[1]} {closest.distance_m * 1e3:.0f} mm")
    ax.scatter(*a, color="tab:orange", s=25, depthshade=False)
