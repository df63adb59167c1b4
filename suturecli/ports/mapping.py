"""`run_ports`: plan a task once per candidate trocar on the batch engine (local pool or Dask cluster)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import TaskError
from ..spec.task import LoadedTask
from .grid import Candidate, WallBasis

COMMAND = "ports"  # the batch job command (batch.jobs._execute) of one candidate


@dataclass(frozen=True)
class PortsOptions:
    """The grid and where it runs (CLI flags; never read from a file)."""

    radius_m: float = 0.08  # candidates within this distance of the task's trocar, on the wall [m]
    step_m: float = 0.01  # grid spacing [m]
    workers: int | None = None  # local pool size; None: one per core
    scheduler: str | None = None  # tcp://HOST:PORT of a Dask scheduler
    scheduler_timeout_s: float = 10.0


class PortRow(NamedTuple):
    """One candidate's result: feasible (`suture plan` would exit 0), else why (`reason`, a category)."""

    candidate: Candidate
    feasible: bool
    reason: str  # "" when feasible; an errors.INFEASIBLE_CATEGORIES name, "acceptance", or "internal"
    message: str
    summary: dict[str, Any] | None  # the plan's summary with its `port` margins, when it planned


@dataclass(frozen=True)
class PortsResult:
    """Every candidate in grid order, the wall plane, the wall time and where it ran."""

    loaded: LoadedTask
    basis: WallBasis
    options: PortsOptions
    rows: list[PortRow]
    wall_s: float
    where: str
    task_path: Path | None = None
    started_utc: str = ""  # when the map started (provenance)


def _row(candidate: Candidate, outcome: Any) -> PortRow:
    if outcome.status == "passed":
        return PortRow(candidate, True, "", outcome.message, outcome.summary)
    return PortRow(candidate, False, outcome.category or "internal", outcome.message, outcome.summary)


def _jobs(path: Path, loaded: LoadedTask, candidates: list[Candidate]) -> tuple[dict[int, Any], dict[int, PortRow]]:
    """A batch job per candidate the task's checks accept; the refused ones as `geometry` rows, by index."""
    from ..batch.collect import job_text, robot_files
    from ..batch.records import Entry, Job
    from ..files.yaml_reader import parse_mapping, read_text
    from ..spec.task import patient_box
    from ..spec.task_file import task_from_mapping

    data = parse_mapping(read_text(path, "task"), str(path), "task")
    # The patient stays where it is while the port moves: its box is the task's own (by default around the
    # body at the task's trocar), not one around each candidate.
    box = patient_box(loaded.task)
    env = {**(data.get("environment") or {}),
           "patient": {"box": {"center_m": list(box.center_m), "size_m": list(box.size_m)}}}
    data = {**data, "environment": env}
    robot = robot_files(loaded.task.robot, path.parent)
    jobs: dict[int, Any] = {}
    refused: dict[int, PortRow] = {}
    for k, c in enumerate(candidates):
        cand = {**data, "trocar": list(c.point_m)}
        try:
            task_from_mapping(cand, f"trocar {list(c.point_m)}", default_name=loaded.name)
        except TaskError as exc:  # e.g. a stitch beyond body.radius_m from this trocar: not a crash, a cell
            lines = exc.lines()
            more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
            refused[k] = PortRow(c, False, "geometry", lines[0] + more, None)
            continue
        entry = Entry(run=f"port-{k:05d}", task=loaded.name, file=str(path))
        jobs[k] = Job(entry, COMMAND, job_text(cand, loaded.name, robot), robot, figures=False)
    return jobs, refused


def run_ports(
    task_path: Path,
    options: PortsOptions,
    on_start: Callable[[int], None] | None = None,
    on_done: Callable[[PortRow], None] | None = None,
) -> PortsResult:
    """Plan the task with each candidate trocar; usage mistakes and a malformed task raise TaskError first."""
    from ..batch.engine import BatchOptions, check_options
    from ..batch.runners import open_runner, run_dask, run_local
    from ..spec.task import body_normal
    from ..spec.task_file import load_task
    from ..workflows.provenance import utc_now
    from .grid import candidate_grid, check_grid, wall_basis

    started = utc_now()
    start = time.perf_counter()
    check_grid(options.radius_m, options.step_m)
    check_options(BatchOptions(command="plan", workers=options.workers, scheduler=options.scheduler,
                               scheduler_timeout_s=options.scheduler_timeout_s, figures=False))
    loaded = load_task(task_path)
    basis = wall_basis(loaded.task.trocar, body_normal(loaded.task))
    candidates = candidate_grid(basis, options.radius_m, options.step_m)
    rows: dict[int, PortRow] = {}

    def finish(k: int, row: PortRow) -> None:
        rows[k] = row
        if on_done is not None:
            on_done(row)

    # The local pool's workers warm up while the candidates are checked.
    with open_runner(options.scheduler, options.scheduler_timeout_s, options.workers, figures=False) as (
        runner, where
    ):
        jobs, refused = _jobs(Path(task_path), loaded, candidates)
        if on_start is not None:
            on_start(len(candidates))
        for k, row in refused.items():
            finish(k, row)
        index = {job.entry.run: k for k, job in jobs.items()}

        def done(job: Any, outcome: Any) -> None:
            k = index[job.entry.run]
            finish(k, _row(candidates[k], outcome))

        if options.scheduler is not None:
            run_dask(runner, list(jobs.values()), done)
        else:
            run_local(list(jobs.values()), runner, done)
    ordered = [rows[k] for k in range(len(candidates))]
    return PortsResult(loaded, basis, options, ordered, time.perf_counter() - start, where, Path(task_path), started)
