"""One `suture sim` step against a bare PyBullet loop over the same URDF, side by side in one run.

sim_step_us: the control loop of `run_sim` on the default task (headless, no figures) divided by its steps,
dock to dock: reading the plant, the online RCM loop with the line task on the port's axis, the wrist
solver, computed torque with the disturbance observer, the clip, the needle-tissue wrench as joint torques,
the PyBullet step, logging and the divergence checks (planning and file writing excluded).
bare_pybullet_step_us: the same plant (`runner.build_plant`: the same URDF text, PyBullet settings and
velocity motors off) looping the same number of steps over `getJointStates` of the 8 joints,
`setJointMotorControlArray` of 8 torques (gravity at the start pose) and `stepSimulation`, nothing else.
The two alternate `--repeats` times; the medians and their ratio `overhead_ratio` are printed, with the
best (least disturbed) of each; `floor_step_us` is that bare loop plus only the Pinocchio, LU and
matrix-product calls the controller makes (no Python arithmetic, no tissue, no log). Then the real-time
factor with the tissue model on and off (also alternated), and with --breakdown where the step's time goes:
the controller and the tissue load replayed on the run's own states, per phase (docking on the port's line,
in the tissue, elsewhere).

Run: python benchmarks/sim_realtime.py [--repeats 5] [--breakdown] [--control task|joint] [TASK]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time
from pathlib import Path

import numpy as np
from controller_floor import controller_calls

from suturecli.model.kinematics import Kinematics
from suturecli.planning.planner import plan_task
from suturecli.sim.config import resolve_settings
from suturecli.sim.references import build_timeline, tool_reference
from suturecli.sim.runner import build_controller, build_load, build_plant, run_sim
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task
from suturecli.spec.tissue_params import TissueModel


def bare_step_us(plan, settings, steps: int) -> float:
    """Mean wall time [us] of read 8 joint states, set 8 torques, step, on the sim's own plant."""
    import pinocchio as pin

    model = plan.robot.model
    hold = pin.rnea(model, model.createData(), plan.q[0], np.zeros(8), np.zeros(8)).tolist()
    plant = build_plant(plan, settings)
    try:
        plant.reset(plan.q[0])
        p, cid, body, joints = plant.p, plant.cid, plant.body, plant.joints
        get_states, set_torques, step, mode = p.getJointStates, p.setJointMotorControlArray, p.stepSimulation, p.TORQUE_CONTROL
        t0 = time.perf_counter()
        for _ in range(steps):
            get_states(body, joints, physicsClientId=cid)
            set_torques(body, joints, mode, forces=hold, physicsClientId=cid)
            step(physicsClientId=cid)
        return (time.perf_counter() - t0) / steps * 1e6
    finally:
        plant.close()


def floor_step_us(plan, settings, steps: int) -> float:
    """The bare loop plus the controller's Pinocchio, LU and matrix-product calls (controller_floor.py), with
    no Python arithmetic around them, no tissue and no logging: the least a step written in Python over these
    libraries costs."""
    import pinocchio as pin

    model = plan.robot.model
    q, v = plan.q[0], np.zeros(8)
    hold = pin.rnea(model, model.createData(), q, v, v).tolist()
    calls = controller_calls(plan)
    plant = build_plant(plan, settings)
    try:
        plant.reset(q)
        p, cid, body, joints = plant.p, plant.cid, plant.body, plant.joints
        get_states, set_torques, step, mode = p.getJointStates, p.setJointMotorControlArray, p.stepSimulation, p.TORQUE_CONTROL
        t0 = time.perf_counter()
        for _ in range(steps):
            get_states(body, joints, physicsClientId=cid)
            calls()
            set_torques(body, joints, mode, forces=hold, physicsClientId=cid)
            step(physicsClientId=cid)
        return (time.perf_counter() - t0) / steps * 1e6
    finally:
        plant.close()


def sim_step_us(plan, settings) -> tuple[float, int, float]:
    """(mean wall time per step [us], steps, real-time factor) of one whole run_sim."""
    result = run_sim(plan, settings)
    if result.diverged:
        raise SystemExit(f"the benchmark run diverged: {result.diverged}")
    steps = len(result.log.t)
    return result.wall_time_s / steps * 1e6, steps, steps / settings.rate_hz / result.wall_time_s


def _spread(values: list[float]) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def breakdown(plan, settings) -> None:
    """Controller and tissue-load cost replayed on the run's own states, per phase."""
    result = run_sim(plan, settings)
    log = result.log
    x = np.ascontiguousarray(np.hstack([log.q, log.qd]))
    n = len(x)
    kin = Kinematics(plan.robot)
    timeline = build_timeline(plan, settings.rate_hz, settings.lead_in_s, settings.settle_s)
    on_line = tool_reference(plan, kin, timeline).on_line[:n]
    ctrl = build_controller(plan, kin, settings, timeline)
    load = build_load(plan, settings, timeline)
    t_ctrl, t_load = np.zeros(n), np.zeros(n)
    clock, control = time.perf_counter, ctrl.step
    for k in range(n):
        xk = x[k]
        t0 = clock()
        control(k, xk)
        t1 = clock()
        if load is not None:
            load(k, xk)
        t_load[k] = clock() - t1
        t_ctrl[k] = t1 - t0
    loaded = np.linalg.norm(log.wrench, axis=1) > 0.0
    t0 = clock()
    for _ in range(n):
        clock()
    timer = (clock() - t0) / n  # one clock() call, counted once in each figure
    phases = {"whole run": np.ones(n, bool), "on the port's line": on_line, "needle in the tissue": loaded,
              "elsewhere": ~on_line & ~loaded}
    print(f"breakdown (controller and load replayed on the run's {n} states; us per step, timer {timer * 1e6:.2f} "
          "us removed):")
    for name, rows in phases.items():
        c, ld = (t_ctrl[rows].mean() - timer) * 1e6, (t_load[rows].mean() - timer) * 1e6
        print(f"  {name:22s} steps {int(rows.sum()):6d}  controller_us {c:6.2f}  tissue_load_us {ld:6.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task", nargs="?", type=Path, default=default_task_path())
    ap.add_argument("--control", choices=("task", "joint"), default="task")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--breakdown", action="store_true", help="also replay the controller and the load per phase")
    args = ap.parse_args()
    loaded = load_task(args.task)
    plan = plan_task(loaded)
    settings = dataclasses.replace(resolve_settings(loaded, plan), control=args.control)
    no_tissue = dataclasses.replace(settings, tissue=TissueModel(kind="none"))
    load_before = os.getloadavg()
    sim_step_us(plan, settings)  # warm up (first-call costs, page faults)
    bare, sim, floor, rtf_on, rtf_off = [], [], [], [], []
    steps = 0
    for _ in range(args.repeats):
        us, steps, rtf = sim_step_us(plan, settings)
        sim.append(us)
        rtf_on.append(rtf)
        bare.append(bare_step_us(plan, settings, steps))
        rtf_off.append(sim_step_us(plan, no_tissue)[2])
        floor.append(floor_step_us(plan, settings, steps))
    print(f"task: {loaded.name}  control: {args.control}  steps: {steps}  repeats: {args.repeats}  "
          f"load average (1 min) before/after: {load_before[0]:.2f}/{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    b, s = statistics.median(bare), statistics.median(sim)
    print(f"bare_pybullet_step_us: {b:.2f}  (best {min(bare):.2f}; runs {_spread(bare)})")
    print(f"sim_step_us: {s:.2f}  (best {min(sim):.2f}; runs {_spread(sim)})")
    print(f"overhead_ratio: {s / b:.3f}  (best / best {min(sim) / min(bare):.3f})")
    f = statistics.median(floor)
    print(f"floor_step_us: {f:.2f}  (the bare loop + the controller's Pinocchio/LU/product calls alone; ratio "
          f"{f / b:.3f}: what is left for everything written in Python is {(1.5 * b - f):.2f} us a step at 1.5x)")
    on, off = statistics.median(rtf_on), statistics.median(rtf_off)
    print(f"realtime_factor tissue on: {on:.1f}  (best {max(rtf_on):.1f})")
    print(f"realtime_factor tissue off: {off:.1f}  (best {max(rtf_off):.1f})")
    print(f"tissue_share_of_step: {1.0 - on / off:.3f}  (1 - rtf_on / rtf_off, medians)")
    if args.breakdown:
        breakdown(plan, settings)


if __name__ == "__main__":
    main()
