"""`suture robust`: the chance that a stitch lands where planned, given the set-up's uncertainty."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from ..workflows.output_folder import output_dir
from .common import OUT_HELP, TASK_HELP, handle_errors, resolve_task_path


@handle_errors
def robust(
    task: Annotated[Path, typer.Argument(help=TASK_HELP, show_default=False, metavar="TASK")],
    trials: Annotated[int, typer.Option("--trials", help="Number of trials (drawn truths).")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the draws: the same seed gives the same files.")] = 0,
    command: Annotated[str, typer.Option("--command", help="sim: simulate each trial's plant; plan: kinematics "
                                         "only (fast).")] = "sim",
    calibration: Annotated[Path | None, typer.Option(
        "--calibration", help="Take the trocar's sigma from a `suture calibrate trocar --json` result.")] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Local worker processes (default: one per core).")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Run on the Dask cluster at tcp://HOST:PORT instead.")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help=OUT_HELP.format(command="robust"))] = None,
) -> None:
    """Estimate the chance that the task's stitches land where planned, given its `uncertainty` section.

    Each trial draws a truth (trocar, tip offset, wrist servo zeros, plant and needle) from the task's
    `uncertainty`, plans with the task as written and measures the plan's execution against that truth (the
    RCM error at the true trocar). A trial succeeds when the plan is feasible and its errors are within
    `run.limits` accept_tip_error_m / accept_rcm_error_m. DIR gets robust.csv (a row per trial), summary.json
    (success probability, Wilson 95 % interval, quantiles, Spearman sensitivities) and robust.png (the
    distributions against the acceptance limits, and the sensitivities as a tornado chart). Exit 0 when
    the interval's lower bound is at least acceptance.min_success, 1 below, 2 on bad input.

    Example: suture robust three-throw --command plan --trials 500
    """
    from ..batch.runners import start_worker_server
    from ..robust.trials import RobustOptions, check_options

    options = RobustOptions(trials=trials, seed=seed, command=command, workers=workers, scheduler=scheduler,
                            calibration=calibration)
    check_options(options)  # bad options and a missing task fail before any worker starts
    path = resolve_task_path(task)
    if scheduler is None:
        start_worker_server(figures=False)
    from ..reports.progress import ProgressBar
    from ..robust.robust_files import robust_summary, write_robust_csv
    from ..robust.trials import run_robust

    bar, good = ProgressBar("robust", note="{task.fields[ok]} succeeded"), [0]
    first: dict[str, str] = {}  # the first message of each failure category, said once at the end

    def done(trial: Any) -> None:
        good[0] += trial.success
        if not trial.success:
            first.setdefault(trial.category, f"trial {trial.trial}: {trial.message}")
        if trial.category == "internal":
            from rich.markup import escape

            bar.print(f"[red]error[/red]  trial {trial.trial}: {escape(trial.message)}")
        bar.update(advance=1, ok=good[0])

    try:
        result = run_robust(path, options, on_start=lambda total: bar.start(total, ok=0), on_done=done)
    finally:
        bar.stop()
    folder = output_dir(out, result.loaded.name, "robust")
    write_robust_csv(folder / "robust.csv", result)
    summary = robust_summary(result)
    from ..files.writers import write_summary

    write_summary(folder / "summary.json", summary)
    from ..figures.robust import robust_figure
    from ..robust.robust_files import error_columns

    robust_figure(folder / "robust.png", error_columns(result), summary)
    for category, message in sorted(first.items()):
        typer.echo(f"{summary['failure_categories'][category]} trial(s) failed ({category}), e.g. {message}")
    low, high = summary["success_ci95"]
    typer.echo(f"{summary['trials']} trials ({command}): success {summary['success_probability']:.3f} "
               f"(95 % CI {low:.3f}..{high:.3f}); {result.wall_s:.1f} s on {result.where}; files in {folder}")
    if not summary["ok"]:
        typer.echo(f"error: success interval's lower bound {low:.3f} < acceptance.min_success "
                   f"{summary['min_success']:g}", err=True)
        raise typer.Exit(1)
