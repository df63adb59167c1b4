"""Measure `suture run` against the loopback emulator: the nominal run and every fault kind.

Usage: python benchmarks/run_emulator.py [--speed 1.0] [--fault-at 1.0] [--out DIR] [--skip-nominal]

Starts an Emulator on 127.0.0.1 (free ports) in this process, runs the real CLI in a subprocess and
compares the emulator's record (what it executed) with the plan. Prints one JSON document.
Only 127.0.0.1 is ever contacted.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from suturecli.emulator.recording import read_record, record_errors
from suturecli.emulator.server import FAULT_KINDS, Emulator, Fault
from suturecli.planning.planner import plan_task
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task

SUTURE = str(Path(sys.executable).with_name("suture"))


def run_cli(emu: Emulator, task: Path, out: Path) -> subprocess.CompletedProcess:
    cmd = [SUTURE, "run", str(task), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port), "--modbus-port",
           str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes", "--out", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)


def record_vs_plan(plan, record: Path, t0: float) -> dict:
    """Tip and RCM error of the executed record over the path (suturecli.emulator.recording.record_errors)."""
    t, q = read_record(record)
    err = record_errors(plan, t, q, t0)
    return {"record_rows_on_path": err.rows, "record_delay_s": err.delay_s,
            "record_tip_error_max_m": err.tip_error_max_m, "record_tip_error_rms_m": err.tip_error_rms_m,
            "record_rcm_error_max_m": err.rcm_error_max_m}


def nominal(plan, task: Path, speed: float, work: Path) -> dict:
    rec = work / "nominal-record.csv"
    with Emulator(plan.robot, speed=speed, record=rec) as emu:
        emu.set_joints_rad(plan.q[0])  # docked: the record's path starts with the first PVT
        t = time.perf_counter()
        proc = run_cli(emu, task, work / "nominal")
        wall = time.perf_counter() - t
        pvt = [ts for ts, kind in emu.motion.started if kind == "pvt"]
    summary = json.loads((work / "nominal" / "summary.json").read_text())
    out = {"exit_code": proc.returncode, "wall_s": wall, "completed": summary["completed"],
           "feedback_rcm_error_max_m": summary["rcm_error_max_m"], "feedback_tip_error_max_m": summary["tip_error_max_m"],
           "feedback_rate_hz": summary["feedback_rate_hz"], "stderr": proc.stderr.strip()}
    if pvt:
        out.update(record_vs_plan(plan, rec, pvt[0]))
    return out


def fault_run(plan, task: Path, kind: str, at_s: float, speed: float, work: Path) -> dict:
    rec = work / f"{kind}-record.csv"
    with Emulator(plan.robot, speed=speed, record=rec, faults=[Fault(kind, at_s)]) as emu:
        emu.set_joints_rad(plan.q[0])  # docked at the start pose: the motion that starts is the path
        proc = run_cli(emu, task, work / kind)
        events = list(emu.events)
    fired = [t for t, e in events if e.startswith("fault")]
    if not fired:  # the run ended (or failed) before the fault was due
        return {"exit_code": proc.returncode, "stderr": proc.stderr.strip(), "fault_fired": False}
    t_fault = fired[0]
    stops = [t for t, e in events if e.startswith("stop")]
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    log = np.genfromtxt(work / kind / "run.csv", delimiter=",", names=True)
    out = {"exit_code": proc.returncode, "stderr_lines": len(proc.stderr.strip().splitlines()),
           "stderr": proc.stderr.strip(), "fault_t_s": t_fault}
    if stops:
        t_stop = stops[0]
        after = data[data[:, 0] > t_stop]
        out.update({
            "stop_t_s": t_stop,
            "fault_to_stop_wall_ms": (t_stop - t_fault) / speed * 1e3,
            "record_motion_after_stop_rad": float(np.max(np.abs(after[:, 1:9] - after[0, 1:9]))) if len(after) else 0.0,
            "record_rows_after_stop": len(after),
            "log_rows": len(log),
        })
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--fault-at", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--skip-nominal", action="store_true")
    args = ap.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="suture-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    task = default_task_path()
    plan = plan_task(load_task(task))
    result = {"speed": args.speed, "out": str(work)}
    if not args.skip_nominal:
        result["nominal"] = nominal(plan, task, args.speed, work)
    result["faults"] = {k: fault_run(plan, task, k, args.fault_at, args.speed, work) for k in FAULT_KINDS}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
