"""`suture batch`: many tasks (and sweep variants) on local cores or a Dask cluster, with CI reports."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer

from .common import handle_errors

STATUS_MARKUP = {"passed": "[green]passed[/green]", "failed": "[yellow]failed[/yellow]", "error": "[red]error[/red]"}


class BatchCommand(str, Enum):
    plan = "plan"
    sim = "sim"


def _finished_line(record: Any) -> str:
    """The line printed above the bar for a finished task (rich markup)."""
    from rich.markup import escape

    o = record.outcome
    tail = f"  {escape(o.message)}" if o.message else ""
    return f"{STATUS_MARKUP[o.status]}  {escape(record.entry.run)}  {o.wall_s:.1f} s{tail}"


@handle_errors
def batch(
    tasks: Annotated[
        list[str], typer.Argument(help="Task files, quoted globs ('tasks/*.yaml') or bundled task names.",
                                  show_default=False, metavar="TASKS")
    ],
    command: Annotated[BatchCommand, typer.Option("--command", help="What to run for each task.")] = (
        BatchCommand.sim
    ),
    workers: Annotated[
        int | None, typer.Option("--workers", min=1, help="Local worker processes (default: one per core).")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Run on the Dask cluster at tcp://HOST:PORT instead.")
    ] = None,
    scheduler_timeout: Annotated[
        float, typer.Option("--scheduler-timeout", help="Seconds to reach the scheduler and find a worker.")
    ] = 10.0,
    out: Annotated[Path, typer.Option("--out", help="Output folder: one folder per task plus the reports.")] = (
        Path("suture-out/batch")
    ),
    junit: Annotated[Path | None, typer.Option("--junit", help="Also write JUnit XML here (for CI).")] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the per-task PNG figures.")] = False,
) -> None:
    """Run many tasks and sweeps in parallel, for CI.

    TASKS are files, quoted globs or bundled task names. A task file with a `sweep` section runs as one row
    per variant (see `suture schema`). DIR gets a folder per row and summary.csv (status passed, failed or
    error, and a category: why it did not pass), byte-identical for the same inputs and seeds. Wall-clock
    times go to timings.csv and summary.md; each swept task gets sweep-TASK.png, a feasibility map.

    An infeasible or out-of-limits task is a failure, a malformed or missing one an error; the others run.
    Exit 0 when every row passed, 1 otherwise, 2 on bad usage (a glob matching nothing, a bad option).

    Example: suture batch 'tasks/*.yaml' --junit junit.xml
    """
    if scheduler is None:
        from ..batch.runners import start_worker_server

        # The workers' ~1 s preload then overlaps the imports and task checks below.
        start_worker_server(figures=not no_figures)
    from ..batch.engine import BatchOptions, run_batch
    from ..batch.reports import counts

    options = BatchOptions(
        command=command.value, workers=workers, scheduler=scheduler, scheduler_timeout_s=scheduler_timeout,
        figures=not no_figures, junit=junit,
    )
    from ..reports.progress import ProgressBar

    bar = ProgressBar("batch")

    def done(record: Any) -> None:
        bar.print(_finished_line(record), soft_wrap=True)
        bar.update(advance=1)

    try:
        result = run_batch(tasks, out, options, on_start=bar.start, on_done=done)
    finally:
        bar.stop()
    c = counts(result.records)
    typer.echo(
        f"{len(result.records)} tasks: {c['passed']} passed, {c['failed']} failed, {c['error']} error "
        f"in {result.wall_s:.1f} s; summary in {out / 'summary.csv'}"
    )
    if not result.all_passed:
        raise typer.Exit(1)
