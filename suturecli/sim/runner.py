"""The simulation loop: read the plant, run the outer loop and computed torque, clip, add the tissue load, step, log.

Each step: measured joints (plus sensor noise) -> controller -> torques clipped at the URDF effort
limits, plus the needle-tissue wrench as joint torques on the true joints (`sim.contact`; none with
`tissue.model.kind: none`) -> one PyBullet step. The log is preallocated, one row per step filled in
place (the plant state, the torque, the wrench; the controller keeps its own reference rows), and written
out afterwards, also when the run diverges. Divergence (a NaN, a joint past its position limit, or one
running away at OVERSPEED x its speed limit) is checked every CHECK_EVERY steps on the rows so far, in
one vectorised pass, so the run stops within CHECK_EVERY periods (20 ms at 1 kHz) and the report names
the first bad step exactly. The cyclic garbage collector is paused during the loop.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..model.kinematics import Kinematics
from ..model.robot import JOINT_NAMES
from ..planning.planner import Plan
from ..spec.task import surface_point, unit_normal
from ..spec.tissue_params import TissueModel
from .contact import LoadStep, jaw_load, release_steps
from .observer import observer_gain
from .online import JointController, TaskController
from .plant import PlantSpec, PybulletPlant, SceneMarkers
from .references import Timeline, build_timeline, joint_reference, tool_reference
from .tissue import needle_tissue_for_task

CHECK_EVERY = 20  # steps between divergence checks (20 ms at 1 kHz)
OVERSPEED = 2.0  # a joint faster than this times its URDF velocity limit has run away
PROGRESS_EVERY = 250  # steps between progress callbacks


@dataclass(frozen=True)
class SimSettings:
    """Everything a run needs besides the plan (resolved from the task and the overrides)."""

    control: str  # "task" | "joint"
    rate_hz: float
    kp: np.ndarray  # (8,) [1/s^2]
    kd: np.ndarray  # (8,) [1/s]
    lead_in_s: float
    settle_s: float
    plant: PlantSpec
    sensor_noise: float  # [rad] SD
    seed: int
    start_offset: np.ndarray  # (8,) [rad]
    observer_rad_s: np.ndarray  # (8,) disturbance-observer bandwidths [rad/s], 0: off
    tissue: TissueModel  # the task's tissue.model
    needle_radius_scale: float  # real needle radius / planned


@dataclass
class SimLog:
    """The run, one row per control step (only the steps that ran)."""

    t: np.ndarray  # (N,) [s]
    q: np.ndarray  # (N, 8) plant joints (true, without sensor noise) [rad]
    qd: np.ndarray  # [rad/s]
    q_d: np.ndarray  # reference handed to computed torque [rad]
    qd_d: np.ndarray  # [rad/s]
    tau: np.ndarray  # applied (clipped) motor torque [N m]
    saturated: np.ndarray  # (N, 8) bool: the computed torque exceeded the effort limit
    wrench: np.ndarray  # (N, 6) tissue force [N] and torque about the jaw tip [N m] on the needle, base frame
    swept_area: np.ndarray  # (N,) tissue area swept by the needle off its track so far [m^2]


@dataclass
class SimResult:
    log: SimLog
    timeline: Timeline
    wall_time_s: float
    diverged: str | None  # what went wrong, or None
    p_min: float = math.nan  # smallest manipulability of eq. 22 seen by the task controller
    damped_steps: int = 0  # steps with sigma > 0 (eq. 23)
    snapshot: np.ndarray | None = None  # rendered RGB image
    gui: bool = False  # the PyBullet GUI was shown
    collisions: list = field(default_factory=list)  # robot-scene contacts (sim/scene_contacts.py)


def scene_markers(plan: Plan) -> SceneMarkers:
    """Tissue block under the stitches' centre on the tissue plane, and the trocar."""
    task = plan.loaded.task
    stitch_mid = np.mean([np.add(s.entry, s.exit) / 2.0 for s in task.stitches], axis=0)
    n = unit_normal(task)
    on_surface = stitch_mid - ((stitch_mid - surface_point(task)) @ n) * n
    return SceneMarkers(on_surface, n, plan.trocar)


def needle_drawing(plan: Plan, radius_scale: float = 1.0) -> np.ndarray:
    """Points along the real needle (the task's, radius x radius_scale) in the jaw frame (tip first)."""
    from ..model.kinematics import needle_points

    return needle_points(plan.loaded.task.needle, 48, radius_scale)


def build_plant(plan: Plan, settings: SimSettings) -> PybulletPlant:
    """The PyBullet world for a plan: robot with the plant mismatch, needle, tissue, trocar."""
    return PybulletPlant(plan.robot, settings.plant, needle_drawing(plan, settings.needle_radius_scale),
                         scene_markers(plan))


def build_load(plan: Plan, settings: SimSettings, timeline: Timeline) -> LoadStep | None:
    """The tissue's load on the jaw at every step, or None when the task has no tissue model."""
    if settings.tissue.kind == "none":
        return None
    tissue = needle_tissue_for_task(plan.loaded.task, settings.tissue, settings.needle_radius_scale)
    return jaw_load(plan.robot.model, plan.robot.frame_ids["jaw_tip"], tissue,
                    release_steps(plan, timeline.plan_index), timeline.dt)


def build_controller(
    plan: Plan, kin: Kinematics, settings: SimSettings, timeline: Timeline
) -> JointController | TaskController:
    """The outer loop named by settings.control, with its references on the run's time grid."""
    jref = joint_reference(plan, timeline)
    dt = 1.0 / settings.rate_hz
    g, effort = observer_gain(settings.observer_rad_s, dt), plan.robot.limits.effort
    if settings.control == "joint":
        return JointController(kin, jref, settings.kp, settings.kd, g, dt, effort)
    task = plan.loaded.task
    return TaskController(kin, jref, tool_reference(plan, kin, timeline), plan.trocar, task.gains.k1,
                          task.gains.k2, task.damping.sigma0, task.damping.p_s, settings.kp, settings.kd, dt, g,
                          effort)


def first_bad_row(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, vmax: np.ndarray) -> tuple[int, str] | None:
    """(row, what) of the first state x = [q; qd] that is not finite, outside [lower, upper] or faster
    than OVERSPEED x vmax; None when every row is fine."""
    q, qd = x[:, :8], x[:, 8:]
    finite = np.isfinite(x).all(axis=1)
    inside = (q >= lower).all(axis=1) & (q <= upper).all(axis=1)
    slow = (np.abs(qd) <= OVERSPEED * vmax).all(axis=1)
    bad = np.flatnonzero(~(finite & inside & slow))
    if len(bad) == 0:
        return None
    i = int(bad[0])
    if not finite[i]:
        j = int(np.flatnonzero(~np.isfinite(x[i]))[0]) % 8
        return i, f"{JOINT_NAMES[j]} is not finite (NaN or inf)"
    if not inside[i]:
        j = int(np.flatnonzero((q[i] < lower) | (q[i] > upper))[0])
        side, lim = ("lower", lower[j]) if q[i, j] < lower[j] else ("upper", upper[j])
        return i, f"{JOINT_NAMES[j]} at {math.degrees(q[i, j]):.1f} deg left its {side} limit {math.degrees(lim):.1f} deg"
    j = int(np.flatnonzero(np.abs(qd[i]) > OVERSPEED * vmax)[0])
    return i, (f"{JOINT_NAMES[j]} at {math.degrees(abs(qd[i, j])):.0f} deg/s, over {OVERSPEED:g} x its "
               f"{math.degrees(vmax[j]):.0f} deg/s limit (runaway)")


@dataclass
class _Buffers:
    """The run's log, preallocated: one row per step, filled in place by the loop."""

    x: np.ndarray  # (N, 16) plant state [q; qd], true
    x_d: np.ndarray  # (N, 16) the controller's reference (its own x_d_log)
    tau: np.ndarray  # (N, 8) computed (unclipped) torque
    wrench: np.ndarray  # (N, 6)
    area: np.ndarray  # (N,)


def _to_log(buf: _Buffers, n: int, timeline: Timeline, effort: np.ndarray) -> SimLog:
    x, tau = buf.x[:n], buf.tau[:n]
    return SimLog(timeline.t[:n], x[:, :8], x[:, 8:], buf.x_d[:n, :8], buf.x_d[:n, 8:], np.clip(tau, -effort, effort),
                  np.abs(tau) > effort, buf.wrench[:n], buf.area[:n])


def run_sim(
    plan: Plan,
    settings: SimSettings,
    progress: Callable[[int, int], None] | None = None,
    snapshot_time_s: float | None = None,
) -> SimResult:
    """Simulate the plan under the settings; returns the log (also on divergence) and timing."""
    robot = plan.robot
    kin = Kinematics(robot)
    timeline = build_timeline(plan, settings.rate_hz, settings.lead_in_s, settings.settle_s)
    ctrl = build_controller(plan, kin, settings, timeline)
    load = build_load(plan, settings, timeline)
    n = timeline.steps
    rng = np.random.default_rng(settings.seed)
    noise = None
    if settings.sensor_noise > 0.0:  # on the angles the controller reads, not on the speeds
        noise = np.zeros((n, 16))
        noise[:, :8] = rng.normal(0.0, settings.sensor_noise, (n, 8))
    effort = robot.limits.effort
    buf = _Buffers(np.zeros((n, 16)), ctrl.x_d_log, np.zeros((n, 8)), np.zeros((n, 6)), np.zeros(n))
    plant = build_plant(plan, settings)
    try:
        plant.reset(plan.q[0] + settings.start_offset)
        plant.look_at(scene_markers(plan).tissue_point)
        limits = (robot.limits.lower, robot.limits.upper, robot.limits.velocity)
        ran, wall, diverged = _loop(plant, ctrl, load, buf, noise, limits, timeline, progress)
        log = _to_log(buf, ran, timeline, effort)
        result = SimResult(log, timeline, wall, diverged, gui=plant.gui)
        if isinstance(ctrl, TaskController):
            result.p_min, result.damped_steps = ctrl.p_min, ctrl.damped_steps
        finite = np.flatnonzero(np.isfinite(log.q).all(axis=1))
        if snapshot_time_s is not None and len(finite):
            i = int(finite[min(np.searchsorted(log.t[finite], snapshot_time_s), len(finite) - 1)])
            result.snapshot = render_snapshot(plant, plan, log.q[i])
        if len(finite):  # after the snapshot: the scene bodies join the world only now
            from .scene_contacts import scene_contacts

            result.collisions = scene_contacts(plant, kin, plan.loaded.task, log.t[finite], log.q[finite])
    finally:
        plant.close()
    return result


def _loop(plant: PybulletPlant, ctrl, load: LoadStep | None, buf: _Buffers, noise, limits, timeline: Timeline,
          progress) -> tuple[int, float, str | None]:
    """Run the steps; returns how many ran (rows of buf that hold the run), the wall time and the divergence."""
    # Everything the loop touches is bound to a local name: attribute lookups cost as much as the
    # arithmetic at this rate.
    p, cid, body, joints = plant.p, plant.cid, plant.body, plant.joints
    get_states, set_torques, step = p.getJointStates, p.setJointMotorControlArray, p.stepSimulation
    torque_mode = p.TORQUE_CONTROL
    control, applied = ctrl.step, ctrl.applied
    X, TAU, WRENCH, AREA = buf.x, buf.tau, buf.wrench, buf.area
    check = _divergence_check(X, limits, timeline)
    n = len(X)
    realtime = plant.gui
    dt = timeline.dt
    bad: tuple[int, str] | None = None  # (rows that hold the run, what went wrong) once it diverged
    checked, due = 0, min(CHECK_EVERY, n) - 1  # rows checked so far, the step of the next check
    # Nothing in the loop makes reference cycles: the cyclic garbage collector would only add pauses.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    t0 = time.perf_counter()
    try:
        for k in range(n):
            pos, vel, _, _ = zip(*get_states(body, joints, physicsClientId=cid))
            X[k] = pos + vel  # [q; qd] as the plant has them
            x = X[k]
            try:
                tau, _ = control(k, x if noise is None else x + noise[k])
            except (ArithmeticError, ValueError) as exc:  # a NaN state reaching math.asin, 1/(1 - lambda), ...
                bad = check(checked, k)  # an earlier row may be the cause
                if bad is None:
                    buf.x_d[k] = x
                    TAU[k] = np.nan
                    AREA[k] = AREA[k - 1] if k else 0.0
                    bad = k + 1, f"diverged at t = {timeline.t[k]:.3f} s: the controller failed ({exc})"
                break
            TAU[k] = tau
            forces = applied
            if load is not None:  # the tissue's wrench on the jaw, from the plant's true joints
                tau_ext, wrench, AREA[k] = load(k, x)
                if tau_ext is not None:
                    WRENCH[k] = wrench
                    forces = [f + e for f, e in zip(applied, tau_ext.tolist())]
            set_torques(body, joints, torque_mode, forces=forces, physicsClientId=cid)
            step(physicsClientId=cid)
            if k == due:
                bad = check(checked, k + 1)
                if bad is not None:
                    break
                checked, due = k + 1, min(k + CHECK_EVERY, n - 1)
            if progress is not None and k % PROGRESS_EVERY == 0:
                progress(k, n)
            if realtime:
                _wait_until(t0 + (k + 1) * dt)
    finally:
        wall = time.perf_counter() - t0
        if gc_was_enabled:
            gc.enable()
    ran, diverged = (n, None) if bad is None else bad
    if progress is not None:
        progress(ran, n)
    return ran, wall, diverged


def _divergence_check(X: np.ndarray, limits: tuple[np.ndarray, ...], timeline: Timeline):
    """check(start, stop) -> None, or (rows to keep, message) for the first bad row of X[start:stop]."""
    lower, upper, vmax = limits
    lo = np.concatenate([lower, -OVERSPEED * vmax])
    hi = np.concatenate([upper, OVERSPEED * vmax])

    def check(start: int, stop: int) -> tuple[int, str] | None:
        x = X[start:stop]
        if ((x >= lo) & (x <= hi)).all():  # the common case in one pass; NaN fails both comparisons
            return None
        bad = first_bad_row(x, lower, upper, vmax)
        if bad is None:
            return None
        first = start + bad[0]
        return first + 1, f"diverged at t = {timeline.t[first]:.3f} s: {bad[1]}"

    return check


def _wait_until(deadline: float) -> None:
    delay = deadline - time.perf_counter()
    if delay > 0.0:
        time.sleep(delay)


def render_snapshot(plant: PybulletPlant, plan: Plan, q: np.ndarray) -> np.ndarray:
    """An overview of the robot and a close-up of the needle in the tissue, side by side (RGB)."""
    kin = Kinematics(plan.robot)
    pose = kin.pose(q)
    tip = pose.p_base_jaw + pose.R_base_jaw @ plan.tip_in_jaw
    whole = plant.render(q, target=np.array([0.3, 0.0, 0.35]), distance=1.5, yaw=50.0, pitch=-20.0)
    close = plant.render(q, target=tip, distance=0.11, yaw=60.0, pitch=-18.0)
    return np.concatenate([whole, close], axis=1)
