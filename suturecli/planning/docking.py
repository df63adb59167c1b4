"""Docking, insertion and retraction (docs/method.md "3. The surgical sequence"; task sections `docking`, `body`).

For a throw whose first pose has its shaft through the trocar, the port's line L runs from the trocar
along that shaft. The instrument docks on L outside the body with the wrist straight, inserts along L
until the wrist-pitch axis is high enough above the tissue that nothing distal can touch it (and at
least `docking.cannula_m` past the trocar), opens the wrist there, and moves on along L to the throw.
Retraction mirrors it from the last throw: the needle backs out to the throw's first pose (as between
throws), the shaft draws back along L, the wrist closes, and the instrument withdraws to its dock pose.

The straight wrist is rolled so that its jaw x axis points into the body: every needle point then lies
at or above the jaw tip, the jaw tip is the first point to cross the wall and it crosses on L, at the
trocar. Along L the instrument moves rigidly (fixed jaw orientation), so the jaw target is a straight
line and its joints come from the line task (`planning.line`) and the wrist solver (eq. 34).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import InfeasibleError, Where
from ..model.kinematics import Kinematics, needle_points
from ..model.robot import JOINT_NAMES
from ..spec.task import LoadedTask, surface_point, unit_normal
from .body import NEEDLE_SAMPLES, body_of
from .line import Line, line_through, solve_on_line
from .segment import JawPath, Segment
from .trajectory import cruise_law, quintic_duration, time_law
from .wrist import solve_wrist

WAYPOINT_SPACING_M = 0.002  # line waypoints (the spline between them stays on L to ~1e-10 m)
RAMP_S = 1.0  # speed ramp at each end of a move along the line [s]
WRIST_SPEED_FRACTION = 0.5  # wrist opening and closing at this fraction of the joint speed limits
WRIST_MIN_S = 1.0


class PortApproach(NamedTuple):
    """Where one throw's instrument docks, opens its wrist and reaches its first pose, along L."""

    line: Line
    depth_suture: float  # P_tool past the trocar at the throw's first pose [m]
    depth_open: float  # where the wrist opens (insertion) or closes (retraction) [m]
    depth_dock: float  # P_tool at the dock pose (negative: outside the body) [m]
    R_dock: np.ndarray  # (3, 3) jaw orientation with the wrist straight


def _straight_offsets(kin: Kinematics, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw axis and jaw tip relative to P_tool in the jaw frame with the wrist straight (robot constants)."""
    qs = np.array(q, dtype=float)
    qs[6:] = 0.0
    pose = kin.pose(qs)
    Rt = pose.R_base_jaw.T
    return Rt @ (pose.p_base_yaw - pose.p_base_tool), Rt @ (pose.p_base_jaw - pose.p_base_tool)


def port_approach(kin: Kinematics, loaded: LoadedTask, q_suture: np.ndarray, label: str) -> PortApproach:
    """Docking geometry of the throw whose first pose is q_suture (its shaft through the trocar)."""
    task = loaded.task
    body = body_of(task)
    pose = kin.pose(q_suture)
    line = line_through(body.trocar, pose.p_base_tool - pose.p_base_P)
    u = line.u
    depth_s = float((pose.p_base_tool - body.trocar) @ u)
    k = float(body.normal @ u)  # < 0: the shaft points into the body
    t_hat = unit_normal(task)
    tu = float(t_hat @ u)
    if k > -1e-6 or tu > -1e-6:
        raise InfeasibleError(f"{label}: the shaft at the first pose does not point into the body and towards the "
                              f"tissue", "docking", Where(segment=label), "move the trocar above the stitch", q_suture)
    # Insert until the wrist-pitch axis is this high above the tissue: nothing distal (wrist, jaws,
    # needle) reaches further than `reach` from it, so the wrist can open without touching tissue.
    o_yaw, o_jaw = _straight_offsets(kin, q_suture)
    reach = float(np.linalg.norm(o_jaw)) + 2.0 * task.needle.radius
    clear_h = reach + task.motion.clearance_m
    h_trocar = float(t_hat @ (body.trocar - surface_point(task)))
    depth_open = min(depth_s, (h_trocar - clear_h) / -tu)
    if depth_open < task.docking.cannula_m:
        raise InfeasibleError(
            f"{label}: the wrist must open at least docking.cannula_m = {task.docking.cannula_m * 1e3:.1f} mm past the "
            f"trocar and {clear_h * 1e3:.1f} mm above the tissue (reach of jaws and needle plus motion.clearance_m), "
            f"but the trocar is only {h_trocar * 1e3:.1f} mm above the tissue", "docking", Where(segment=label),
            "raise the trocar or lower docking.cannula_m or motion.clearance_m", q_suture)
    R_dock = _dock_orientation(u, body.normal, pose.R_base_jaw)
    needle = needle_points(task.needle, NEEDLE_SAMPLES)
    offsets = np.vstack([np.zeros(3), o_yaw, o_jaw, o_jaw + needle])  # relative to P_tool, jaw frame
    lowest = float(np.min(offsets @ R_dock.T @ body.normal))
    depth_dock = (task.docking.standoff_m - lowest) / k
    return PortApproach(line, depth_s, depth_open, depth_dock, R_dock)


def _dock_orientation(u: np.ndarray, n_wall: np.ndarray, R_hint: np.ndarray) -> np.ndarray:
    """Straight-wrist jaw frame (z8 = u) with x8 pointing into the body, so the needle (which lies on the
    -x8 side of the jaw tip) stays at or above the jaw tip relative to the wall."""
    n_perp = n_wall - (n_wall @ u) * u
    if np.linalg.norm(n_perp) > 1e-9:
        x8 = -n_perp / np.linalg.norm(n_perp)
    else:  # shaft along the wall normal: every roll is as good; keep the throw's own
        x8 = R_hint[:, 0] - (R_hint[:, 0] @ u) * u
        x8 /= np.linalg.norm(x8)
    return np.stack([x8, np.cross(u, x8), u], axis=1)


def _line_jaw_path(G_a: np.ndarray, R: np.ndarray, u: np.ndarray, length: float) -> JawPath:
    """Rigid translation of the jaw pose (G_a, R) by `length` along u as the path parameter runs 0 -> 1."""
    def path(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(s, dtype=float)
        return G_a + np.multiply.outer(s * length, u), np.broadcast_to(R, (len(s), 3, 3))

    return path


def _line_duration(length: float, speed: float, rate_hz: float) -> tuple[float, float]:
    """(duration on the control grid, ramp fraction): cruise at `speed`, smooth ramps of RAMP_S (shorter
    for a short move), never faster than `speed`."""
    ramp = min(RAMP_S, length / speed)
    T = math.ceil((length / speed + ramp) * rate_hz - 1e-9) / rate_hz
    return T, ramp / T


def _solve_line(kin: Kinematics, q_from: np.ndarray, approach: PortApproach, depths: np.ndarray,
                R_jaw: np.ndarray, label: str) -> np.ndarray:
    """Joints at each depth along L (solved in the given order, each from the last), jaw orientation R_jaw."""
    lim = kin.robot.limits
    lo, hi = lim.lower[5:], lim.upper[5:]
    q = np.array(q_from, dtype=float)
    out = np.empty((len(depths), 8))
    for i, d in enumerate(depths):
        where = f"{label}, {d * 1e3:.1f} mm along the port: "
        q = solve_on_line(kin, q, approach.line, float(d), where=where)
        kin.pose(q)  # forward kinematics for R_0^6'
        q_prev6 = q[5]
        q[5:] = solve_wrist(kin.R_base_6prime(), R_jaw, q[5:], lo, hi, where, check=False).q
        if i and abs(q[5] - q_prev6) > 0.5:  # the roll ran into its +-270 deg travel: the solver took another turn
            raise InfeasibleError(f"{where}joint_6 would have to turn past its +-{math.degrees(hi[0]):.0f} deg limit to "
                                  f"keep the instrument's roll along the port", "joint_limit",
                                  Where(segment=label, point_m=tuple(approach.line.point(float(d)).tolist())),
                                  "move the trocar or the stitch", q)
        out[i] = q
    _check_joint_limits(out, kin, label)
    return out


def _check_joint_limits(Q: np.ndarray, kin: Kinematics, label: str) -> None:
    lo, hi = kin.robot.limits.lower, kin.robot.limits.upper
    out = (Q < lo) | (Q > hi)
    if out.any():
        w, j = (int(v) for v in np.argwhere(out)[0])
        raise InfeasibleError(f"{label}: {JOINT_NAMES[j]} needs {math.degrees(Q[w, j]):.1f} deg on the way to the "
                              f"port, beyond its limit +-{math.degrees(hi[j]):.0f} deg",
                              "wrist_limit" if j >= 6 else "joint_limit", Where(segment=label),
                              "move the trocar or the robot", Q[w])


def line_segment(kin: Kinematics, loaded: LoadedTask, approach: PortApproach, q_near: np.ndarray, d_from: float,
                 d_to: float, R_jaw: np.ndarray, kind: str, label: str, stitch: int, solve_from_end: bool) -> Segment:
    """A move of the rigid instrument along L from depth d_from to d_to at `docking.speed_m_s`.

    Waypoints are solved starting from q_near at d_to when solve_from_end (the insertion, which must
    end exactly on the throw's first pose), else at d_from.
    """
    task = loaded.task
    length = abs(d_to - d_from)
    n = max(10, math.ceil(length / WAYPOINT_SPACING_M)) + 1
    s = np.linspace(0.0, 1.0, n)
    depths = d_from + s * (d_to - d_from)
    if solve_from_end:
        q = _solve_line(kin, q_near, approach, depths[::-1], R_jaw, label)[::-1].copy()
    else:
        q = _solve_line(kin, q_near, approach, depths, R_jaw, label)
    G_a = kin.pose(q[0]).p_base_jaw
    T, rho = _line_duration(length, task.docking.speed_m_s, task.motion.rate_hz)
    path = _line_jaw_path(G_a, R_jaw, approach.line.u, d_to - d_from)
    return Segment(kind, label, stitch, T, s, path, q, [], cruise_law(rho), approach.line)


def wrist_segment(kin: Kinematics, loaded: LoadedTask, q_from: np.ndarray, wrist_to: np.ndarray, kind: str,
                  label: str, stitch: int, line: Line) -> Segment:
    """Open or close the wrist (q6..q8 from q_from's to wrist_to) with the arm holding on the line.

    Timed so that no point of the jaws or the needle moves faster than `docking.speed_m_s` (the quintic law
    peaks at 15/8 of the mean speed), nor any joint faster than WRIST_SPEED_FRACTION of its limit.
    """
    vmax = kin.robot.limits.velocity[5:]
    dq = np.asarray(wrist_to) - q_from[5:]
    s = np.linspace(0.0, 1.0, 11)
    q = np.repeat(q_from[None, :], len(s), axis=0)
    q[:, 5:] = q_from[5:] + s[:, None] * dq  # linear in s: the spline reproduces it, timed by the quintic law
    task = loaded.task
    needle = needle_points(task.needle, NEEDLE_SAMPLES)
    fine = q_from + np.linspace(0.0, 1.0, 41)[:, None] * (q[-1] - q_from)
    pts = np.array([[p.p_base_jaw, *(p.p_base_jaw + needle @ p.R_base_jaw.T)] for p in map(kin.pose, fine)])
    path_m = float(np.linalg.norm(np.diff(pts, axis=0), axis=2).sum(axis=0).max())
    T = max(WRIST_MIN_S, quintic_duration(path_m, task.docking.speed_m_s),
            float(np.max(quintic_duration(np.abs(dq), WRIST_SPEED_FRACTION * vmax))))
    return Segment(kind, label, stitch, T, s, None, q, [], time_law, line)


def _straight_wrist(kin: Kinematics, q_arm: np.ndarray, R_dock: np.ndarray, q6_near: float) -> np.ndarray:
    """q6..q8 of the straight wrist at R_dock for the arm pose q_arm (q6 on the turn nearest q6_near)."""
    kin.pose(q_arm)
    M = kin.R_base_6prime().T @ R_dock
    q6 = math.atan2(M[1, 0], M[0, 0])
    lim = kin.robot.limits
    turns = [q6 + 2.0 * math.pi * k for k in (-1, 0, 1)]
    inside = [v for v in turns if lim.lower[5] <= v <= lim.upper[5]]
    q6 = min(inside or turns, key=lambda v: abs(v - q6_near))
    return np.array([q6, 0.0, 0.0])


def insertion(kin: Kinematics, loaded: LoadedTask, q_first: np.ndarray) -> list[Segment]:
    """Dock pose -> straight insertion -> wrist opens -> along L to the first throw's first pose q_first."""
    ap = port_approach(kin, loaded, q_first, "insertion")
    R_first = kin.pose(q_first).R_base_jaw
    segs: list[Segment] = []
    q_open = q_first
    if ap.depth_suture - ap.depth_open > 1e-9:
        final = line_segment(kin, loaded, ap, q_first, ap.depth_open, ap.depth_suture, R_first, "insert",
                             "insert (to stitch 1)", 0, solve_from_end=True)
        q_open = final.q[0]
        segs.append(final)
    straight = _straight_wrist(kin, q_open, ap.R_dock, q_open[5])
    q_open_straight = np.concatenate([q_open[:5], straight])
    outer = line_segment(kin, loaded, ap, q_open_straight, ap.depth_dock, ap.depth_open, ap.R_dock, "insert",
                         "insert (straight)", 0, solve_from_end=True)
    wrist = wrist_segment(kin, loaded, outer.q[-1], q_open[5:], "insert", "insert (wrist opens)", 0, ap.line)
    return [outer, wrist, *segs]


def retraction(kin: Kinematics, loaded: LoadedTask, q_last_start: np.ndarray, stitch: int) -> list[Segment]:
    """From the last throw's first pose (needle out, tip at the entry): back along L to the depth where the
    wrist closes, the wrist closes, and the straight instrument withdraws along L to its dock pose."""
    ap = port_approach(kin, loaded, q_last_start, "retraction")
    R_start = kin.pose(q_last_start).R_base_jaw
    segs: list[Segment] = []
    q_open = q_last_start
    if ap.depth_suture - ap.depth_open > 1e-9:
        back = line_segment(kin, loaded, ap, q_last_start, ap.depth_suture, ap.depth_open, R_start, "retract",
                            "retract (along the port)", stitch, solve_from_end=False)
        q_open = back.q[-1]
        segs.append(back)
    straight = _straight_wrist(kin, q_open, ap.R_dock, q_open[5])
    wrist = wrist_segment(kin, loaded, q_open, straight, "retract", "retract (wrist closes)", stitch, ap.line)
    outer = line_segment(kin, loaded, ap, wrist.q[-1], ap.depth_open, ap.depth_dock, ap.R_dock, "retract",
                         "retract (straight)", stitch, solve_from_end=False)
    return [*segs, wrist, outer]
