"""`suture run`: execute a task on the TM5-700 and the EndoWrist servos under the safety supervisor."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import OUT_HELP, TASK_HELP, handle_errors, resolve_task_path


@handle_errors
def run(
    task: Annotated[Path, typer.Argument(help=TASK_HELP, show_default=False, metavar="TASK")],
    robot: Annotated[str, typer.Option("--robot", help="Robot controller host (TM5-700).", show_default=False)],
    tm_port: Annotated[int | None, typer.Option("--tm-port", help="Listen-node port.",
                                                show_default="the robot file's tm.listen_port, 5890")] = None,
    modbus_port: Annotated[int | None, typer.Option("--modbus-port", help="Modbus TCP port.",
                                                    show_default="the robot file's tm.modbus_port, 502")] = None,
    servo: Annotated[
        str | None, typer.Option("--servo", help="Servo drives: HOST:PORT (Modbus TCP) or /dev/ttyX (RTU).",
                                 show_default="ROBOT:PORT, PORT the robot file's servo.port")
    ] = None,
    yes: Annotated[bool, typer.Option("--yes", help="Do not ask for confirmation before moving.")] = False,
    out: Annotated[Path | None, typer.Option("--out", help=OUT_HELP.format(command="run"))] = None,
    recover: Annotated[bool, typer.Option(
        "--recover", help="After a stop mid-sequence: back the instrument out along the plan to its dock pose, "
                          "logging into the stopped run's folder.")] = False,
    air_offset: Annotated[float | None, typer.Option(
        "--air-offset", metavar="M",
        help="Air run: rehearse the whole sequence with the trocar, tissue and body moved M metres out along the "
             "body's normal (e.g. --air-offset 0.2; it must exceed how deep the task goes), into air-run/.",
        show_default=False)] = None,
    speed_scale: Annotated[float | None, typer.Option(
        "--speed-scale", metavar="S", help="Air run: the timing slowed by S (durations / S).",
        show_default="0.5")] = None,
) -> None:
    """Execute a task on the robot under the safety supervisor.

    Exit 0 completed within run.limits, 1 infeasible (nothing moved) or outside the limits, 2 malformed
    task or option, 3 hardware or safety stop.

    Example: suture run single-stitch --robot 127.0.0.1 --modbus-port 1502 --servo 127.0.0.1:1503
    Rehearsal in the air: suture run single-stitch --robot 127.0.0.1 ... --air-offset 0.2 --speed-scale 0.5
    """
    from ..errors import LimitsExceeded, TaskError
    from ..planning.air_run import DEFAULT_SPEED_SCALE
    from ..reports.terminal import print_summary
    from ..workflows.run_job import execute_run

    if speed_scale is not None and air_offset is None:
        raise TaskError("--speed-scale: only with --air-offset (a real run keeps the task's timing)")
    air = None if air_offset is None else (air_offset, DEFAULT_SPEED_SCALE if speed_scale is None else speed_scale)

    def confirm(text: str) -> bool:
        typer.echo(text)
        return True if yes else typer.confirm("Move the robot now?", default=False)

    summary = execute_run(resolve_task_path(task), robot, tm_port, modbus_port, servo, out, recover, confirm,
                          typer.echo, air)
    if summary is None:  # nothing to recover
        return
    print_summary(summary, title=f"run: {summary['task']}")
    if not summary["ok"]:
        raise LimitsExceeded("run outside acceptance limits: " + "; ".join(summary["failures"]))
