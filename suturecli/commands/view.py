"""`suture view`: the 3-D replay page (view.html) of a plan, sim or run folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import handle_errors


@handle_errors
def view(
    folder: Annotated[Path, typer.Argument(help="A plan, sim or run folder (plan.csv, sim.csv or run.csv and "
                                           "summary.json).", show_default=False, metavar="DIR")],
    task: Annotated[Path | None, typer.Option("--task", help="The task file the folder was made from (default: "
                                              "the bundled task named in summary.json).")] = None,
    open_page: Annotated[bool, typer.Option("--open", help="Open the page in the web browser.")] = False,
) -> None:
    """Write DIR/view.html: the robot, trocar, body wall, tissue and needle in 3-D, replayed over time.

    One self-contained file (no network needed; open it from disk). Exit 2 when DIR is not such a folder.

    Example: suture view out/single-stitch/plan --open
    """
    from ..replay.view import write_view

    path = write_view(folder, task_file=task)
    typer.echo(f"wrote {path}")
    if open_page:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())
