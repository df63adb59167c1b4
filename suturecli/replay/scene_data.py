"""What a replay shows, as plain data: the robot's kinematic chain and visual shapes (from its URDF, through
Pinocchio), the joint log q(t), the task's scene (trocar, body wall, tissue, entry/exit points, needle in the
jaw frame), the planned and achieved tip paths, the error traces and the phases.

The page and the MCAP export both read this data; nothing here knows about HTML or ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
import pinocchio as pin

PLOT_POINTS = 1500  # samples per trace drawn under the scene (per-bucket maxima: peaks are kept)
PATH_POINTS = 3000  # points per tip path drawn in the scene


@dataclass
class Log:
    """A folder's CSV: time from the first row [s], joints (N, 8) [rad], tip (N, 3) [m], errors, phases."""

    kind: str  # plan, sim or run
    t_s: np.ndarray
    q: np.ndarray
    tip: np.ndarray
    tip_error_m: np.ndarray
    rcm_error_m: np.ndarray
    phase: list[str]
    needle_force_N: np.ndarray | None = None
    needle_wrench: np.ndarray | None = None  # (N, 3) force [N] in the base frame (sim)
    extra: dict[str, Any] = field(default_factory=dict)


def _matrix(se3: Any) -> list[float]:
    """A Pinocchio SE3 as a row-major 4x4 list."""
    return [float(v) for v in se3.homogeneous.reshape(-1)]


def joint_axis(model: Any, j: int) -> list[float]:
    """The rotation axis of revolute joint j in its own frame (column of its motion subspace)."""
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    J = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL)
    col = J[3:, model.joints[j].idx_v]
    return [float(v) for v in col / np.linalg.norm(col)]


def _shape(obj: Any) -> dict[str, Any] | None:
    """A visual geometry object as a shape record (box, cylinder along z, sphere), or None for meshes."""
    g = obj.geometry
    name = type(g).__name__
    colour = [float(c) for c in obj.meshColor]
    base = {"name": obj.name, "joint": int(obj.parentJoint), "M": _matrix(obj.placement), "rgba": colour}
    if name == "Box":
        return {**base, "type": "box", "size": [float(2 * h) for h in g.halfSide]}
    if name == "Cylinder":
        return {**base, "type": "cylinder", "radius": float(g.radius), "length": float(2 * g.halfLength)}
    if name == "Sphere":
        return {**base, "type": "sphere", "radius": float(g.radius)}
    return None


def robot_data(robot: Any) -> dict[str, Any]:
    """The chain (joint placements, axes, parents) and visual shapes of the robot, for forward kinematics in
    the page: oMi[j] = oMi[parent[j]] * M_j * R(axis_j, q_j), Pinocchio's convention."""
    model = robot.model
    visual = pin.buildGeomFromUrdfString(model, robot.urdf_text, pin.GeometryType.VISUAL)
    joints = [{"name": model.names[j], "parent": int(model.parents[j]), "M": _matrix(model.jointPlacements[j]),
               "axis": joint_axis(model, j), "iq": int(model.joints[j].idx_q)} for j in range(1, model.njoints)]
    shapes = [s for s in (_shape(o) for o in visual.geometryObjects) if s is not None]
    frames = {}
    for name in ("jaw_tip", "instrument_base", "shaft_end", "flange"):
        f = model.frames[model.getFrameId(name)]
        frames[name] = {"joint": int(f.parentJoint), "M": _matrix(f.placement)}
    return {"joints": joints, "shapes": shapes, "frames": frames}


def decimate(x: np.ndarray, n: int) -> np.ndarray:
    """Indices of at most n samples, evenly spread, first and last included."""
    if len(x) <= n:
        return np.arange(len(x))
    return np.unique(np.linspace(0, len(x) - 1, n).astype(int))


def _bucket_max(t: np.ndarray, y: np.ndarray, n: int) -> tuple[list[float], list[float]]:
    """(t, y) with at most n points: the largest |y| of each bucket (a plot keeps its peaks)."""
    if len(y) <= n:
        return t.tolist(), [float(v) if np.isfinite(v) else 0.0 for v in y]
    edges = np.linspace(0, len(y), n + 1).astype(int)
    ts, ys = [], []
    for a, b in pairwise(edges):
        if b <= a:
            continue
        seg = np.nan_to_num(y[a:b])
        k = a + int(np.argmax(np.abs(seg)))
        ts.append(float(t[k]))
        ys.append(float(np.nan_to_num(y[k])))
    return ts, ys


def phase_spans(t_s: np.ndarray, phase: list[str]) -> list[dict[str, Any]]:
    """Consecutive rows of one phase as {name, t0_s, t1_s} (t1_s: the next phase's first row, or the end)."""
    spans: list[dict[str, Any]] = []
    for k, name in enumerate(phase):
        if spans and spans[-1]["name"] == name:
            continue
        if spans:
            spans[-1]["t1_s"] = float(t_s[k])
        spans.append({"name": name, "t0_s": float(t_s[k]), "t1_s": float(t_s[-1])})
    return spans


def scene_objects(loaded: Any) -> dict[str, Any]:
    """Trocar, body wall disc, tissue patch and the stitches' entry/exit points (base frame, metres)."""
    from ..model.geometry import plane_basis
    from ..model.kinematics import needle_points
    from ..planning.body import body_of
    from ..spec.task import surface_point, unit_normal

    task = loaded.task
    body = body_of(task)
    wall_a, wall_b = plane_basis(body.normal)
    n_t = np.asarray(unit_normal(task), dtype=float)
    tis_a, tis_b = plane_basis(n_t)
    entries = np.array([st.entry for st in task.stitches], dtype=float)
    exits = np.array([st.exit for st in task.stitches], dtype=float)
    centre = np.asarray(surface_point(task), dtype=float)
    mid = 0.5 * (entries.mean(axis=0) + exits.mean(axis=0))
    centre = mid - ((mid - centre) @ n_t) * n_t  # the patch centred under the stitches, in the surface plane
    span = float(max(0.04, 2.5 * np.max(np.linalg.norm(np.vstack([entries, exits]) - centre, axis=1))))
    return {
        "trocar": body.trocar.tolist(),
        "wall": {"centre": body.trocar.tolist(), "normal": body.normal.tolist(), "a": wall_a.tolist(),
                 "b": wall_b.tolist(), "radius": float(body.radius_m)},
        "tissue": {"centre": centre.tolist(), "normal": n_t.tolist(), "a": tis_a.tolist(), "b": tis_b.tolist(),
                   "half": span},
        "entries": entries.tolist(),
        "exits": exits.tolist(),
        "needle_in_jaw": needle_points(task.needle).tolist(),
        "needle_radius": float(task.needle.radius),
    }


def replay_data(log: Log, loaded: Any, robot: Any, planned_tip: np.ndarray, title: str) -> dict[str, Any]:
    """Everything the page needs, JSON-ready but for t (N,) and q (its 8 columns): float arrays, shipped whole
    (every CSV row, exact floats) as base64 by the page, never as lists of Python floats (9 per row)."""
    t = log.t_s
    idx = decimate(t, PATH_POINTS)
    pidx = decimate(planned_tip, PATH_POINTS)
    traces = {"tip error [mm]": _bucket_max(t, log.tip_error_m * 1e3, PLOT_POINTS),
              "RCM error [mm]": _bucket_max(t, log.rcm_error_m * 1e3, PLOT_POINTS)}
    if log.needle_force_N is not None:
        traces["needle force [N]"] = _bucket_max(t, log.needle_force_N, PLOT_POINTS)
    return {
        "title": title,
        "kind": log.kind,
        "duration_s": float(t[-1] - t[0]) if len(t) else 0.0,
        "t": t - t[0],
        "q": [log.q[:, i] for i in range(log.q.shape[1])],
        "phases": phase_spans(t - t[0], log.phase),
        "robot": robot_data(robot),
        "scene": scene_objects(loaded),
        "planned_tip": planned_tip[pidx].tolist(),
        "achieved_tip": log.tip[idx].tolist() if log.kind != "plan" else [],
        "traces": traces,
    }
