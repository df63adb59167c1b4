"""Planning time of the kinematic pipeline for 400 waypoints (goal: < 0.1 s of pipeline time).

Usage: python benchmarks/plan.py [TASK] [--repeats N]
Prints the median over repeats of the whole pipeline and of its stages, for the bundled default task
(one throw, 400 waypoints, 8 joints, compensated to 1e-8 m) unless TASK is given.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", nargs="?", type=Path)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    from suturecli.planning.planner import plan_task
    from suturecli.spec.resources import default_task_path
    from suturecli.spec.task_file import load_task

    loaded = load_task(args.task or default_task_path())
    plan_task(loaded)  # warm caches: robot model, imports
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        plan = plan_task(loaded)
        runs.append((time.perf_counter() - t0, plan))
    med = statistics.median(r[0] for r in runs)
    plan = runs[0][1]
    n_iter = sum(len(e) for s in plan.segments for e in s.comp_errors)
    print(f"task: {loaded.name}  waypoints: {plan.waypoint_count}  samples: {len(plan.t)}")
    print(f"pipeline_time_s: {statistics.median(r[1].pipeline_time_s for r in runs):.4f}  (median of {args.repeats})")
    for stage in plan.timings:
        print(f"  {stage}: {statistics.median(r[1].timings[stage] for r in runs):.4f}")
    print(f"compensation_iterations_total: {n_iter}  "
          f"per_iteration_us: {1e6 * statistics.median(r[1].timings['waypoints_s'] for r in runs) / n_iter:.1f}")
    print(f"plan_task_wall_s: {med:.4f}")


if __name__ == "__main__":
    main()
