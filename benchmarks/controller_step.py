"""One 1 kHz control step of `suture sim` against roboticstoolbox-python doing the same work, side by side.

The step (default task, `--control task`): the online RCM damped-least-squares law of eq. 7 (on the port's
line the line task's 5x5 system instead), the wrist solver of eq. 34, computed torque (eq. 17) through RNEA
with the disturbance observer (D1-D4) and the torque clip the loop applies. Both controllers are replayed on
the states of one real `suture sim` run of the default task (every `--stride`-th step, in order, so both see
the docking on the port's line, the throw and the rest in their proportions), one after the other, in the
same process, `--repeats` times. Ours is `sim.online.TaskController`; the toolbox's is the same algorithm
written with its kinematics and dynamics: `fkine` and `jacob0` of `shaft_end` and `instrument_base`, numpy's
`solve` and `det`, `rne` (and `accel` for the anti-windup when a torque clips), on the same URDF.

Prints `controller_step_us` (ours, median), `rtb_step_us`, `speedup` (their ratio), how closely the two
agree (the reference x_d; the torques differ by the toolbox's RNE against Pinocchio's), and
`pinocchio_floor_us`: the Pinocchio and LU calls of our step alone, with no Python arithmetic.
Without roboticstoolbox-python the comparison is skipped: `pip install roboticstoolbox-python` (a
measuring tool, not a suturecli dependency).

Run: python benchmarks/controller_step.py [--repeats 5] [--stride 20]
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import math
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from controller_floor import controller_calls

from suturecli.model.kinematics import Kinematics
from suturecli.planning.planner import plan_task
from suturecli.sim.config import resolve_settings
from suturecli.sim.observer import observer_gain
from suturecli.sim.references import build_timeline, joint_reference, tool_reference
from suturecli.sim.runner import build_controller, run_sim
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task


def per_step_us(make_step, windows: list[range], x: np.ndarray) -> float:
    """Mean wall time [us] of step(k, x[k]) over the windows, each with a fresh controller make_step(k0) whose
    first step (no observer estimate yet, first calls) is not timed."""
    total, count = 0.0, 0
    for window in windows:
        step = make_step(window[0])
        step(window[0], x[window[0]])
        t0 = time.perf_counter()
        for k in window[1:]:
            step(k, x[k])
        total += time.perf_counter() - t0
        count += len(window) - 1
    return total / count * 1e6


def our_controller(plan, kin, settings, timeline):
    """make_step(k0): `TaskController.step` with its integrated reference started at the plan's sample k0."""
    jref = joint_reference(plan, timeline)

    def make_step(k0: int):
        ctrl = build_controller(plan, kin, settings, timeline)
        ctrl.reset(jref.q[k0])
        return ctrl.step

    return make_step


def rtb_controller(robot, plan, settings, timeline):
    """make_step(k0): the same step as `TaskController.step` (eq. 7 / line task, eq. 34, eq. 17, D1-D4) with the
    toolbox, its integrated reference started at the plan's sample k0."""
    kin = Kinematics(plan.robot)
    jref, tref = joint_reference(plan, timeline), tool_reference(plan, kin, timeline)
    task = plan.loaded.task
    k1, k2, trocar = task.gains.k1, task.gains.k2, np.asarray(plan.trocar, dtype=float)
    kp, kd, dt = settings.kp, settings.kd, timeline.dt
    g = observer_gain(settings.observer_rad_s, dt)
    effort = plan.robot.limits.effort
    clips = [0]

    def make_step(k0: int):
        state = {"q_arm": jref.q[k0, :5].copy(), "d": np.zeros(8), "qd_prev": None, "a_prev": np.zeros(8)}
        return functools.partial(step, state)

    def step(state: dict, k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, qd = x[:8], x[8:]
        T_tool, T_P = robot.fkine(q, end="shaft_end"), robot.fkine(q, end="instrument_base")
        J_tool = robot.jacob0(q, end="shaft_end")[:3, :5]
        J_P = robot.jacob0(q, end="instrument_base")[:3, :5]
        p_tool, p_P = T_tool.t, T_P.t
        r1 = tref.v_tool[k] + k1 * (tref.p_tool[k] - p_tool)
        if tref.on_line[k]:
            N = tref.line_normals[k]
            rates = np.linalg.solve(np.vstack([J_tool, N @ J_P]), np.concatenate([r1, k2 * N @ (trocar - p_P)]))
        else:
            a = p_tool - p_P
            lam = (trocar - p_P) @ a / (a @ a)
            J = np.zeros((6, 6))
            J[:3, :5], J[3:, :5], J[3:, 5] = J_tool, (1.0 - lam) * J_P + lam * J_tool, a
            if abs(np.linalg.det(J)) < task.damping.p_s:
                raise RuntimeError("a near-singular pose: not part of this comparison")
            rates = np.linalg.solve(J, np.concatenate([r1, k2 * (trocar - (p_P + lam * a))]))[:5]
        M = T_tool.R.T @ tref.R_jaw[k]
        q7 = math.asin(min(1.0, max(-1.0, -M[2, 1])))
        q8 = math.atan2(-M[2, 0], M[2, 2])
        q6 = q[5] + math.atan2(-M[0, 1], M[1, 1])
        x_d = np.concatenate([state["q_arm"], [q6, q7, q8], rates, jref.qd[k, 5:]])
        if state["qd_prev"] is not None:
            state["d"] = state["d"] + g * ((qd - state["qd_prev"]) / dt - state["a_prev"] - state["d"])
        a_cmd = jref.qdd[k] + kp * (x_d[:8] - q) + kd * (x_d[8:] - qd) - state["d"]
        tau = robot.rne(q, qd, a_cmd)
        clipped = np.clip(tau, -effort, effort)
        if np.any(clipped != tau):  # anti-windup: what the applied torque does
            state["a_prev"] = robot.accel(q, qd, clipped)
            clips[0] += 1
        else:
            state["a_prev"] = a_cmd
        state["qd_prev"] = qd.copy()
        state["q_arm"] = state["q_arm"] + dt * rates
        return clipped, x_d

    make_step.clips = clips  # type: ignore[attr-defined]
    return make_step


def load_rtb_robot(plan):
    """The toolbox's model of the same URDF, or None when roboticstoolbox-python is not installed."""
    if importlib.util.find_spec("roboticstoolbox") is None:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import roboticstoolbox as rtb
        from roboticstoolbox.models.URDF.URDFRobot import URDF_file

        with tempfile.TemporaryDirectory() as tmp:  # the robot's URDF text as Pinocchio reads it
            path = Path(tmp) / "robot.urdf"
            path.write_text(plan.robot.urdf_text, encoding="utf-8")
            links, name, _ = URDF_file(str(path))
        return rtb.Robot(links, name=name)


def floor_us(plan, repeats: int) -> float:
    """Our step's Pinocchio and LU calls alone (controller_floor.py), with no Python arithmetic around them."""
    calls = controller_calls(plan)
    n = 5000
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            calls()
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--windows", type=int, default=8, help="stretches of the run replayed (both sides)")
    ap.add_argument("--length", type=int, default=150, help="steps per stretch")
    args = ap.parse_args()
    loaded = load_task(default_task_path())
    plan = plan_task(loaded)
    settings = resolve_settings(loaded, plan)
    kin = Kinematics(plan.robot)
    timeline = build_timeline(plan, settings.rate_hz, settings.lead_in_s, settings.settle_s)
    log = run_sim(plan, settings).log
    x = np.ascontiguousarray(np.hstack([log.q, log.qd]))
    n = len(x)
    windows = [range(k0, k0 + args.length) for k0 in np.linspace(0, n - args.length, args.windows).astype(int)]
    robot = load_rtb_robot(plan)
    ours_factory = our_controller(plan, kin, settings, timeline)
    theirs_factory = rtb_controller(robot, plan, settings, timeline) if robot is not None else None
    ours, theirs = [], []
    for _ in range(args.repeats):
        ours.append(per_step_us(ours_factory, windows, x))
        if theirs_factory is not None:
            theirs.append(per_step_us(theirs_factory, windows, x))
    print(f"task: {loaded.name}  replayed: {args.windows} stretches of {args.length} steps spread over the run's {n}  "
          f"load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    us = statistics.median(ours)
    print(f"controller_step_us: {us:.2f}  (best {min(ours):.2f}; runs {', '.join(f'{v:.2f}' for v in ours)})")
    every = statistics.median(per_step_us(ours_factory, [range(n)], x) for _ in range(3))
    print(f"controller_step_us_every_step: {every:.2f}  (all {n} steps of the run in order)")
    print(f"pinocchio_floor_us: {floor_us(plan, args.repeats):.2f}  (the step's Pinocchio, LU and matrix-product "
          "calls alone)")
    if theirs_factory is None:
        print("rtb_step_us: skipped (roboticstoolbox-python is not installed: pip install roboticstoolbox-python)")
        return
    rtb_us = statistics.median(theirs)
    print(f"rtb_step_us: {rtb_us:.1f}  (best {min(theirs):.1f}; runs {', '.join(f'{v:.1f}' for v in theirs)}; "
          f"{theirs_factory.clips[0]} of its {args.repeats * args.windows * args.length} steps clipped a torque)")
    print(f"speedup: {rtb_us / us:.1f}  (median / median; best / best {min(theirs) / min(ours):.1f})")
    effort = plan.robot.limits.effort
    dx = dtau = 0.0
    for window in windows:
        mine, other = ours_factory(window[0]), theirs_factory(window[0])
        for k in window:
            tau_a, xd_a = mine(k, x[k])
            tau_b, xd_b = other(k, x[k])
            dx = max(dx, float(np.abs(xd_a - xd_b).max()))
            dtau = max(dtau, float(np.abs(np.clip(tau_a, -effort, effort) - tau_b).max()))
    print(f"agreement: x_d within {dx:.1e} (rad, rad/s); torque within {dtau:.1e} N m (the toolbox's rne against "
          "Pinocchio's rnea on the same URDF)")


if __name__ == "__main__":
    main()
