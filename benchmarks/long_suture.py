"""Peak memory and time of `suture plan` (figures included) for running sutures of 1, 3, 20 and 40 throws.

Each task is the bundled three-throw task with N throws 2 mm apart along the same wound (centred on the
tissue point), written by `running_task_text`. The arm reaches 20 throws (38 mm) from the task's trocar,
so longer sutures come back along the wound, their throws 2 mm apart and 1 mm beside the first pass. Every plan runs in a child process (`python -m suturecli
plan TASK --out DIR`); its peak RSS is the child's own `ru_maxrss` from os.wait4 (the largest of the
process and the figure process it forks), its time the wall-clock time of the whole command.

Prints one line per N: wall time, time per throw and its ratio to the three-throw task's, peak RSS,
pipeline time and plan.csv size; the goals of issue 20 are <= 350 MB and <= 1.2x per throw at 20 throws.
With --sim also `suture sim --headless` for the given throw counts.

Run: python benchmarks/long_suture.py [--throws 1 3 20 40] [--no-figures] [--sim 1 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPACING_M = 0.002
PASS_THROWS = 20  # throws per pass along the wound (what the trocar reaches)
CENTRE_X_M = 0.8
HALF_CHORD_M = 0.009


def running_task_text(throws: int) -> str:
    """The three-throw task with `throws` throws SPACING_M apart along x, centred on CENTRE_X_M (then back)."""
    base = (ROOT / "tasks" / "three-throw.yaml").read_text(encoding="utf-8")
    head, _, rest = base.partition("stitches:\n")
    tail = rest[rest.index("gains:"):]
    first = min(throws, PASS_THROWS)
    xs = [CENTRE_X_M + SPACING_M * (i - (first - 1) / 2) for i in range(first)]
    while len(xs) < throws:  # the next pass runs back, half a spacing beside the one before
        back = [x + SPACING_M / 2 for x in reversed(xs[-PASS_THROWS:])]
        xs.extend(back[: throws - len(xs)])
    stitches = "".join(f"  - {{entry: [{x:.4f}, {HALF_CHORD_M}, 0.05], exit: [{x:.4f}, {-HALF_CHORD_M}, 0.05]}}\n"
                       for x in xs)
    head = head.replace("name: three-throw", f"name: running-{throws}")
    return f"{head}stitches:\n{stitches}{tail}"


def measure(args: list[str]) -> tuple[float, float, int]:
    """(wall s, peak RSS MB, exit code) of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode() if proc.stderr else ""
    if proc.returncode not in (0, 1):
        sys.exit(f"{' '.join(args)} failed ({proc.returncode}): {err.strip()[-400:]}")
    return wall, usage.ru_maxrss / 1024.0, proc.returncode  # ru_maxrss is in KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--throws", type=int, nargs="+", default=[1, 3, 20, 40])
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--sim", type=int, nargs="*", default=[], help="also `suture sim` for these throw counts")
    opts = parser.parse_args()
    print(f"cores: {os.cpu_count()}  load average (1 min): {os.getloadavg()[0]:.2f}  "
          f"figures: {'no' if opts.no_figures else 'yes'}")
    per_throw_3 = None
    with tempfile.TemporaryDirectory() as tmp:
        for n in sorted(set(opts.throws) | ({3} if 20 in opts.throws or 40 in opts.throws else set())):
            task = Path(tmp) / f"running-{n}.yaml"
            task.write_text(running_task_text(n), encoding="utf-8")
            out = Path(tmp) / f"plan-{n}"
            cmd = [sys.executable, "-m", "suturecli", "plan", str(task), "--out", str(out)]
            wall, peak, code = measure(cmd + (["--no-figures"] if opts.no_figures else []))
            summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
            per_throw = wall / n
            per_throw_3 = per_throw if n == 3 else per_throw_3
            ratio = f"{per_throw / per_throw_3:.2f}x" if per_throw_3 else "-"
            print(f"plan throws={n:3d}: wall_s={wall:7.2f}  per_throw_s={per_throw:6.3f} ({ratio} of 3 throws)  "
                  f"peak_rss_mb={peak:7.1f}  pipeline_s={summary.get('pipeline_time_s', float('nan')):6.2f}  "
                  f"plan_csv_mb={(out / 'plan.csv').stat().st_size / 1e6:6.1f}  exit={code}")
        for n in opts.sim:
            task = Path(tmp) / f"running-{n}.yaml"
            task.write_text(running_task_text(n), encoding="utf-8")
            out = Path(tmp) / f"sim-{n}"
            wall, peak, code = measure([sys.executable, "-m", "suturecli", "sim", str(task), "--headless",
                                        "--out", str(out)])
            print(f"sim  throws={n:3d}: wall_s={wall:7.2f}  peak_rss_mb={peak:7.1f}  "
                  f"sim_csv_mb={(out / 'sim.csv').stat().st_size / 1e6:6.1f}  exit={code}")


if __name__ == "__main__":
    main()
