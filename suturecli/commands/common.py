"""Helpers shared by the command modules: error handling, output folders, task loading."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer
from typer.core import TyperCommand, TyperGroup

from ..errors import SutureError

F = TypeVar("F", bound=Callable[..., Any])

TASK_HELP = "Task YAML file, or the name of a bundled task (see `suture tasks`)."
OUT_HELP = "Output folder, exactly this one (default: ./suture-out/TASK-NAME/{command}/)."


def _no_flag_placeholders(params: list[Any]) -> list[Any]:
    for param in params:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""
    return params


class SutureCommand(TyperCommand):
    """Typer's command, with on/off flags shown without a value placeholder (`--yes`, not `--yes <bool>`)."""

    def get_params(self, ctx: Any) -> list[Any]:
        return _no_flag_placeholders(super().get_params(ctx))


class SutureGroup(TyperGroup):
    """Typer's command group, flags shown as in SutureCommand."""

    def get_params(self, ctx: Any) -> list[Any]:
        return _no_flag_placeholders(super().get_params(ctx))


def fail(message: str, code: int) -> None:
    """Print one line to stderr and exit with `code`."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def handle_errors(func: F) -> F:
    """Turn expected failures (SutureError) into lines on stderr (one per problem) and their exit code."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except SutureError as exc:
            for line in exc.lines():
                typer.echo(f"error: {line}", err=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            typer.echo("error: interrupted", err=True)
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]


def resolve_task_path(task: Path | str | None) -> Path:
    """The task argument as a file: a path, or the name of a bundled task (`three-throw`); None is the
    bundled default task. A file of that name in the current folder wins over a bundled task."""
    from ..spec.resources import default_task_path, find_bundled_task

    if task is None:
        return default_task_path()
    path = Path(task)
    if path.exists():
        return path
    bundled = find_bundled_task(str(task))
    if bundled is not None:
        return bundled
    from ..errors import TaskError
    from ..spec.resources import bundled_tasks

    names = ", ".join(p.stem for p in bundled_tasks())
    raise TaskError(f"{task}: task file not found (nor a bundled task: {names}; `suture tasks` lists them)")


def stderr_is_tty() -> bool:
    return sys.stderr.isatty()
