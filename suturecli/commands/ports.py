"""`suture ports`: a port-placement map for a task (where the trocar can go, and how comfortably)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from ..workflows.output_folder import output_dir
from .common import OUT_HELP, TASK_HELP, handle_errors, resolve_task_path


def write_best(task_path: Path, folder: Path, trocar_m: list[float]) -> Path:
    """A copy of the task file in folder with `trocar` set to trocar_m (to 0.1 um), every other byte (comments)
    kept; a robot named by a relative path is pointed at the same file by its absolute path."""
    from ..files.atomic import write_text_atomic
    from ..files.yaml_edit import set_number_list, set_string, write_validated
    from ..files.yaml_reader import read_text
    from ..model.robot import load_robot
    from ..spec.resources import bundled_robots, resolve_robot_file
    from ..spec.task_file import load_task

    text = read_text(task_path, "task")
    new = set_number_list(text, str(task_path), ("trocar",), trocar_m)
    robot = load_task(task_path).task.robot
    if robot not in bundled_robots() and not Path(robot).expanduser().is_absolute():
        new = set_string(new, str(task_path), ("robot",), str(resolve_robot_file(robot, task_path.parent).resolve()))

    def validate(path: Path) -> None:  # the copy must plan as it stands: its task and its robot
        load_robot(load_task(path).task.robot, path.parent)

    target = folder / f"{task_path.stem}-best-port.yaml"
    write_text_atomic(target, text)  # write_validated replaces an existing file
    try:
        write_validated(target, new, validate)
    except BaseException:
        target.unlink(missing_ok=True)
        raise
    return target


@handle_errors
def ports(
    task: Annotated[Path, typer.Argument(help=TASK_HELP, show_default=False, metavar="TASK")],
    radius_m: Annotated[float, typer.Option("--radius-m", help="Candidates within this distance of the task's "
                                            "trocar, on the body wall [m].")] = 0.08,
    step_m: Annotated[float, typer.Option("--step-m", help="Grid spacing on the body wall [m].")] = 0.01,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Local worker processes (default: one per core).")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Run on the Dask cluster at tcp://HOST:PORT instead.")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help=OUT_HELP.format(command="ports"))] = None,
    write_best_task: Annotated[
        bool, typer.Option("--write-best", help="Also write a copy of the task with `trocar` set to the best port.")
    ] = False,
) -> None:
    """Map where the trocar can go: plan the task from every port on a grid around its trocar.

    Candidates lie on the body wall (the plane through the trocar with the body normal) within --radius-m
    of the task's trocar, --step-m apart; each is planned as `suture plan` would (local cores or a Dask
    cluster), without figures. DIR gets ports.csv (feasible or the reason category, and the margins),
    ports.png (the map) and summary.json (`best_trocar_m`: the feasible port with the best score, the
    least of its normalised joint, wrist and manipulability margins). Exit 0 when some port is feasible,
    1 when none is, 2 on bad input.

    Example: suture ports single-stitch --step-m 0.02 --write-best
    """
    from ..batch.runners import start_worker_server
    from ..ports.grid import check_grid

    check_grid(radius_m, step_m)  # bad options and a missing task fail before any worker starts
    path = resolve_task_path(task)
    if scheduler is None:
        start_worker_server(figures=False)  # the workers' preload overlaps the checks below
    from ..ports.mapping import PortsOptions, run_ports
    from ..ports.port_files import write_port_map

    options = PortsOptions(radius_m=radius_m, step_m=step_m, workers=workers, scheduler=scheduler)
    from ..reports.progress import ProgressBar

    bar, feasible = ProgressBar("ports", note="{task.fields[feasible]} feasible"), [0]  # candidates, feasible so far

    def done(row: Any) -> None:
        feasible[0] += row.feasible
        if row.reason == "internal":  # a crash is not a property of the port: say so as it happens
            from rich.markup import escape

            bar.print(f"[red]error[/red]  trocar {list(row.candidate.point_m)}: {escape(row.message)}")
        bar.update(advance=1, feasible=feasible[0])

    try:
        result = run_ports(path, options, on_start=lambda total: bar.start(total, feasible=0), on_done=done)
    finally:
        bar.stop()
    folder = output_dir(out, result.loaded.name, "ports")
    summary = write_port_map(result, folder)
    reasons = ", ".join(f"{n} {r}" for r, n in summary["reasons"].items()) or "none"
    own = "feasible" if summary["task_trocar_feasible"] else f"infeasible ({summary['task_trocar_reason']})"
    typer.echo(f"{summary['candidates']} candidate trocars: {summary['feasible']} feasible; infeasible: {reasons}; "
               f"the task's trocar is {own}; {result.wall_s:.1f} s on {result.where}")
    if summary["best_trocar_m"] is None:
        typer.echo(f"error: no feasible port within {radius_m:g} m of the task's trocar; map in {folder}", err=True)
        raise typer.Exit(1)
    typer.echo(f"best trocar {summary['best_trocar_m']} m (score {summary['best']['score']:.3f}); map in {folder}")
    if write_best_task:
        target = write_best(path, folder, summary["best_trocar_m"])
        typer.echo(f"wrote {target} (trocar {summary['best_trocar_m']} m)")
