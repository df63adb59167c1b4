"""Turn the TASKS arguments into batch items: self-contained jobs, or rows whose outcome is already known.

Usage mistakes (a glob matching nothing, a folder) raise TaskError and stop the batch before it starts. A
task file that is missing or does not validate becomes one `error` row (category `invalid`), a sweep
variant whose geometry is impossible one `failed` row (category `geometry`), and the batch goes on.
"""

from __future__ import annotations

import glob
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from pydantic import ValidationError

from ..errors import TaskError
from ..files.yaml_reader import parse_mapping, read_text
from ..spec.validation import format_validation_error
from .records import INVALID, ROBOT_DIR, Entry, Job, Outcome, RobotFiles, error_outcome

NAME_MAX = 64  # the task schema's name pattern allows 64 characters
RESERVED = frozenset({"summary.csv", "summary.md", "timings.csv"})


class Item(NamedTuple):
    """One batch row before it runs: a job to run, or an outcome already known (invalid task)."""

    entry: Entry
    job: Job | None
    outcome: Outcome | None
    variant_files: tuple[str, RobotFiles] | None = None  # a sweep variant's task YAML and robot (kept in DIR/<run>/)


def _has_magic(pattern: str) -> bool:
    return any(ch in pattern for ch in "*?[")


def resolve_task_files(patterns: list[str]) -> list[Path]:
    """Files named or matched by `patterns` (globs sorted), each once, in argument order."""
    if not patterns:
        raise TaskError("TASKS: give at least one task file or glob")
    files: list[Path] = []
    seen: set[Path] = set()
    for pattern in patterns:
        if _has_magic(pattern):
            matches = [Path(p) for p in sorted(glob.glob(pattern, recursive=True)) if Path(p).is_file()]
            if not matches:
                raise TaskError(f"{pattern}: no task file matches this pattern")
        else:
            from ..spec.resources import find_bundled_task

            path = Path(pattern)
            if not path.exists():  # a bundled task by name, or a missing file (an error row of its own)
                path = find_bundled_task(pattern) or path
            if path.is_dir():
                raise TaskError(f"{pattern}: is a folder; give task files or a quoted glob such as '{pattern}/*.yaml'")
            matches = [path]
        for path in matches:
            key = path.resolve()
            if key not in seen:
                seen.add(key)
                files.append(path)
    return files


def robot_files(ref: str, relative_to: Path) -> RobotFiles:
    """The robot YAML and URDF a task names, as text to ship with its job."""
    from ..model.robot import load_robot_config
    from ..spec.resources import resolve_robot_file

    path = resolve_robot_file(ref, relative_to).resolve()
    text = read_text(path, "robot")
    config = load_robot_config(path)
    urdf_path = (path.parent / config.urdf).resolve()
    try:
        urdf_text = urdf_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskError(f"{path}: cannot read its URDF {urdf_path} ({exc})") from None
    if config.urdf != urdf_path.name:  # the worker keeps both files side by side
        data = parse_mapping(text, str(path), "robot")
        data["urdf"] = urdf_path.name
        text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    return RobotFiles(path.name, text, urdf_path.name, urdf_text, str(path))


def variant_name(base: str, index: int, count: int) -> str:
    """`<base>-<index>`, zero-padded to the sweep's size and short enough for the name pattern."""
    suffix = f"-{index:0{len(str(max(count - 1, 0)))}d}"
    return base[: NAME_MAX - len(suffix)] + suffix


def job_text(data: dict[str, Any], name: str, robot: RobotFiles) -> str:
    """A job's task YAML: the task's mapping named `name`, pointing at the job's copy of its robot files."""
    data = {**data, "name": name, "robot": f"{ROBOT_DIR}/{robot.yaml_name}"}
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def _invalid(entry: Entry, message: str) -> Item:
    return Item(entry, None, error_outcome(message, INVALID))


def _impossible(entry: Entry, message: str, files: tuple[str, RobotFiles]) -> Item:
    """A sweep variant the task's own checks refuse: the sweep reached a corner that cannot be done."""
    return Item(entry, None, Outcome(status="failed", message=" ".join(message.split()), category="geometry"), files)


def _file_items(path: Path, command: str, figures: bool) -> list[Item]:
    from ..spec.sweep_model import Sweep
    from ..spec.task import Task
    from ..spec.task_file import task_from_mapping
    from .sweep import expand_sweep

    entry = Entry(run=path.stem, task=path.stem, file=str(path))
    try:
        data = parse_mapping(read_text(path, "task"), str(path), "task")
        base_data = {k: v for k, v in data.items() if k != "sweep"}
        try:
            base = Task.model_validate(base_data)
        except ValidationError as exc:
            raise TaskError(f"{path}: {format_validation_error(exc, Task)}") from None
        name = base.name or path.stem
        entry = Entry(run=name, task=name, file=str(path))
        robot = robot_files(base.robot, path.parent)
        if "sweep" not in data:
            task_from_mapping(base_data, str(path), default_name=name)
            return [Item(entry, Job(entry, command, job_text(base_data, name, robot), robot, figures), None)]
        try:
            sweep = Sweep.model_validate(data["sweep"])
        except ValidationError as exc:
            raise TaskError(f"{path}: sweep.{format_validation_error(exc, Sweep)}") from None
    except TaskError as exc:
        return [_invalid(entry, "; ".join(exc.lines()))]
    variants = expand_sweep(base_data, base, sweep)
    items = []
    for v in variants:
        vname = variant_name(name, v.index, len(variants))
        ventry = Entry(run=vname, task=name, file=str(path), variant=v.index, values=v.values)
        files = (job_text(v.data, vname, robot), robot)
        try:
            task_from_mapping(v.data, f"{path} variant {v.index}", default_name=vname)
        except TaskError as exc:  # an impossible corner of the sweep is a row, not a crash
            items.append(_impossible(ventry, "; ".join(exc.lines()), files))
            continue
        job = Job(ventry, command, files[0], robot, figures)
        items.append(Item(ventry, job, None, files))
    return items


def _unique_runs(items: list[Item]) -> list[Item]:
    # Two files may share a task name; each still needs its own output folder.
    seen = set(RESERVED)
    out = []
    for item in items:
        run, k = item.entry.run, 1
        while run in seen:
            k += 1
            run = f"{item.entry.run}-{k}"
        seen.add(run)
        if run != item.entry.run:
            entry = replace(item.entry, run=run)
            job = replace(item.job, entry=entry) if item.job else None
            item = Item(entry, job, item.outcome, item.variant_files)
        out.append(item)
    return out


def collect_items(files: list[Path], command: str, figures: bool = True) -> list[Item]:
    """Every batch row of `files` in order: sweeps expanded, invalid tasks as error rows."""
    items: list[Item] = []
    for path in files:
        items.extend(_file_items(path, command, figures))
    return _unique_runs(items)
