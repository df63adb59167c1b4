"""A fault mid-throw, then `suture run --recover`: exit codes and the record's worst shaft-to-trocar distance.

Usage: python benchmarks/recover_faults.py [--faults estop drop stall servo stick] [--into 2.0] [--speed 1]

For each emulator fault an emulator (127.0.0.1, free ports, docked at the default task's first pose, the
realistic `servo` arm) runs `suture run` in a subprocess; the fault fires `--into` seconds into the first
throw (stick: joint 2 stuck for 1 s). The operator's reset follows (E-stop released, error cleared, drives
reset, project back in its listen node: emulator.faults.operator_reset), then `suture run --recover` into the
same folder. From the emulator's own record (what the arm did, not the run's log) it prints the run's and the
recovery's exit codes, the stop line, whether the instrument ended outside the body, and the worst distance
from the shaft's centre line to the trocar while in the body. Only 127.0.0.1 is ever contacted.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from suturecli.emulator.faults import operator_reset
from suturecli.emulator.server import Emulator
from suturecli.model.kinematics import Kinematics, pose_rcm_error
from suturecli.planning.body import BodyMonitor
from suturecli.planning.planner import plan_task
from suturecli.planning.segment import SUTURE
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task

STICK = "stick:2@{at}:1.0"


def _suture(emu: Emulator, task: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    exe = str(Path(sys.executable).with_name("suture"))
    args = [exe, "run", str(task), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port), "--modbus-port",
            str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--out", str(out), "--yes", *extra]
    return subprocess.run(args, capture_output=True, text=True, timeout=600, check=False)


def _worst_rcm(plan, record: Path) -> tuple[float, bool]:
    """Worst shaft-to-trocar distance [m] in the body over the record, and whether its last pose is outside."""
    data = np.loadtxt(record, delimiter=",", skiprows=1, ndmin=2)
    kin, monitor = Kinematics(plan.robot), BodyMonitor(plan.loaded.task)
    worst, inside = 0.0, False
    for q in data[::5, 1:9]:
        pose = kin.pose(q)
        inside = monitor.in_body(pose)
        if inside:
            worst = max(worst, pose_rcm_error(pose, plan.trocar))
    return worst, not inside


def _last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faults", nargs="+", default=["estop", "drop", "stall", "servo", "stick"])
    ap.add_argument("--into", type=float, default=2.0, help="seconds into the first throw the fault fires")
    ap.add_argument("--speed", type=float, default=1.0, help="emulator speed (1 = real time)")
    args = ap.parse_args()
    task = default_task_path()
    plan = plan_task(load_task(task))
    at = float(plan.t[np.flatnonzero(plan.phase == SUTURE)[0]]) + args.into
    print(f"default task, emulator speed {args.speed:g}, servo arm; faults at plan t = {at:.2f} s "
          f"({args.into:g} s into the throw)")
    print(f"{'fault':8s} {'run_exit':>8s} {'recover_exit':>12s} {'ends_outside':>12s} {'worst_rcm_mm':>12s}  stop / recovery")
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.faults:
            fault = STICK.format(at=at) if kind == "stick" else f"{kind}@{at}"
            work = Path(tmp) / kind
            work.mkdir()
            with Emulator(plan.robot, speed=args.speed, record=work / "record.csv", faults=[fault]) as emu:
                emu.set_joints_rad(plan.q[0])
                stopped = _suture(emu, task, work / "out")
                operator_reset(emu)
                recovered = _suture(emu, task, work / "out", "--recover")
            worst, outside = _worst_rcm(plan, work / "record.csv")
            print(f"{kind:8s} {stopped.returncode:8d} {recovered.returncode:12d} {outside!s:>12s} "
                  f"{worst * 1e3:12.3f}  {_last_line(stopped.stderr)} / "
                  f"{_last_line(recovered.stderr) or _last_line(recovered.stdout)}")


if __name__ == "__main__":
    main()
