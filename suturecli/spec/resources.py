"""Locate the bundled robot descriptions and tasks, installed or in a source checkout."""

from __future__ import annotations

from pathlib import Path

from ..errors import TaskError

_HERE = Path(__file__).resolve().parent.parent  # the package folder
DEFAULT_ROBOT = "tm5-700-lnd"
DEFAULT_TASK = "single-stitch"


def _data_dir(name: str) -> Path:
    # A wheel installs robots/ and tasks/ inside the package; a source or editable checkout keeps
    # them beside it. Never the current directory.
    for candidate in (_HERE / name, _HERE.parent / name):
        if candidate.is_dir():
            return candidate
    raise TaskError(f"bundled folder '{name}' is missing from the installation ({_HERE})")


def robots_dir() -> Path:
    """Folder of the bundled robot descriptions."""
    return _data_dir("robots")


def tasks_dir() -> Path:
    """Folder of the bundled example tasks."""
    return _data_dir("tasks")


def bundled_robots() -> list[str]:
    """Names of the bundled robots (robot YAML stems)."""
    return sorted(p.stem for p in robots_dir().glob("*.yaml"))


def bundled_tasks() -> list[Path]:
    """Paths of the bundled example tasks."""
    return sorted(tasks_dir().glob("*.yaml"))


def find_bundled_task(name: str) -> Path | None:
    """The bundled task called `name` (its file stem, with or without .yaml), or None."""
    stem = name.removesuffix(".yaml")
    if "/" in stem or "\\" in stem:
        return None
    path = tasks_dir() / f"{stem}.yaml"
    return path if path.is_file() else None


def default_task_path() -> Path:
    """The bundled default task (a single feasible throw)."""
    return tasks_dir() / f"{DEFAULT_TASK}.yaml"


def resolve_robot_file(ref: str, relative_to: Path | None = None) -> Path:
    """Turn a robot name (bundled) or a path to a robot YAML into a path."""
    if ref in bundled_robots():
        return robots_dir() / f"{ref}.yaml"
    path = Path(ref).expanduser()
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return path
    known = ", ".join(bundled_robots())
    raise TaskError(f"robot: unknown robot '{ref}' (bundled: {known}; or give a path to a robot .yaml)")
