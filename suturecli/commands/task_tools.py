"""`suture check`, `suture tasks`, `suture init` and `suture schema`: the task files themselves."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Annotated

import typer

from .common import TASK_HELP, handle_errors, resolve_task_path

INIT_HEADER = """\
# {name}: a suturecli task, copied from the bundled task '{source}' by `suture init`.
# Edit it, then: suture check {file}   (validates it and plans it without writing anything)
#                suture plan {file}    (writes ./suture-out/{name}/plan/)
# SI units everywhere: metres, seconds, radians unless a key ends in _deg. Points are in the robot's base
# frame (z up, the robot's base at the origin). Required keys: trocar, needle.radius, stitches (entry and
# exit of each throw, on the tissue surface), gains.k1, gains.k2, damping.sigma0, damping.p_s. Every other
# key has a default; `suture schema` lists them all with their units.
"""


@handle_errors
def check(
    task: Annotated[Path, typer.Argument(help=TASK_HELP, show_default=False, metavar="TASK")],
    validate_only: Annotated[bool, typer.Option("--validate-only", help="Validate the file; do not plan it.")] = False,
) -> None:
    """Validate a task file and plan it without writing anything.

    Exit 0 valid and feasible, 1 valid but infeasible (the line names the category, where it fails and a
    remedy), 2 malformed (every problem, one line each).

    Example: suture check my-task.yaml
    """
    from ..model.robot import load_robot
    from ..planning.remedies import plan_checked
    from ..spec.task_file import load_task

    path = resolve_task_path(task)
    loaded = load_task(path)
    load_robot(loaded.task.robot, loaded.source.parent if loaded.source else None)
    what = f"{loaded.name}, {len(loaded.task.stitches)} stitch(es), robot {loaded.task.robot}"
    if validate_only:
        typer.echo(f"{task}: ok ({what}; valid, not planned)")
        return
    plan = plan_checked(loaded)  # an infeasible task's remedy is tried before it is printed
    typer.echo(f"{task}: ok ({what}; feasible: {float(plan.t[-1]):.1f} s dock to dock)")


@handle_errors
def tasks() -> None:
    """List the bundled tasks, which every command accepts by name.

    Example: suture tasks, then suture plan three-throw
    """
    from ..files.yaml_reader import load_mapping
    from ..spec.resources import bundled_tasks, tasks_dir

    rows = []
    for path in bundled_tasks():
        data = load_mapping(path, "task")
        n = len(data.get("stitches") or [])
        rows.append((path.stem, f"{n} throw{'s' if n != 1 else ''}", str(data.get("description") or "")))
    width = max(len(r[0]) for r in rows)
    for name, throws, description in rows:
        typer.echo(f"{name:<{width}}  {throws:<9}  {description}")
    typer.echo(f"(in {tasks_dir()}; copy one to edit: suture init my-task --from {rows[0][0]})")


def _target(name: str) -> tuple[Path, str]:
    """(file to write, task name) for `suture init NAME`: NAME or NAME.yaml, in the current folder or a path."""
    from ..errors import TaskError

    path = Path(name)
    if path.suffix not in (".yaml", ".yml"):
        path = path.with_name(path.name + ".yaml")
    stem = path.stem
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}", stem):
        raise TaskError(f"NAME: {stem!r} is not a task name (letters, digits, '.', '_', '-'; at most 64)")
    return path, stem


@handle_errors
def init(
    name: Annotated[str, typer.Argument(help="Name of the new task (writes NAME.yaml), or a path ending in .yaml.",
                                        show_default=False, metavar="NAME")],
    source: Annotated[str, typer.Option("--from", help="Bundled task to start from (see `suture tasks`).")] = (
        "single-stitch"),
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Write a commented copy of a bundled task to edit (NAME.yaml; never overwritten without --force).

    Example: suture init my-task --from three-throw
    """
    from ..errors import TaskError
    from ..files.atomic import write_text_atomic
    from ..spec.resources import bundled_tasks, find_bundled_task
    from ..spec.task_file import load_task

    template = find_bundled_task(source)
    if template is None:
        known = ", ".join(p.stem for p in bundled_tasks())
        raise TaskError(f"--from: no bundled task {source!r} (bundled: {known})")
    path, stem = _target(name)
    if path.exists() and not force:
        raise TaskError(f"{path}: exists; choose another NAME or add --force")
    body = template.read_text(encoding="utf-8")
    body, count = re.subn(r"(?m)^name:.*$", f"name: {stem}", body, count=1)
    if count == 0:
        body = f"name: {stem}\n" + body
    text = INIT_HEADER.format(name=stem, source=template.stem, file=path) + body
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TaskError(f"{path}: cannot write ({exc.strerror})") from None
    write_text_atomic(path, text)
    load_task(path)  # the copy must validate as it stands
    typer.echo(f"wrote {path} (from {template.stem}); next: suture check {path}")


@handle_errors
def schema() -> None:
    """Print the JSON schema of task files (for editor completion).

    Example: suture schema > task.schema.json
    """
    from ..spec.task import task_schema

    typer.echo(json.dumps(task_schema(), indent=2))
