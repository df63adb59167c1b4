"""`suture plan`: the kinematic pipeline, its CSV, summary and figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import OUT_HELP, TASK_HELP, handle_errors, resolve_task_path


@handle_errors
def plan(
    task: Annotated[Path, typer.Argument(help=TASK_HELP, show_default=False, metavar="TASK")],
    out: Annotated[Path | None, typer.Option("--out", help=OUT_HELP.format(command="plan"))] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the PNG figures.")] = False,
) -> None:
    """Plan an RCM-respecting joint trajectory, dock to dock.

    Exit 0 within the task's acceptance limits, 1 infeasible or outside them (summary.json and figures still
    written), 2 malformed task.

    Example: suture plan three-throw --out out/
    """
    from ..reports.terminal import print_summary
    from ..workflows.plan_job import execute_plan

    summary = execute_plan(resolve_task_path(task), out, figures=not no_figures)
    print_summary(summary, title=f"plan: {summary['task']}")
    if not summary["ok"]:
        typer.echo("error: plan outside acceptance limits: " + "; ".join(summary["failures"]), err=True)
        raise typer.Exit(1)
