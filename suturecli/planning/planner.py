"""The kinematic suturing pipeline of `suture plan` (docs/method.md "2. Planning a throw").

arc (eq. 24-31) -> jaw targets (eq. 32-33) -> RCM DLS for q1..q5 (eq. 1-7, 19-23) -> wrist solver
for q6..q8 (eq. 34-36) -> tip compensation (eq. 37-38) -> smooth trajectory at the control rate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import InfeasibleError, Where
from ..model.collision import CollisionModel
from ..model.kinematics import Kinematics, needle_tip_offset
from ..model.robot import JOINT_NAMES, Robot, load_robot
from ..spec.task import LoadedTask, surface_point, unit_normal
from .arc import Arc, arc_theta, jaw_frames, plan_arc
from .collision import Sweep, collision_error, sweep
from .docking import insertion, retraction
from .reach import check_reach, start_shortfall
from .segment import DOCK, JawPath, Segment
from .start import start_candidates
from .trajectory import grid_duration, sample_segment, time_law
from .waypoints import SegmentSolver


@dataclass
class Plan:
    """A solved task: waypoints per segment and the sampled joint trajectory with planned tip."""

    loaded: LoadedTask
    robot: Robot
    arcs: list[Arc]
    segments: list[Segment]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tip_d: np.ndarray  # planned needle tip at each sample [m]
    segment_of: np.ndarray  # index into segments of each sample
    phase: np.ndarray  # phase code of each sample (index into segment.PHASES)
    tip_in_jaw: np.ndarray
    pipeline_time_s: float
    waypoint_count: int
    timings: dict[str, float] = field(default_factory=dict)  # stage -> seconds
    clearance: Sweep | None = None  # the closest approaches to the scene and of the arm to itself

    @property
    def trocar(self) -> np.ndarray:
        return np.asarray(self.loaded.task.trocar, dtype=float)

    def suture_span(self) -> tuple[int, int]:
        """(first, last) index of the segments from the first throw to the last (insertion and retraction
        excluded)."""
        idx = [i for i, s in enumerate(self.segments) if s.kind in ("stitch", "transfer")]
        return idx[0], idx[-1]


def _stitch_path(arc: Arc, grasp_rad: float) -> JawPath:
    def path(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return jaw_frames(arc, arc_theta(arc, u), grasp_rad)

    return path


def _transfer_path(arc_a: Arc, arc_b: Arc, grasp_rad: float, normal: np.ndarray, lift_m: float) -> JawPath:
    """From the end of throw a to the start of throw b, clear of the tissue.

    The needle's own rotation is unwound along the throws' arcs (theta runs back from the end of
    a, and from the end of b to its entry, so the wrist retraces orientations the throws already
    proved feasible), the position blends from arc a to arc b, and the jaw rises by
    lift_m sin(pi u) along the tissue normal, lifting the needle out of the tissue. The needle is
    assumed free of the tissue (pulled through and regrasped at the same grasp angle, not modelled).
    """
    path_a, path_b = _stitch_path(arc_a, grasp_rad), _stitch_path(arc_b, grasp_rad)

    def path(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        Ga, Ra = path_a(1.0 - u)
        Gb, Rb = path_b(1.0 - u)
        w = time_law(u)[0]
        G = (1.0 - w)[:, None] * Ga + w[:, None] * Gb + (lift_m * np.sin(np.pi * u))[:, None] * normal
        rel = np.swapaxes(Ra, 1, 2) @ Rb
        R = np.stack([Ra[i] @ pin.exp3(wi * pin.log3(rel[i])) for i, wi in enumerate(w)])
        return G, R

    return path


def _build_segments(loaded: LoadedTask, arcs: list[Arc]) -> list[Segment]:
    task = loaded.task
    grasp = math.radians(task.needle.grasp_deg)
    t_hat = unit_normal(task)
    s = task.motion.waypoints
    segs: list[Segment] = []
    for i, arc in enumerate(arcs):
        if i > 0:
            lift = task.motion.clearance_m + arcs[i - 1].bite_depth + arc.bite_depth
            path = _transfer_path(arcs[i - 1], arc, grasp, t_hat, lift)
            w = task.motion.transfer_waypoints
            segs.append(
                Segment("transfer", f"transfer {i}-{i + 1}", i, task.motion.transfer_duration_s,
                        np.arange(w + 1) / w, path)
            )
        segs.append(
            Segment("stitch", f"stitch {i + 1}", i, task.motion.stitch_duration_s, np.arange(s + 1) / s,
                    _stitch_path(arc, grasp))
        )
    return segs


def _solve_segments(solver: SegmentSolver, segs: list[Segment], q0: np.ndarray) -> None:
    q_prev = q0
    for seg in segs:
        G, R = seg.jaw_path(seg.u)
        try:
            seg.q, seg.comp_errors = solver.solve(G, R, q_prev, seg.label)
        except InfeasibleError as exc:
            raise locate_in_segment(exc, seg, G) from None
        q_prev = seg.q[-1]


def locate_in_segment(exc: InfeasibleError, seg: Segment, G: np.ndarray | None = None) -> InfeasibleError:
    """The error located in `seg`: its label and throw, and for a waypoint its jaw target and the time since
    the segment began (the inverse of the segment's time law at the waypoint's path parameter)."""
    w = exc.where.waypoint
    extra: dict = {"segment": seg.label, "stitch": seg.stitch + 1, "waypoints": len(seg.u) - 1}
    if w is not None and 0 <= w < len(seg.u):
        tau = np.linspace(0.0, 1.0, 2001)
        extra["segment_time_s"] = float(np.interp(seg.u[w], seg.law(tau)[0], tau)) * seg.duration_s
        if G is not None:
            extra["point_m"] = tuple(float(v) for v in G[w])
    return exc.locate(**extra)


def _dock_to_dock(kin: Kinematics, solver: SegmentSolver, loaded: LoadedTask, arcs: list[Arc],
                  suture: list[Segment]) -> list[Segment]:
    """The solved throws and transfers wrapped in the insertion before and the retraction after them."""
    task = loaded.task
    first, last = suture[0], suture[-1]
    try:
        ins = insertion(kin, loaded, first.q[0])
    except InfeasibleError as exc:
        raise exc.locate(segment="insert", stitch=1) from None
    # The needle backs out as between throws: a transfer from the last throw back to its own first pose.
    arc = arcs[last.stitch]
    lift = task.motion.clearance_m + 2.0 * arc.bite_depth
    w = task.motion.transfer_waypoints
    unwind = Segment("retract", "retract (needle out)", last.stitch, task.motion.transfer_duration_s,
                     np.arange(w + 1) / w,
                     _transfer_path(arc, arc, math.radians(task.needle.grasp_deg), unit_normal(task), lift))
    _solve_segments(solver, [unwind], last.q[-1])
    try:
        out = retraction(kin, loaded, unwind.q[-1], last.stitch)
    except InfeasibleError as exc:
        raise exc.locate(segment="retract", stitch=last.stitch + 1) from None
    return [*ins, *suture, unwind, *out]


def sample_segments(kin: Kinematics, plan_segs: list[Segment], rate_hz: float, tip_in_jaw: np.ndarray):
    """(t, q, qd, qdd, tip_d, segment_of, phase) of solved segments chained on the control-rate grid.

    Each segment is sampled straight into arrays of the whole plan (a 20-throw plan has 224 000 samples:
    per-segment pieces concatenated at the end would hold every array twice).
    """
    dt = 1.0 / rate_hz
    counts = []
    for i, seg in enumerate(plan_segs):
        seg.duration_s = grid_duration(seg.duration_s, rate_hz)
        n = round(seg.duration_s * rate_hz)
        counts.append(n + 1 if i == len(plan_segs) - 1 else n)
    total = sum(counts)
    t, tip_d = np.empty(total), np.empty((total, 3))
    seg_of, phase = np.empty(total, dtype=int), np.empty(total, dtype=int)
    q = qd = qdd = None
    t0, a = 0.0, 0
    for i, (seg, n) in enumerate(zip(plan_segs, counts)):
        T, b = seg.duration_s, a + n
        k = np.arange(n)
        smp = sample_segment(seg.u, seg.q, T, k * dt, seg.law)
        if q is None:
            q, qd, qdd = (np.empty((total, smp.q.shape[1])) for _ in range(3))
        if seg.jaw_path is None:  # a joint-space segment: its jaw is where its joints put it
            poses = kin.poses(smp.q)
            tip_d[a:b] = poses.p_base_jaw + poses.R_base_jaw @ tip_in_jaw
        else:
            G, R = seg.jaw_path(smp.u)
            tip_d[a:b] = G + R @ tip_in_jaw
        t[a:b] = t0 + k * dt
        q[a:b], qd[a:b], qdd[a:b] = smp.q, smp.qd, smp.qdd
        seg_of[a:b], phase[a:b] = i, seg.phase
        t0, a = t0 + T, b
    phase[0] = phase[-1] = DOCK  # the sequence starts and ends at rest on a dock pose
    return t, q, qd, qdd, tip_d, seg_of, phase


def _check_transfers(loaded: LoadedTask, segs: list[Segment], t: np.ndarray, q: np.ndarray, tip_d: np.ndarray,
                     seg_of: np.ndarray) -> None:
    """Outside the throws (insertion, transfers, retraction) the planned needle tip stays out of the tissue."""
    for i, seg in enumerate(segs):
        if seg.kind == "stitch":
            continue
        rows = np.flatnonzero(seg_of == i)
        height = surface_height(loaded, tip_d[rows])
        k = int(np.argmin(height))
        if -float(height[k]) > 1e-6:
            row = int(rows[k])
            raise InfeasibleError(
                f"{seg.label} at t = {t[row]:.3f} s: the needle tip would pass {-height[k] * 1e3:.2f} mm into the "
                f"tissue outside a throw", "tissue",
                Where(segment=seg.label, stitch=seg.stitch + 1, time_s=float(t[row]),
                      point_m=tuple(float(v) for v in tip_d[row])),
                f"raise motion.clearance_m (now {loaded.task.motion.clearance_m:g} m)", q[row])


def _check_speed(plan_segs: list[Segment], t: np.ndarray, q: np.ndarray, qd: np.ndarray, seg_of: np.ndarray,
                 robot: Robot) -> None:
    vmax = robot.limits.velocity
    ratio = np.abs(qd) / vmax
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] > 1.0:
        seg = plan_segs[int(seg_of[k])]
        key = {"stitch": "motion.stitch_duration_s", "transfer": "motion.transfer_duration_s"}.get(
            seg.kind, "docking.speed_m_s")
        steps = np.abs(np.diff(seg.q[:, j])) if len(seg.q) > 1 else np.zeros(1)
        w = int(np.argmax(steps))
        if steps[w] > math.pi:  # a branch flip: the joint turns by about a full turn between two waypoints
            raise InfeasibleError(
                f"{seg.label} at t = {t[k]:.3f} s: {JOINT_NAMES[j]} turns by {math.degrees(steps[w]):.0f} deg between "
                f"waypoints {w} and {w + 1} (a branch flip of the solution, not a speed a longer duration fixes)",
                "speed", Where(segment=seg.label, stitch=seg.stitch + 1, waypoint=w, time_s=float(t[k])),
                None, q[k])
        raise InfeasibleError(
            f"{seg.label} at t = {t[k]:.3f} s: {JOINT_NAMES[j]} needs {math.degrees(abs(qd[k, j])):.1f} deg/s, "
            f"above its {math.degrees(vmax[j]):.0f} deg/s limit by {math.degrees(abs(qd[k, j]) - vmax[j]):.1f} deg/s",
            "speed", Where(segment=seg.label, stitch=seg.stitch + 1, time_s=float(t[k])),
            f"set {key} to at least {seg.duration_s * ratio[k, j] * 1.05:.2f} s" if key.startswith("motion")
            else f"lower {key}", q[k])


def _check_collisions(loaded: LoadedTask, robot: Robot, segs: list[Segment], t: np.ndarray, q: np.ndarray,
                      qd: np.ndarray, qdd: np.ndarray, seg_of: np.ndarray) -> Sweep:
    """Every link clear of the scene and of itself over the whole plan (planning/collision.py)."""
    model = CollisionModel(robot, loaded.task)
    result = sweep(model, t, q, qd, qdd)
    if result.violation is not None:
        seg = segs[int(seg_of[result.violation[0]])]
        raise collision_error(model, result, t, q, Where(segment=seg.label, stitch=seg.stitch + 1), seg.label)
    return result


def plan_collisions(plan: Plan) -> Sweep:
    """The collision check of a plan made with `collisions=False` (raises InfeasibleError `collision`)."""
    return _check_collisions(plan.loaded, plan.robot, plan.segments, plan.t, plan.q, plan.qd, plan.qdd,
                             plan.segment_of)


def plan_task(loaded: LoadedTask, kin: Kinematics | None = None, collisions: bool = True) -> Plan:
    """Solve a validated task into a smooth, RCM-respecting 8-joint trajectory.

    kin: the kinematics of the task's robot, to reuse across plans of one robot (its reach figures are
    computed once per Kinematics); None loads the task's robot. collisions: False skips the collision
    check (benchmarks only).
    """
    task = loaded.task
    if kin is None:
        kin = Kinematics(load_robot(task.robot, loaded.source.parent if loaded.source else None))
    robot = kin.robot
    t_start = time.perf_counter()
    t_hat = unit_normal(task)
    overshoot = math.radians(task.needle.overshoot_deg)
    arcs = [plan_arc(np.asarray(s.entry), np.asarray(s.exit), task.needle.radius, t_hat, overshoot)
            for s in task.stitches]
    tip_in_jaw = needle_tip_offset(task.needle.radius, math.radians(task.needle.grasp_deg))
    check_reach(kin, loaded, [a.center for a in arcs])
    segs = _build_segments(loaded, arcs)
    solver = SegmentSolver(kin, loaded)
    G0, _ = segs[0].jaw_path(np.array([0.0]))
    candidates = start_candidates(kin, G0[0], solver.trocar)
    if not candidates:
        raise InfeasibleError(
            f"stitch 1, waypoint 0: no arm configuration puts the shaft through the trocar "
            f"{list(task.trocar)} and the wrist at {np.round(G0[0], 4).tolist()} m (out of reach): "
            f"{start_shortfall(kin, G0[0], solver.trocar)}", "reach",
            Where(segment="stitch 1", stitch=1, waypoint=0, waypoints=len(segs[0].u) - 1, segment_time_s=0.0,
                  point_m=tuple(float(v) for v in G0[0])),
            "move the trocar or the stitch closer to the robot")
    t_start_found = time.perf_counter()
    failure: InfeasibleError | None = None
    for q0 in candidates:
        try:
            _solve_segments(solver, segs, q0)
            all_segs = _dock_to_dock(kin, solver, loaded, arcs, segs)
            failure = None
            break
        except InfeasibleError as exc:
            failure = failure or exc
    if failure is not None:
        raise failure
    segs = all_segs
    t_solved = time.perf_counter()
    t, q, qd, qdd, tip_d, seg_of, phase = sample_segments(kin, segs, task.motion.rate_hz, tip_in_jaw)
    _check_transfers(loaded, segs, t, q, tip_d, seg_of)
    _check_speed(segs, t, q, qd, seg_of, robot)
    t_sampled = time.perf_counter()
    clearance = (_check_collisions(loaded, robot, segs, t, q, qd, qdd, seg_of)
                 if collisions else None)
    t_end = time.perf_counter()
    timings = {
        "start_search_s": t_start_found - t_start,
        "waypoints_s": t_solved - t_start_found,
        "trajectory_s": t_sampled - t_solved,
        "collision_s": t_end - t_sampled,
    }
    return Plan(loaded, robot, arcs, segs, t, q, qd, qdd, tip_d, seg_of, phase, tip_in_jaw, t_end - t_start,
                sum(len(s.u) for s in segs), timings, clearance)


def surface_height(loaded: LoadedTask, points: np.ndarray) -> np.ndarray:
    """Signed height of points above the tissue surface [m]."""
    task = loaded.task
    return (points - surface_point(task)) @ unit_normal(task)
