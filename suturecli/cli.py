"""The `suture` command line: wiring only; every command lives in suturecli/commands/."""

from __future__ import annotations

from typing import Annotated

import typer

from . import __version__
from .commands import batch as batch_cmd
from .commands import calibrate as calibrate_cmd
from .commands import commission as commission_cmd
from .commands import emulate as emulate_cmd
from .commands import export as export_cmd
from .commands import plan as plan_cmd
from .commands import ports as ports_cmd
from .commands import robust as robust_cmd
from .commands import run as run_cmd
from .commands import sim as sim_cmd
from .commands import task_tools
from .commands import view as view_cmd
from .commands.common import SutureCommand, SutureGroup

app = typer.Typer(
    name="suture",
    help="Plan, simulate and execute autonomous RCM suturing with a TM5-700 + EndoWrist.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: rendering it with rich costs 0.1 s, a whole start-up again
    cls=SutureGroup,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"suturecli {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """suturecli: plan, simulate and execute autonomous RCM suturing."""


for name, func in (("plan", plan_cmd.plan), ("sim", sim_cmd.sim), ("run", run_cmd.run), ("check", task_tools.check),
                   ("tasks", task_tools.tasks), ("init", task_tools.init), ("schema", task_tools.schema),
                   ("emulate", emulate_cmd.emulate), ("batch", batch_cmd.batch),
                   ("ports", ports_cmd.ports), ("commission", commission_cmd.commission), ("view", view_cmd.view),
                   ("export", export_cmd.export),
                   ("robust", robust_cmd.robust)):
    app.command(name, cls=SutureCommand)(func)
app.add_typer(calibrate_cmd.app, name="calibrate")


def run() -> None:
    """Console-script entry point."""
    app()
