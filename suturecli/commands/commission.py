"""`suture commission`: measure what the dead-man stop rests on, on the robot's controller itself."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import handle_errors, resolve_task_path


@handle_errors
def commission(
    robot: Annotated[str, typer.Option("--robot", help="Robot controller host (TM5-700).", show_default=False)],
    tm_port: Annotated[int | None, typer.Option("--tm-port", help="Listen-node port.",
                                                show_default="the robot file's tm.listen_port, 5890")] = None,
    modbus_port: Annotated[int | None, typer.Option("--modbus-port", help="Modbus TCP port.",
                                                    show_default="the robot file's tm.modbus_port, 502")] = None,
    servo: Annotated[
        str | None, typer.Option("--servo", help="Servo drives: HOST:PORT (Modbus TCP) or /dev/ttyX (RTU).",
                                 show_default="ROBOT:PORT, PORT the robot file's servo.port")
    ] = None,
    yes: Annotated[bool, typer.Option("--yes", help="Do not ask whether the instrument is out of any body.")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Output folder for commission.json.",
                                             show_default="./suture-out/commission/")] = None,
    write: Annotated[Path | None, typer.Option(
        "--write", metavar="ROBOT.yaml", help="Also write a copy of the robot file with a tm.commissioned block "
                                              "(the measurements and the date); `suture run` reads it.")] = None,
    task: Annotated[str | None, typer.Option(
        "--task", help="Task file or bundled task name whose robot file is used and copied.",
        show_default="the bundled default task: robot tm5-700-lnd")] = None,
) -> None:
    """Measure the controller's listen node and Modbus behaviour that the dead-man stop rests on.

    With the instrument out of any body (asked unless --yes), joint 6 rolls a few degrees and the pitch
    disc moves 3 degrees and back. Writes DIR/commission.json and prints what each finding means for
    `suture run`. Exit 0 when the dead-man stop works, 1 when it does not (e.g. leaving the listen node
    keeps the motion), 2 bad option, 3 hardware error.

    Example: suture commission --robot 127.0.0.1 --modbus-port 1502 --servo 127.0.0.1:1503 --write robot.yaml
    """
    from ..errors import LimitsExceeded
    from ..reports.commission import print_commission
    from ..workflows.commission_job import commission_controller

    def confirm(text: str) -> bool:
        typer.echo(text)
        return True if yes else typer.confirm("Is the instrument out of any body, and may the arm move?", default=False)

    result, path = commission_controller(resolve_task_path(task), robot, tm_port, modbus_port, servo, out, write,
                                         confirm, lambda line: typer.echo(f"  {line}"))
    print_commission(result, title=f"commission: {robot}")
    typer.echo(f"wrote {path}" + (f" and {write}" if write is not None else ""))
    if not result.ok:
        raise LimitsExceeded("the dead-man stop does not work on this controller: leaving the listen node "
                             "must stop queued motion (see commission.json)")
