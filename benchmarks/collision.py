"""What the collision check adds to a plan (issue 22's budget: at most 20 % of the pipeline without it).

Usage: python benchmarks/collision.py [TASK ...] [--repeats N]
For each task (default: the bundled ones), alternating in one run: the pipeline with the check off and on,
the median of each, the check's own stage time, its share, the samples it computed distances at, and the
closest approaches (scene and self) it reports.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="*", type=Path)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    from suturecli.planning.planner import plan_task
    from suturecli.spec.resources import bundled_tasks
    from suturecli.spec.task_file import load_task

    for path in args.tasks or bundled_tasks():
        loaded = load_task(path)
        plan_task(loaded)  # warm caches: robot model, imports
        off, on, stage = [], [], []
        for _ in range(args.repeats):  # alternating, so a change of load hits both alike
            off.append(plan_task(loaded, collisions=False).pipeline_time_s)
            plan = plan_task(loaded)
            on.append(plan.pipeline_time_s)
            stage.append(plan.timings["collision_s"])
        t_off, t_on, t_check = (statistics.median(x) for x in (off, on, stage))
        c = plan.clearance
        print(f"task: {loaded.name}  samples: {len(plan.t)}  distances computed at: {c.checked} samples")
        print(f"  pipeline without the check: {t_off:.3f} s  with: {t_on:.3f} s  check stage: {t_check:.3f} s "
              f"= {100 * t_check / t_off:.1f} % of the pipeline without it  (medians of {args.repeats})")
        print(f"  clearance_min_m: {c.scene.distance_m:.4f} ({c.scene.pair[0]} - {c.scene.pair[1]})  "
              f"self_clearance_min_m: {c.self_.distance_m:.4f} ({c.self_.pair[0]} - {c.self_.pair[1]})")


if __name__ == "__main__":
    main()
