"""The longest collector pause of a `suture run` process, with the heap as the run has it and frozen.

CPython's full collection walks every tracked object; after importing Pinocchio and planning the default
task a run's process holds tens of thousands. `hardware.realtime.collector_paused` freezes them before the
control loop. Prints the object count and the full-collection time without and with the freeze (ms, the
median and worst of a few, one process), and their ratio.

    python benchmarks/collector_pause.py
"""

from __future__ import annotations

import gc
import statistics
import time


def full_collections_ms(n: int = 7) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        gc.collect()
        out.append((time.perf_counter() - t) * 1e3)
    return out


def main() -> None:
    import suturecli.commands.run  # noqa: F401  (what `suture run` imports)
    from suturecli.planning.planner import plan_task
    from suturecli.spec.resources import default_task_path
    from suturecli.spec.task_file import load_task

    plan = plan_task(load_task(default_task_path()))
    rows = [(float(s), list(q)) for s, q in zip(plan.t[::10], plan.q[::10])]  # samples as a run keeps them
    tracked = len(gc.get_objects())
    plain = full_collections_ms()
    gc.freeze()
    frozen = full_collections_ms()
    print(f"tracked objects: {tracked} (+ {len(rows)} kept samples)")
    print(f"full collection, heap as is:  median {statistics.median(plain):9.3f} ms, worst {max(plain):9.3f} ms")
    print(f"full collection, heap frozen: median {statistics.median(frozen):9.3f} ms, worst {max(frozen):9.3f} ms")
    print(f"ratio (worst): {max(plain) / max(max(frozen), 1e-3):.0f}x")


if __name__ == "__main__":
    main()
