"""`run_robust`: the trials of `suture robust` on the batch engine (local pool or Dask cluster)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import TaskError
from ..spec.task import LoadedTask
from ..spec.uncertainty import Uncertainty

COMMANDS = ("plan", "sim")  # --command: kinematics only, or the simulated plant too
MAX_TRIALS = 100_000


@dataclass(frozen=True)
class RobustOptions:
    """The trials and where they run (CLI flags; never read from a file)."""

    trials: int = 200
    seed: int = 0
    command: str = "sim"
    workers: int | None = None
    scheduler: str | None = None
    scheduler_timeout_s: float = 10.0
    calibration: Path | None = None  # a `suture calibrate trocar --json` result: its sigma_m is the trocar's


class Trial(NamedTuple):
    """One trial: its number, seed, drawn truth, and what came back."""

    trial: int
    seed: int
    truth: dict[str, float]
    success: bool
    category: str  # "" on success; an infeasibility category, "acceptance", "plan_acceptance", "internal"...
    message: str
    summary: dict[str, Any] | None
    wall_s: float


@dataclass(frozen=True)
class RobustResult:
    loaded: LoadedTask
    uncertainty: Uncertainty
    options: RobustOptions
    trials: list[Trial]
    wall_s: float
    where: str


def check_options(options: RobustOptions) -> None:
    """Usage mistakes as TaskError (exit 2) before any worker starts."""
    if not 1 <= options.trials <= MAX_TRIALS:
        raise TaskError(f"--trials: must be between 1 and {MAX_TRIALS}, got {options.trials}")
    if not 0 <= options.seed <= 2**32 - 1:
        raise TaskError(f"--seed: must be between 0 and 4294967295, got {options.seed}")
    if options.command not in COMMANDS:
        raise TaskError(f"--command: must be one of {', '.join(COMMANDS)}, got '{options.command}'")


def calibrated_sigma(path: Path) -> list[float]:
    """The trocar's [x, y, z] 1-sigma from a `suture calibrate trocar --json` result [m]."""
    import json

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise TaskError(f"--calibration: cannot read {path} ({exc.strerror})") from None
    except ValueError as exc:
        raise TaskError(f"--calibration: {path} is not JSON ({exc})") from None
    sigma = data.get("sigma_m") if isinstance(data, dict) else None
    if (not isinstance(sigma, list) or len(sigma) != 3
            or not all(isinstance(v, int | float) and 0.0 <= v <= 0.05 for v in sigma)):
        raise TaskError(f"--calibration: {path} has no `sigma_m` [x, y, z] within 0..0.05 m "
                        "(a `suture calibrate trocar --json` result)")
    return [float(v) for v in sigma]


def _uncertainty(loaded: LoadedTask, options: RobustOptions) -> Uncertainty:
    u = loaded.task.uncertainty
    if options.calibration is not None:
        u = u.model_copy(update={"trocar_sigma_m": calibrated_sigma(options.calibration)})
    return u


def _trial(k: int, seed: int, truth: dict[str, float], outcome: Any) -> Trial:
    summary = outcome.summary
    category = outcome.category if outcome.status != "passed" else ""
    if summary is not None and category == "acceptance":
        category = summary.get("category") or category
    return Trial(k, seed, truth, outcome.status == "passed", category, outcome.message, summary, outcome.wall_s)


def run_robust(
    task_path: Path,
    options: RobustOptions,
    on_start: Callable[[int], None] | None = None,
    on_done: Callable[[Trial], None] | None = None,
) -> RobustResult:
    """Every trial, in trial order; usage mistakes and a malformed task raise TaskError first."""
    from ..batch.collect import job_text, robot_files
    from ..batch.engine import BatchOptions
    from ..batch.engine import check_options as check_batch
    from ..batch.records import Entry, Job
    from ..batch.runners import open_runner, run_dask, run_local
    from ..files.yaml_reader import parse_mapping, read_text
    from ..spec.task_file import load_task
    from ..workflows.robust_job import PLAN_COMMAND, SIM_COMMAND
    from .truths import draw_truth, trial_seed

    start = time.perf_counter()
    check_options(options)
    check_batch(BatchOptions(command="plan", workers=options.workers, scheduler=options.scheduler,
                             scheduler_timeout_s=options.scheduler_timeout_s, figures=False))
    loaded = load_task(task_path)
    u = _uncertainty(loaded, options)
    data = parse_mapping(read_text(task_path, "task"), str(task_path), "task")
    robot = robot_files(loaded.task.robot, Path(task_path).parent)
    text = job_text(data, loaded.name, robot)
    command = PLAN_COMMAND if options.command == "plan" else SIM_COMMAND
    seeds = [trial_seed(options.seed, k) for k in range(options.trials)]
    truths = [draw_truth(u, s) for s in seeds]
    jobs = [Job(Entry(run=f"trial-{k:05d}", task=loaded.name, file=str(task_path),
                      values={**truths[k], "seed": seeds[k]}), command, text, robot, figures=False)
            for k in range(options.trials)]
    index = {job.entry.run: k for k, job in enumerate(jobs)}
    done: dict[int, Trial] = {}

    def finish(job: Any, outcome: Any) -> None:
        k = index[job.entry.run]
        done[k] = _trial(k, seeds[k], truths[k], outcome)
        if on_done is not None:
            on_done(done[k])

    with open_runner(options.scheduler, options.scheduler_timeout_s, options.workers, figures=False) as (
        runner, where
    ):
        if on_start is not None:
            on_start(len(jobs))
        if options.scheduler is not None:
            run_dask(runner, jobs, finish)
        else:
            run_local(jobs, runner, finish)
    return RobustResult(loaded, u, options, [done[k] for k in range(len(jobs))], time.perf_counter() - start, where)
