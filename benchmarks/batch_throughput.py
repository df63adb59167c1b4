"""Throughput of `suture batch` on the local pool: the same N tasks with 1 and with 2 (or more) workers.

Run:  python benchmarks/batch_throughput.py [--command sim|plan] [--count 4] [--task FILE] [--last FILE]
                                           [--repeat R] [--no-figures] [--via api|cli]
      python benchmarks/batch_throughput.py --issue-13 [--repeat R]

--last FILE appends one more task after the copies (a long task listed last: the scheduling case).
--issue-13 measures the two figures of issue 13 with the default options (sim, figures on): eight copies of the
default single-throw task, and four copies plus tasks/three-throw.yaml listed last; for each the end-to-end
speed-up of 2 workers over 1 (best of R interleaved runs, the spread of all of them and the load average).

Two figures per worker count:
- end to end: call to return of `run_batch` (pool start-up, worker imports, reports and shutdown included),
  or with --via cli the whole `suture batch` process (interpreter start and CLI imports too), what a CI
  job sees;
- steady state: from the first job's start to the last job's end inside the workers, what the pool
  delivers once running (the ~1 s worker start-up does not divide by the worker count).
Every batch runs in a fresh interpreter (this script with --one), as in a CI job: its worker pool starts
cold, and no fork server or import cache survives from an earlier run. With --repeat R the worker counts
are interleaved R times and the best run of each is reported (with all runs and the load average), because
other work on a shared machine only ever slows a run down. The script also checks that summary.csv is
byte-identical for every run.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import yaml

from suturecli.batch.engine import BatchOptions, run_batch
from suturecli.batch.reports import Record
from suturecli.batch.runners import default_workers
from suturecli.spec.resources import default_task_path


class Run(NamedTuple):
    wall_s: float  # end to end
    span_s: float  # first job start to last job end
    job_s: float  # mean job time inside a worker
    summary: bytes
    statuses: list[str]


def write_copies(task: Path, count: int, folder: Path, last: Path | None = None) -> list[str]:
    """`count` copies of a task file, named bench-0.., then `last` (if given) named bench-last; each is a row."""
    paths = []
    for i, (source, name) in enumerate([(task, f"bench-{i}") for i in range(count)] + ([(last, "bench-last")] if last else [])):
        data = yaml.safe_load(source.read_text(encoding="utf-8"))
        if isinstance(data.get("robot"), str) and data["robot"].endswith((".yaml", ".yml")):
            data["robot"] = str((source.parent / data["robot"]).resolve())  # keep relative robot paths valid
        data.pop("sweep", None)
        data["name"] = name
        path = folder / f"{i:02d}-{name}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        paths.append(str(path))
    return paths


def _batch_flags(command: str, workers: int, figures: bool) -> list[str]:
    """--command, --workers and --no-figures, spelled the same for `suture batch` and this script's --one."""
    return ["--command", command, "--workers", str(workers), *([] if figures else ["--no-figures"])]


def measure_cli(paths: list[str], out: Path, command: str, workers: int, figures: bool) -> Run:
    """One `suture batch` process timed from outside: interpreter start, CLI imports and exit included."""
    argv = [sys.executable, "-m", "suturecli", "batch", *paths, *_batch_flags(command, workers, figures),
            "--out", str(out)]
    start = time.perf_counter()
    done = subprocess.run(argv, check=False, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 1):
        raise SystemExit(f"suture batch exited {done.returncode}: {done.stderr.strip()[-300:]}")
    with (out / "timings.csv").open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    job = sum(float(r["job_wall_s"]) for r in rows) / len(rows)
    return Run(wall, float("nan"), job, (out / "summary.csv").read_bytes(), [r["status"] for r in rows])


def measure(paths: list[str], out: Path, command: str, workers: int, figures: bool) -> Run:
    """One batch in a fresh interpreter: its timings, summary.csv bytes and row statuses."""
    argv = [sys.executable, __file__, "--one", str(out), *_batch_flags(command, workers, figures), *paths]
    done = subprocess.run(argv, check=True, capture_output=True, text=True)
    timing = json.loads(done.stdout.splitlines()[-1])
    return Run(timing["wall_s"], timing["span_s"], timing["job_s"], (out / "summary.csv").read_bytes(),
               timing["statuses"])


def measure_here(paths: list[str], out: Path, command: str, workers: int, figures: bool) -> dict[str, object]:
    """The --one mode: run the batch in this process and time it."""
    ends: list[tuple[float, float]] = []  # (end, job wall) as the parent sees each row arrive

    def done(record: Record) -> None:
        ends.append((time.perf_counter(), record.outcome.wall_s))

    start = time.perf_counter()
    result = run_batch(paths, out, BatchOptions(command=command, workers=workers, figures=figures), on_done=done)
    wall = time.perf_counter() - start
    span = max(e for e, _ in ends) - min(e - w for e, w in ends)
    job = sum(w for _, w in ends) / len(ends)
    return {"wall_s": wall, "span_s": span, "job_s": job, "statuses": [r.outcome.status for r in result.records]}


def report(runs: dict[int, list[Run]], count: int) -> float:
    """The best run of each worker count, its throughput and the speed-up over the first count (returns the
    best speed-up of the last count)."""
    best = {w: min(rs, key=lambda r: r.wall_s) for w, rs in runs.items()}
    base_w = next(iter(best))
    print(f"{'workers':>7}  {'wall_s':>7}  {'all runs [s]':<30}  {'job_s':>6}  {'tasks/min':>9}  {'speedup':>7}  "
          f"{'steady_s':>8}  {'steady speedup':>14}  statuses")
    for w, b in best.items():
        runs_s = ",".join(f"{r.wall_s:.2f}" for r in runs[w])
        steady = min(r.span_s for r in runs[w])
        base_steady = min(r.span_s for r in runs[base_w])
        print(f"{w:>7}  {b.wall_s:7.2f}  {runs_s:<30}  {b.job_s:6.2f}  {count / b.wall_s * 60:9.2f}  "
              f"{best[base_w].wall_s / b.wall_s:7.2f}  {steady:8.2f}  {base_steady / steady:14.2f}  "
              f"{','.join(b.statuses)}")
    return best[base_w].wall_s / best[list(best)[-1]].wall_s


def main() -> int:
    sim_ready = importlib.util.find_spec("suturecli.workflows.sim_job") is not None
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--command", choices=("plan", "sim"), default="sim" if sim_ready else "plan")
    parser.add_argument("--count", type=int, default=4, help="tasks per batch")
    parser.add_argument("--task", type=Path, default=default_task_path(), help="task file to copy")
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--no-figures", action="store_true", help="skip the per-task figures (batch default: on)")
    parser.add_argument("--repeat", type=int, default=1, help="interleaved repetitions; the best is reported")
    parser.add_argument("--last", type=Path, help="one more task listed after the copies (e.g. a long one)")
    parser.add_argument("--issue-13", action="store_true",
                        help="the two figures of issue 13: 8 single throws; 4 single throws + three-throw last")
    parser.add_argument("--via", choices=("api", "cli"), default="api",
                        help="api: time run_batch in a fresh interpreter; cli: time a whole `suture batch` process")
    parser.add_argument("--one", type=Path, help=argparse.SUPPRESS)  # child mode: one batch into this folder
    parser.add_argument("paths", nargs="*", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one is not None:
        print(json.dumps(measure_here(args.paths, args.one, args.command, int(args.workers), not args.no_figures)))
        return 0
    counts = [int(w) for w in args.workers.split(",")]
    if args.issue_13:
        three = args.task.parent / "three-throw.yaml"
        cases = [("eight single throws", 8, None, 1.85), ("four single throws + three-throw last", 4, three, 1.6)]
        figures = {name: (scenario(args, counts, count, last), floor) for name, count, last, floor in cases}
        for name, (speedup, floor) in figures.items():
            print(f"issue 13: {name}: best end-to-end speed-up {counts[-1]} vs {counts[0]} workers {speedup:.2f} "
                  f"(must be >= {floor})")
        return 1 if any(math.isnan(v) for v, _ in figures.values()) else 0
    return 1 if math.isnan(scenario(args, counts, args.count, args.last)) else 0  # nan: summaries differed


def scenario(args: argparse.Namespace, counts: list[int], count: int, last: Path | None) -> float:
    """Run one batch composition with each worker count, interleaved --repeat times; print the table."""
    label = f"{count} x {args.task.name}" + (f" + {last.name} last" if last else "")
    print(f"command: {args.command}  tasks: {label}  figures: {not args.no_figures}  "
          f"cores: {default_workers()}  timed: {'suture batch process' if args.via == 'cli' else 'run_batch'}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    runs: dict[int, list[Run]] = {w: [] for w in counts}
    with tempfile.TemporaryDirectory(prefix="suture-bench-") as tmp:
        paths = write_copies(args.task, count, Path(tmp), last)
        for r in range(args.repeat):
            for w in counts:
                one = measure_cli if args.via == "cli" else measure
                runs[w].append(one(paths, Path(tmp) / f"out-{w}-{r}", args.command, w, not args.no_figures))
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    speedup = report(runs, count + (1 if last else 0))
    summaries = [r.summary for rs in runs.values() for r in rs]
    same = all(s == summaries[0] for s in summaries)
    print(f"summary.csv identical across all runs: {'yes' if same else 'NO'}")
    return speedup if same else float("nan")


if __name__ == "__main__":  # the spawned workers import this file; they must not rerun the benchmark
    sys.exit(main())
