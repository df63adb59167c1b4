"""`run_batch`: resolve the tasks, run them locally or on a cluster, write outputs and reports under DIR."""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import TaskError
from ..files.atomic import write_text_atomic
from .collect import Item, collect_items, resolve_task_files
from .cost import longest_first
from .folders import prepare_run_folder, write_outcome
from .records import ROBOT_DIR, TASK_FILE, Entry, Job, Outcome, RobotFiles
from .reports import Record, summary_csv_text, summary_md_text, timings_csv_text, write_junit
from .runners import open_runner, run_dask, run_local

COMMANDS = ("plan", "sim")


@dataclass(frozen=True)
class BatchOptions:
    """How to run a batch (CLI flags; never read from a file)."""

    command: str = "sim"
    workers: int | None = None  # local pool size; None: one per core
    scheduler: str | None = None  # tcp://HOST:PORT of a Dask scheduler
    scheduler_timeout_s: float = 10.0
    figures: bool = True  # per-task figures; the sweep figure is always drawn
    junit: Path | None = None


@dataclass(frozen=True)
class BatchResult:
    """Every row in input order, the batch's wall time and where it ran."""

    records: list[Record]
    wall_s: float
    where: str

    @property
    def all_passed(self) -> bool:
        return all(r.outcome.status == "passed" for r in self.records)


def check_options(options: BatchOptions) -> None:
    """TaskError (exit 2) naming the first bad option: --command, --workers, --scheduler, --scheduler-timeout."""
    if options.command not in COMMANDS:
        raise TaskError(f"--command: '{options.command}' is not one of {', '.join(COMMANDS)}")
    if options.workers is not None and options.workers < 1:
        raise TaskError(f"--workers: {options.workers} must be at least 1")
    if options.workers is not None and options.scheduler is not None:
        raise TaskError("--workers sets the local pool; with --scheduler the cluster's workers run the tasks")
    if options.scheduler_timeout_s <= 0:
        raise TaskError("--scheduler-timeout: must be positive")
    if options.command == "sim" and importlib.util.find_spec("suturecli.workflows.sim_job") is None:
        raise TaskError("--command sim: this installation has no `suture sim`; use --command plan")


def _sweep_figures(records: list[Record], out: Path) -> list[str]:
    groups: dict[str, list[Record]] = {}
    for r in records:
        if r.entry.variant is not None:
            groups.setdefault(r.entry.file, []).append(r)
    if not groups:
        return []
    from ..figures.sweep import sweep_figure

    names: list[str] = []
    for file, rows in groups.items():
        name = f"sweep-{rows[0].entry.task}.png"
        if name in names:
            name = f"sweep-{rows[0].entry.task}-{len(names) + 1}.png"
        sweep_figure(rows, out / name, f"{rows[0].entry.task} ({file})")
        names.append(name)
    return names


def write_reports(result: BatchResult, out: Path, options: BatchOptions) -> None:
    """summary.csv, timings.csv, summary.md, the sweep figures and (if asked) the JUnit file: the reports are
    written whatever mix of rows came back, and a figure that cannot be drawn is named in summary.md."""
    write_text_atomic(out / "summary.csv", summary_csv_text(result.records))
    write_text_atomic(out / "timings.csv", timings_csv_text(result.records))
    try:
        figures = _sweep_figures(result.records, out)
    except Exception as exc:  # noqa: BLE001  a figure must not cost the batch its reports
        figures = [f"(sweep figure not drawn: {type(exc).__name__}: {exc})"]
    md = summary_md_text(result.records, options.command, result.where, result.wall_s, figures)
    write_text_atomic(out / "summary.md", md)
    if options.junit is not None:
        options.junit.parent.mkdir(parents=True, exist_ok=True)
        write_junit(options.junit, result.records, options.command)


def keep_variant_task(folder: Path, task_text: str, robot: RobotFiles) -> None:
    """DIR/<run>/task.yaml, the variant's expanded task, with the robot files it names beside it (robot/):
    `suture plan DIR/<run>/task.yaml` plans exactly what the batch planned."""
    (folder / ROBOT_DIR).mkdir(parents=True, exist_ok=True)
    (folder / ROBOT_DIR / robot.yaml_name).write_text(robot.yaml_text, encoding="utf-8")
    (folder / ROBOT_DIR / robot.urdf_name).write_text(robot.urdf_text, encoding="utf-8")
    (folder / TASK_FILE).write_text(task_text, encoding="utf-8")


def _execute_items(
    items: list[Item], out: Path, options: BatchOptions, runner: Any, on_done: Callable[[Record], None] | None
) -> dict[str, Outcome]:
    """Report the rows already known (invalid tasks), then run the jobs; every outcome by run."""
    done: dict[str, Outcome] = {}

    def finish(entry: Entry, outcome: Outcome) -> None:
        if not outcome.written:
            prepare_run_folder(out / entry.run)
            write_outcome(out / entry.run, outcome)
        done[entry.run] = outcome
        if on_done is not None:
            on_done(Record(entry, outcome))

    for item in items:
        if item.outcome is not None:
            finish(item.entry, item.outcome)
    # Longest first (batch.cost): a long task listed last would otherwise run alone at the end.
    ordered = longest_first([item.job for item in items if item.job is not None])
    jobs: list[Job] = [job for job, _ in ordered]
    if options.scheduler is not None:
        run_dask(runner, jobs, lambda job, outcome: finish(job.entry, outcome), [cost for _, cost in ordered])
    else:
        run_local(jobs, runner, lambda job, outcome: finish(job.entry, outcome), dest_root=out)
    return done


def run_batch(
    patterns: list[str],
    out: Path,
    options: BatchOptions,
    on_start: Callable[[int], None] | None = None,
    on_done: Callable[[Record], None] | None = None,
) -> BatchResult:
    """Run every task of `patterns` (files or globs) and write DIR; usage mistakes raise TaskError first."""
    start = time.perf_counter()
    check_options(options)
    files = resolve_task_files(patterns)
    # The cluster client, or a local pool whose workers warm up while the tasks are validated below.
    with open_runner(options.scheduler, options.scheduler_timeout_s, options.workers, options.figures) as (
        runner, where
    ):
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise TaskError(f"--out: cannot create output folder {out} ({exc.strerror})") from None
        items = collect_items(files, options.command, options.figures)
        for item in items:
            if item.variant_files is not None:
                keep_variant_task(out / item.entry.run, *item.variant_files)
        if on_start is not None:
            on_start(len(items))
        done = _execute_items(items, out, options, runner, on_done)
    result = BatchResult([Record(i.entry, done[i.entry.run]) for i in items], time.perf_counter() - start, where)
    write_reports(result, out, options)
    return result
