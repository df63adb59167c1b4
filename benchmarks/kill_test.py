"""Kill the control PC mid-throw: how soon do the arm and the wrist stop, together?

Usage: python benchmarks/kill_test.py [--speed 1.0] [--at 2 5 8] [--arm servo|ideal]

For each moment (seconds into the first throw) an emulator (127.0.0.1, free ports, docked at the plan's
first pose, realistic `servo` arm by default) runs `suture run` on the default task in a subprocess, which
is killed with SIGKILL at that plan time. From the emulator's own record it prints, per trial, the time
from the wrist's last motion to the arm's last motion and the jaw tip's travel after the wrist stopped
(issue 11: at most 0.4 s and 1.5 mm). Only 127.0.0.1 is ever contacted.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from suturecli.emulator.recording import kill_trial
from suturecli.emulator.server import Emulator
from suturecli.planning.planner import plan_task
from suturecli.planning.segment import SUTURE
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=1.0, help="emulator speed (1 = real time)")
    ap.add_argument("--at", type=float, nargs="+", default=[2.0, 5.0, 8.0], help="kill moments into the throw [s]")
    ap.add_argument("--arm", choices=("servo", "ideal"), default="servo")
    args = ap.parse_args()
    task = default_task_path()
    plan = plan_task(load_task(task))
    throw_s = float(plan.t[np.flatnonzero(plan.phase == SUTURE)[0]])
    print(f"default task, emulator speed {args.speed:g}, arm {args.arm}; the throw starts at plan t = {throw_s:.2f} s")
    print("into_throw_s  arm_after_wrist_s  jaw_travel_after_wrist_mm  run.csv_rows")
    worst_dt, worst_mm = 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for i, at in enumerate(args.at):
            work = Path(tmp) / f"trial-{i}"
            work.mkdir()
            with Emulator(plan.robot, speed=args.speed, record=work / "record.csv", arm=args.arm) as emu:
                emu.set_joints_rad(plan.q[0])
                trial = kill_trial(task, emu, work / "out", throw_s + at)
            r = trial.report
            worst_dt, worst_mm = max(worst_dt, r.arm_after_wrist_s), max(worst_mm, r.jaw_travel_after_wrist_m * 1e3)
            print(f"{at:12.1f}  {r.arm_after_wrist_s:17.3f}  {r.jaw_travel_after_wrist_m * 1e3:25.3f}  {trial.log_rows:12d}")
    print(f"worst: arm stops {worst_dt:.3f} s after the wrist (bound 0.4 s), jaw tip {worst_mm:.3f} mm after the "
          f"wrist stopped (bound 1.5 mm)")


if __name__ == "__main__":
    main()
