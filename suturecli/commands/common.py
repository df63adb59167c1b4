"""Helpers shared by the command modules: error handling, output folders, task loading."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer

from ..errors import SutureError

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int) -> None:
    """Print one line to stderr and exit with `code`."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def handle_errors(func: F) -> F:
    """Turn expected failures (SutureError) into one line on stderr and their exit code."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except SutureError as exc:
            fail(str(exc).replace("\n", " "), exc.exit_code)
        except KeyboardInterrupt:
            typer.echo("error: interrupted", err=True)
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]


def resolve_task_path(task: Path | None) -> Path:
    """The task argument, or the bundled default task when none is given."""
    if task is not None:
        return task
    from ..resources import default_task_path

    return default_task_path()


def output_dir(out: Path | None, task_name: str) -> Path:
    """DIR, default ./suture-out/<task name>/ (created)."""
    path = out if out is not None else Path("suture-out") / task_name
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from ..errors import TaskError

        raise TaskError(f"--out: cannot create output folder {path} ({exc.strerror})") from None
    return path


def stderr_is_tty() -> bool:
    return sys.stderr.isatty()
