"""`suture export`: a plan, sim or run folder as ROS 2 messages (replay.mcap)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import fail, handle_errors


@handle_errors
def export(
    folder: Annotated[Path, typer.Argument(help="A plan, sim or run folder (plan.csv, sim.csv or run.csv and "
                                           "summary.json).", show_default=False, metavar="DIR")],
    mcap: Annotated[bool, typer.Option("--mcap", help="Write ROS 2 messages in MCAP (CDR, definitions "
                                       "embedded): Foxglove, PlotJuggler, `ros2 bag play`.")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="The file to write (default: DIR/replay.mcap).")] = None,
    task: Annotated[Path | None, typer.Option("--task", help="The task file the folder was made from (default: "
                                              "the bundled task named in summary.json).")] = None,
) -> None:
    """Export a folder's motion: /joint_states, /tf, /tf_static, /robot_description, /suture/markers,
    /suture/phase, /suture/tip_error_m, /suture/rcm_error_m and (sim) /suture/needle_wrench.

    Needs the optional packages: pip install 'suturecli[ros]'. Exit 2 on a bad folder or without them.

    Example: suture export out/single-stitch/sim --mcap
    """
    if not mcap:
        fail("give a format: --mcap", 2)
    from ..replay.view import export_mcap

    path, counts = export_mcap(folder, out, task)
    typer.echo(f"wrote {path}: " + ", ".join(f"{topic} {n}" for topic, n in sorted(counts.items())))
