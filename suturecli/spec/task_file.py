"""Loading a task file: YAML -> pydantic schema -> the physical checks (`task_checks`), one error per problem."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..errors import TaskError
from ..files.yaml_reader import load_mapping
from .task import LoadedTask, Task
from .task_checks import task_problems
from .validation import validation_problems


def check_geometry(task: Task) -> None:
    """Raise TaskError with every physical problem of a validated task (see `task_checks`)."""
    problems = task_problems(task)
    if problems:
        raise TaskError(problems=problems)


def task_from_mapping(data: dict[str, Any], source: str, default_name: str = "task") -> LoadedTask:
    """Validate a parsed mapping as a task (pydantic schema, then geometry)."""
    try:
        task = Task.model_validate(data)
    except ValidationError as exc:
        raise TaskError(problems=[f"{source}: {p}" for p in validation_problems(exc, Task)]) from None
    try:
        check_geometry(task)
    except TaskError as exc:
        raise TaskError(problems=[f"{source}: {p}" for p in exc.problems]) from None
    return LoadedTask(task=task, name=task.name or default_name, source=None)


def load_task(path: Path) -> LoadedTask:
    """Read, validate and name a task file (name defaults to the file stem)."""
    path = Path(path)
    data = load_mapping(path, "task")
    loaded = task_from_mapping(data, str(path), default_name=path.stem)
    return loaded.model_copy(update={"source": path.resolve()})
