"""The kinematic suturing pipeline of `suture plan` (DESIGN.md steps 1-6).

arc (eq. 24-31) -> jaw targets (eq. 32-33) -> RCM DLS for q1..q5 (eq. 1-7, 19-23) -> wrist solver
for q6..q8 (eq. 34-36) -> tip compensation (eq. 37-38) -> smooth trajectory at the control rate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .arc import Arc, jaw_frames, plan_arc
from .compensation import compensate_tip
from .errors import InfeasibleError
from .kinematics import ARM_DOF, Kinematics, needle_tip_offset
from .rcm import solve_rcm_position
from .robot import JOINT_NAMES, Robot, load_robot
from .start import start_candidates
from .task import LoadedTask, surface_point, unit_normal
from .trajectory import grid_duration, sample_segment, time_law
from .wrist import solve_wrist

RCM_TOL_M = 1e-10  # residual of the per-waypoint RCM solve, 1e4 below the acceptance limit
JawPath = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # u (N,) -> G (N,3), R_d (N,3,3)


@dataclass
class Segment:
    """One throw or one transfer between throws, solved at its waypoints."""

    kind: str  # "stitch" | "transfer"
    label: str
    stitch: int  # index of the throw (for a transfer: the throw it leads to)
    duration_s: float
    u: np.ndarray  # waypoint path parameters in [0, 1]
    jaw_path: JawPath
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 8)))
    comp_errors: list[np.ndarray] = field(default_factory=list)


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
    tip_in_jaw: np.ndarray
    pipeline_time_s: float
    waypoint_count: int
    timings: dict[str, float] = field(default_factory=dict)  # stage -> seconds

    @property
    def trocar(self) -> np.ndarray:
        return np.asarray(self.loaded.task.trocar, dtype=float)


def _stitch_path(arc: Arc, grasp_rad: float) -> JawPath:
    def path(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = arc.theta_entry + np.asarray(u) * (arc.theta_end - arc.theta_entry)
        return jaw_frames(arc, theta, grasp_rad)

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
        rel = Rotation.from_matrix(np.swapaxes(Ra, 1, 2) @ Rb).as_rotvec()
        R = Ra @ Rotation.from_rotvec(rel * w[:, None]).as_matrix()
        return G, R

    return path


class WaypointSolver:
    """Steps 3-5 for one waypoint: RCM position + wrist, inside the compensation loop."""

    def __init__(self, kin: Kinematics, loaded: LoadedTask) -> None:
        task = loaded.task
        self.kin = kin
        self.trocar = np.asarray(task.trocar, dtype=float)
        self.sigma0 = task.damping.sigma0
        self.p_s = task.damping.p_s
        self.tol = task.compensation.tol_m
        self.max_iter = task.compensation.max_iterations
        self.min_insertion = task.acceptance.min_insertion_m
        self.lim = kin.robot.limits
        self.model = kin.model
        self._warm = []

    def reset(self) -> None:
        """Forget the warm starts (before a new start configuration)."""
        self._warm: list[list[np.ndarray]] = []

    def _guess(self, k: int, fallback: np.ndarray) -> np.ndarray:
        # Iteration k starts from iteration k of the previous waypoints, extrapolated quadratically:
        # the arm joints move ~5 mrad per waypoint on a curved path, and a quadratic guess leaves a
        # residual of ~1e-7 m that a single Newton step removes.
        if k >= len(self._warm):
            return fallback
        h = self._warm[k]
        if len(h) == 3:
            return 3.0 * (h[2] - h[1]) + h[0]
        return 2.0 * h[1] - h[0] if len(h) == 2 else h[0]

    def _remember(self, k: int, q: np.ndarray) -> None:
        if k >= len(self._warm):
            self._warm.append([q])
        else:
            self._warm[k] = [*self._warm[k][-2:], q]

    def solve(self, q_prev: np.ndarray, G: np.ndarray, R_d: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
        """Joints putting the jaw tip at G with orientation R_d, and the compensation errors."""
        state = {"q": q_prev, "k": 0, "lam": 0.0}
        kin, lo, hi = self.kin, self.lim.lower[5:], self.lim.upper[5:]

        def place(cmd: np.ndarray) -> np.ndarray:
            k = state["k"]
            try:
                sol = solve_rcm_position(kin, self._guess(k, state["q"]), cmd, self.trocar, self.sigma0,
                                         self.p_s, tol=RCM_TOL_M, max_iter=8, where=where)
            except InfeasibleError:
                # The extrapolated guess can overshoot where the path bends sharply in joint space;
                # restart from the last solution, which is known to lie on the right branch.
                sol = solve_rcm_position(kin, state["q"], cmd, self.trocar, self.sigma0, self.p_s,
                                         tol=RCM_TOL_M, max_iter=200, where=where)
            q = sol.q
            w = solve_wrist(kin.R_base_6prime(), R_d, state["q"][5:8], lo, hi, where, check=False)
            q[5:8] = w.q
            state.update(q=q, lam=sol.lam, k=k + 1)
            self._remember(k, q)
            return q

        comp = compensate_tip(place, kin.jaw_tip, G, self.tol, self.max_iter, where)
        self._check(comp.q, state["lam"], R_d, where)
        return comp.q, comp.errors

    def _check(self, q: np.ndarray, lam: float, R_d: np.ndarray, where: str) -> None:
        # eq. 36 on the converged waypoint: the jaw orientation must match R_d.
        R_err = float(np.linalg.norm(self.kin.pose(q).R_base_jaw - R_d))
        if R_err > 1e-9:
            raise InfeasibleError(f"{where}jaw orientation residual {R_err:.1e} (eq. 36) exceeds 1e-9")
        lo, hi = self.lim.lower, self.lim.upper
        for j in range(ARM_DOF):
            if q[j] < lo[j] or q[j] > hi[j]:
                over = max(lo[j] - q[j], q[j] - hi[j])
                raise InfeasibleError(
                    f"{where}{JOINT_NAMES[j]} needs {math.degrees(q[j]):.1f} deg, beyond its limit "
                    f"+-{math.degrees(hi[j]):.0f} deg by {math.degrees(over):.1f} deg"
                )
        shaft = self.kin.robot.shaft_length_m
        insertion = (1.0 - lam) * shaft
        if lam <= 0.0 or insertion < self.min_insertion:
            raise InfeasibleError(
                f"{where}the wrist-pitch axis is only {insertion * 1e3:.1f} mm past the trocar; "
                f"acceptance.min_insertion_m needs {self.min_insertion * 1e3:.1f} mm (move the trocar or the stitch)"
            )


def _build_segments(loaded: LoadedTask, arcs: list[Arc], tip_in_jaw: np.ndarray) -> list[Segment]:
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


def _solve_segments(solver: WaypointSolver, segs: list[Segment], q0: np.ndarray) -> None:
    q_prev = q0
    for seg in segs:
        G, R = seg.jaw_path(seg.u)
        qs = np.empty((len(seg.u), 8))
        seg.comp_errors = []
        for k in range(len(seg.u)):
            where = f"{seg.label}, waypoint {k}/{len(seg.u) - 1}: "
            q_prev, errs = solver.solve(q_prev, G[k], R[k], where)
            qs[k] = q_prev
            seg.comp_errors.append(errs)
        seg.q = qs


def _sample(plan_segs: list[Segment], rate_hz: float, tip_in_jaw: np.ndarray):
    ts, qs, qds, qdds, tips, idx = [], [], [], [], [], []
    t0 = 0.0
    dt = 1.0 / rate_hz
    for i, seg in enumerate(plan_segs):
        T = grid_duration(seg.duration_s, rate_hz)
        seg.duration_s = T
        n = round(T * rate_hz)
        last = i == len(plan_segs) - 1
        k = np.arange(n + 1 if last else n)
        smp = sample_segment(seg.u, seg.q, T, k * dt)
        G, R = seg.jaw_path(smp.u)
        ts.append(t0 + k * dt)
        qs.append(smp.q)
        qds.append(smp.qd)
        qdds.append(smp.qdd)
        tips.append(G + R @ tip_in_jaw)
        idx.append(np.full(len(k), i))
        t0 += T
    cat = np.concatenate
    return cat(ts), cat(qs), cat(qds), cat(qdds), cat(tips), cat(idx)


def _check_speed(plan_segs: list[Segment], t: np.ndarray, qd: np.ndarray, seg_of: np.ndarray, robot: Robot) -> None:
    vmax = robot.limits.velocity
    ratio = np.abs(qd) / vmax
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] > 1.0:
        seg = plan_segs[int(seg_of[k])]
        key = "stitch_duration_s" if seg.kind == "stitch" else "transfer_duration_s"
        raise InfeasibleError(
            f"{seg.label} at t = {t[k]:.3f} s: {JOINT_NAMES[j]} needs {math.degrees(abs(qd[k, j])):.1f} deg/s, "
            f"above its {math.degrees(vmax[j]):.0f} deg/s limit by {math.degrees(abs(qd[k, j]) - vmax[j]):.1f} deg/s; "
            f"set motion.{key} to at least {seg.duration_s * ratio[k, j] * 1.05:.2f} s"
        )


def plan_task(loaded: LoadedTask) -> Plan:
    """Solve a validated task into a smooth, RCM-respecting 8-joint trajectory."""
    task = loaded.task
    robot = load_robot(task.robot, loaded.source.parent if loaded.source else None)
    kin = Kinematics(robot)
    t_start = time.perf_counter()
    t_hat = unit_normal(task)
    overshoot = math.radians(task.needle.overshoot_deg)
    arcs = [plan_arc(np.asarray(s.entry), np.asarray(s.exit), task.needle.radius, t_hat, overshoot)
            for s in task.stitches]
    tip_in_jaw = needle_tip_offset(task.needle.radius, math.radians(task.needle.grasp_deg))
    segs = _build_segments(loaded, arcs, tip_in_jaw)
    solver = WaypointSolver(kin, loaded)
    G0, _ = segs[0].jaw_path(np.array([0.0]))
    candidates = start_candidates(kin, G0[0], solver.trocar)
    if not candidates:
        raise InfeasibleError(
            f"stitch 1, waypoint 0: no arm configuration puts the shaft through the trocar "
            f"{list(task.trocar)} and the wrist at {np.round(G0[0], 4).tolist()} m (out of reach)"
        )
    t_start_found = time.perf_counter()
    failure: InfeasibleError | None = None
    for q0 in candidates:
        solver.reset()
        try:
            _solve_segments(solver, segs, q0)
            failure = None
            break
        except InfeasibleError as exc:
            failure = failure or exc
    if failure is not None:
        raise failure
    t_solved = time.perf_counter()
    t, q, qd, qdd, tip_d, seg_of = _sample(segs, task.motion.rate_hz, tip_in_jaw)
    _check_speed(segs, t, qd, seg_of, robot)
    t_end = time.perf_counter()
    timings = {
        "start_search_s": t_start_found - t_start,
        "waypoints_s": t_solved - t_start_found,
        "trajectory_s": t_end - t_solved,
    }
    return Plan(loaded, robot, arcs, segs, t, q, qd, qdd, tip_d, seg_of, tip_in_jaw, t_end - t_start,
                sum(len(s.u) for s in segs), timings)


def surface_height(loaded: LoadedTask, points: np.ndarray) -> np.ndarray:
    """Signed height of points above the tissue surface [m]."""
    task = loaded.task
    return (points - surface_point(task)) @ unit_normal(task)
