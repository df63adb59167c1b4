"""`suture check` and `suture schema`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .common import handle_errors


@handle_errors
def check(
    task: Annotated[Path, typer.Argument(help="Task YAML file to validate.", show_default=False)],
) -> None:
    """Validate a task file without planning. Example: suture check tasks/single-stitch.yaml"""
    from ..robot import load_robot
    from ..task import load_task

    loaded = load_task(task)
    load_robot(loaded.task.robot, loaded.source.parent if loaded.source else None)
    typer.echo(f"{task}: ok ({loaded.name}, {len(loaded.task.stitches)} stitch(es), robot {loaded.task.robot})")


@handle_errors
def schema() -> None:
    """Print the JSON schema of task files (for editor completion). Example: suture schema > task.schema.json"""
    from ..task import task_schema

    typer.echo(json.dumps(task_schema(), indent=2))
