"""`suture robust`: time per trial and the 2-worker speed-up, and the success probability against trocar sigma.

Run:  python benchmarks/robust.py [--task single-stitch] [--command plan] [--trials 40]
                                  [--sigmas-mm 0.5,1,2] [--calibration cal.json]

First the same run (the task with trocar_sigma_m = the first sigma) as a whole `suture robust` process on 1 and
then on 2 local workers: wall time, mean time per trial on a worker (`trial_s_mean`) and the speed-up (1-worker
wall / 2-worker wall). Then one 2-worker run per sigma (and one with the trocar sigma of a `suture calibrate
trocar --json` result): success probability and its Wilson 95 % interval. Prints the load average before and
after: on a shared machine other work only slows a run down.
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


def task_with_sigma(task: str, folder: Path, sigma_m: float | None) -> Path:
    """A copy of the task with `uncertainty: {trocar_sigma_m: sigma}` (None: the section the task has)."""
    from suturecli.commands.common import resolve_task_path

    src = resolve_task_path(task)
    text = src.read_text(encoding="utf-8")
    if sigma_m is not None:
        text += f"\nuncertainty:\n  trocar_sigma_m: {sigma_m!r}\n"
    path = folder / src.name
    path.write_text(text, encoding="utf-8")
    return path


def one_run(task: Path, args: argparse.Namespace, workers: int, extra: list[str]) -> tuple[float, dict]:
    """(wall time [s], summary.json) of one `suture robust` process."""
    out = task.parent / f"out-{time.perf_counter_ns()}"
    cmd = [sys.executable, "-m", "suturecli", "robust", str(task), "--command", args.command, "--trials",
           str(args.trials), "--seed", "1", "--workers", str(workers), "--out", str(out), *extra]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        sys.exit(f"suture robust failed (exit {proc.returncode}): {proc.stderr.strip()}")
    return wall, json.loads((out / "summary.json").read_text(encoding="utf-8"))


def _success(s: dict) -> str:
    low, high = s["success_ci95"]
    return f"success {s['success_probability']:.3f} (95 % CI {low:.3f}..{high:.3f}), {s['successes']}/{s['trials']}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="single-stitch")
    parser.add_argument("--command", default="plan", choices=("plan", "sim"))
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--sigmas-mm", default="0.5,1,2")
    parser.add_argument("--calibration", type=Path, default=None)
    parser.add_argument("--no-speedup", action="store_true", help="only the success table")
    args = parser.parse_args()
    sigmas = [float(s) * 1e-3 for s in args.sigmas_mm.split(",") if s]
    load_before = os.getloadavg()
    print(f"task {args.task}: --command {args.command}, {args.trials} trials ({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory(prefix="suture-robust-bench-") as tmp:
        if not args.no_speedup:
            task = task_with_sigma(args.task, Path(tmp), sigmas[0])
            w1, s1 = one_run(task, args, 1, [])
            w2, s2 = one_run(task, args, 2, [])
            print(f"1 worker : wall {w1:.1f} s, {s1['trial_s_mean']:.3f} s per trial on the worker")
            print(f"2 workers: wall {w2:.1f} s, {s2['trial_s_mean']:.3f} s per trial on a worker; "
                  f"speed-up {w1 / w2:.2f}")
        if args.calibration is not None:
            task = task_with_sigma(args.task, Path(tmp), None)
            _, s = one_run(task, args, 2, ["--calibration", str(args.calibration.resolve())])
            sig = s["uncertainty"]["trocar_sigma_m"]
            print(f"calibrated sigma [{', '.join(f'{v * 1e3:.3f}' for v in sig)}] mm: {_success(s)}")
        for sigma in sigmas:
            _, s = one_run(task_with_sigma(args.task, Path(tmp), sigma), args, 2, [])
            print(f"trocar sigma {sigma * 1e3:g} mm: {_success(s)}; p50/p95 RCM error "
                  f"{s['quantiles']['rcm_error_max_m']['p50'] * 1e3:.3f}/"
                  f"{s['quantiles']['rcm_error_max_m']['p95'] * 1e3:.3f} mm")
    load_after = os.getloadavg()
    print(f"load average (1, 5, 15 min) before {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, "
          f"after {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}")


if __name__ == "__main__":
    main()
