"""How `suture run` streams and keeps the listen node fed: packets per run, points per packet, the longest
silence towards the node, and the path's accuracy, measured on the emulator's side.

Usage: python benchmarks/stream_packets.py [--speed 1.0] [--hog N] [--from-home] [--keep DIR] [--emulator-priority P]

Starts an Emulator on 127.0.0.1 (free ports, the robot file's 0.1 s data timeout) in this process, runs the
real CLI in a subprocess on the default task and records the wall time of every packet the listen node
receives. `--hog N` runs N `yes > /dev/null` processes meanwhile (a loaded control PC). Prints one JSON
document: packets (all, and PVT packets with their points: min, median, max), the longest gap between two
packets from the connection to the end (idle or loaded), the client's own longest gap (summary.json), the
deepest PVT queue the emulator held (against run.lookahead_s), and the emulator record's tip and RCM errors
against the plan. Only 127.0.0.1 is ever contacted.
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

from suturecli.emulator import controller
from suturecli.emulator.recording import read_record, record_errors
from suturecli.emulator.server import Emulator
from suturecli.hardware.realtime import realtime_priority
from suturecli.planning.planner import plan_task
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task

SUTURE = str(Path(sys.executable).with_name("suture"))


def _record_arrivals(times: list[float]) -> None:
    """Wrap the controller's packet hook: every packet the listen node parses adds its wall time."""
    hook = controller.EmulatedController.on_packet

    def on_packet(self, header: str) -> None:
        times.append(time.perf_counter())
        hook(self, header)

    controller.EmulatedController.on_packet = on_packet


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=1.0, help="emulator speed (1 = real time)")
    ap.add_argument("--hog", type=int, default=0, help="`yes > /dev/null` processes to run meanwhile")
    ap.add_argument("--from-home", action="store_true", help="start at the emulator's home pose (with the approach)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the run's folder and the record here")
    ap.add_argument("--emulator-priority", type=int, default=0,
                    help="SCHED_FIFO priority of the emulator's threads (0 = normal): a real controller has its own CPU, "
                         "a shared, loaded machine starves an emulator at normal priority")
    args = ap.parse_args()
    task = default_task_path()
    plan = plan_task(load_task(task))
    arrivals: list[float] = []
    _record_arrivals(arrivals)
    hogs = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(args.hog)]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            work = args.keep or Path(tmp)
            work.mkdir(parents=True, exist_ok=True)
            rec = work / "record.csv"
            with realtime_priority(args.emulator_priority), \
                    Emulator(plan.robot, speed=args.speed, record=rec,
                             listen_data_timeout_s=plan.robot.config.tm.listen_data_timeout_s * args.speed) as emu:
                if not args.from_home:
                    emu.set_joints_rad(plan.q[0])  # docked: the record's path starts with the first PVT
                cmd = [SUTURE, "run", str(task), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
                       "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes",
                       "--out", str(work / "out")]
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
                pvt = [ts for ts, kind in emu.motion.started if kind == "pvt"]
                timeouts = sum(e.startswith("listen node left: data timeout") for _, e in emu.events)
                deepest = max((depth for _, depth in emu.queue_depths), default=0.0)
            summary = json.loads((work / "out" / "summary.json").read_text())
            gaps = np.diff(np.array(arrivals))
            out = {
                "exit_code": proc.returncode, "stderr": proc.stderr.strip(), "hog_processes": args.hog,
                "completed": summary.get("completed"), "stop_detail": summary.get("stop_detail"),
                "listen_packets_received": len(arrivals), "listen_packets_sent": summary.get("listen_packets"),
                "pvt_packets": summary.get("pvt_packets"), "pvt_points_per_packet": summary.get("pvt_points_per_packet"),
                "longest_gap_received_s": float(gaps.max()) if len(gaps) else None,
                "gap_p99_received_s": float(np.percentile(gaps, 99)) if len(gaps) else None,
                "longest_gap_sent_s": summary.get("listen_longest_gap_s"),
                "data_timeouts_fired": timeouts, "commissioned": summary.get("commissioned"),
                "deepest_queue_s": deepest, "lookahead_s": plan.loaded.task.run.lookahead_s,
                "feedback_rate_hz": summary.get("feedback_rate_hz"),
            }
            if pvt and summary.get("completed"):
                t, q = read_record(rec)
                err = record_errors(plan, t, q, pvt[0])
                out.update({"record_tip_error_max_m": err.tip_error_max_m, "record_rcm_error_max_m": err.rcm_error_max_m,
                            "record_delay_s": err.delay_s})
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
