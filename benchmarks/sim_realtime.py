"""Whole-simulation real-time factor of `suture sim` on the default task (headless, no figures).

realtime_factor = simulated time / wall time of the control loop (physics, plant I/O, controller,
logging; planning, evaluation and file writing excluded). Prints `realtime_factor: X` (median over
repeats) and the best run.

Run: /work/venv/bin/python benchmarks/sim_realtime.py [--control task|joint] [--repeats 5] [TASK]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from pathlib import Path

from suturecli.commands.sim import execute_sim
from suturecli.resources import default_task_path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task", nargs="?", type=Path, default=default_task_path())
    ap.add_argument("--control", choices=("task", "joint"), default="task")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rtf, wall = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            s = execute_sim(args.task, Path(tmp) / str(i), control=args.control, figures=False)
            rtf.append(s["realtime_factor"])
            wall.append(s["wall_time_s"])
    print(f"load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"task: {s['task']}  control: {args.control}  sim_time_s: {s['sim_time_s']:.3f}  steps: {round(s['sim_time_s'] * s['rate_hz'])}")
    print(f"realtime_factor: {statistics.median(rtf):.1f}")
    print(f"realtime_factor_best: {max(rtf):.1f}")
    print(f"wall_time_s_median: {statistics.median(wall):.3f}")
    print(f"step_us_median: {statistics.median(wall) / (s['sim_time_s'] * s['rate_hz']) * 1e6:.2f}")


if __name__ == "__main__":
    main()
