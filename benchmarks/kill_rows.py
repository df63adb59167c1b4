"""run.csv after `kill -9` of `suture run` mid-throw: rows lost and torn lines over 10 kills (issue 20 item 3).

Usage: python benchmarks/kill_rows.py [--kills 10] [--speed 1.0]

Each trial starts an emulator in this process (127.0.0.1, free ports, docked at the default task's first
pose), runs `suture run` on the default task in a subprocess and SIGKILLs it at a plan time spread over
the first throw (`suturecli.emulator.log_kill`). Prints per kill the rows in the file, the torn lines and
the time (and rows) lost before the kill, with the bound of that estimate; then the worst. Goal: at most
50 ms lost, no torn line. Only 127.0.0.1 is ever contacted.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from suturecli.emulator.log_kill import log_kill_trial
from suturecli.emulator.server import Emulator
from suturecli.planning.planner import plan_task
from suturecli.planning.segment import SUTURE
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--speed", type=float, default=1.0, help="emulator speed (1 = real time)")
    args = ap.parse_args()
    task = default_task_path()
    plan = plan_task(load_task(task))
    suture = np.flatnonzero(plan.phase == SUTURE)
    start, end = float(plan.t[suture[0]]), float(plan.t[suture[-1]])
    moments = np.linspace(start + 0.5, end - 0.5, args.kills) + 0.013 * np.arange(args.kills)  # not on a row grid
    print(f"default task, emulator speed {args.speed:g}, load average (1 min) {os.getloadavg()[0]:.1f}")
    print("kill  plan_t_s  rows  torn  lost_ms  rows_lost  (lost is at least; up to +bound_ms)")
    worst_ms, torn = 0.0, 0
    with tempfile.TemporaryDirectory() as tmp:
        for i, at in enumerate(moments):
            with Emulator(plan.robot, speed=args.speed) as emu:
                emu.set_joints_rad(plan.q[0])
                run_args = ["run", str(task), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port), "--modbus-port",
                            str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes"]
                r = log_kill_trial(run_args, Path(tmp) / f"kill-{i}", float(at))
            worst_ms, torn = max(worst_ms, (r.lost_s + r.lag_bound_s) * 1e3), torn + r.torn
            print(f"{i + 1:4d}  {at:8.2f}  {r.rows:4d}  {r.torn:4d}  {r.lost_s * 1e3:7.1f}  {r.rows_lost:9d}  "
                  f"(+{r.lag_bound_s * 1e3:.0f})")
    print(f"worst: {worst_ms:.1f} ms lost at most (goal 50 ms), torn lines {torn} over {args.kills} kills "
          f"(load average now {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
