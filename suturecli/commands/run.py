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
) -> None:
    """Execute a task on the robot under the safety supervisor.

    Exit 0 completed within run.limits, 1 infeasible (nothing moved) or outside the limits, 2 malformed
    task or option, 3 hardware or safety stop.

    Example: suture run single-stitch --robot 127.0.0.1 --modbus-port 1502 --servo 127.0.0.1:1503
    """
    from ..errors import LimitsExceeded
    from ..reports.terminal import print_summary
    from ..workflows.run_job import execute_run

    def confirm(text: str) -> bool:
        typer.echo(text)
        return True if yes else typer.confirm("Move the robot now?", default=False)

    summary = execute_run(resolve_task_path(task), robot, tm_port, modbus_port, servo, out, recover, confirm,
                          typer.echo)
    if summary is None:  # nothing to recover
        return
    print_summary(summary, title=f"run: {summary['task']}")
    if not summary["ok"]:
        raise LimitsExceeded("run outside acceptance limits: " + "; ".join(summary["failures"]))
