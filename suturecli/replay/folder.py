"""Read a plan, sim or run folder for a replay: which log it holds (plan.csv, sim.csv or run.csv), its rows,
and the task it was made from (summary.json's `task`: a bundled task of that name, or the task file given)."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TaskError
from .scene_data import Log

LOGS = ("run.csv", "sim.csv", "plan.csv")  # one folder holds one; a run folder may also be a recovery's
JOINTS = [f"q{i}" for i in range(1, 9)]
TIP = ["tip_x_m", "tip_y_m", "tip_z_m"]
LOG_CHUNK_ROWS = 4096  # lines of a log parsed at a time


def find_log(folder: Path) -> Path:
    """The folder's log, or TaskError naming the folder."""
    if not folder.is_dir():
        raise TaskError(f"DIR: {folder} is not a folder")
    for name in LOGS:
        if (folder / name).is_file():
            return folder / name
    raise TaskError(f"DIR: {folder} holds none of {', '.join(LOGS)} (a plan, sim or run folder)")


def _row_bound(path: Path) -> int:
    """At least the number of rows below the header (the lines of the file, counted in 1 MiB blocks)."""
    lines = 0
    with path.open("rb") as fh:
        while block := fh.read(1 << 20):
            lines += block.count(b"\n")
    return lines + 1


def _read_rows(path: Path, usecols: list[int], phase_col: int) -> tuple[np.ndarray, list[str]]:
    """(numbers (N, len(usecols)), phase of each row) of a log, LOG_CHUNK_ROWS lines parsed at a time into one
    array: a 20-throw plan.csv (49 MB) read whole by np.loadtxt costs twice its numbers in parser buffers."""
    data = np.empty((_row_bound(path), len(usecols)))
    phases: list[str] = []
    names: dict[str, str] = {}  # one str object per phase name, not one per row
    n = 0
    with path.open(newline="", encoding="utf-8") as fh:
        next(fh, None)
        while lines := list(itertools.islice(fh, LOG_CHUNK_ROWS)):
            try:
                block = np.loadtxt(lines, delimiter=",", usecols=usecols, dtype=float, ndmin=2)
                phase = np.loadtxt(lines, delimiter=",", usecols=phase_col, dtype=str, ndmin=1)
            except ValueError as exc:
                raise TaskError(f"{path}: unreadable row after row {n} ({exc})") from None
            data[n:n + len(block)] = block
            phases.extend(names.setdefault(str(p), str(p)) for p in phase)
            n += len(block)
    return data[:n], phases


def read_log(path: Path) -> Log:
    """The rows of plan.csv / sim.csv / run.csv (floats exactly as written; numpy's C parser: 40 000 rows in
    a fraction of a second); q, tip and the wrench are views of one array of the numbers read."""
    kind = path.stem
    with path.open(newline="", encoding="utf-8") as fh:
        header = next(csv.reader(fh), [])
    col = {name: i for i, name in enumerate(header)}
    missing = [c for c in ["t_s", *JOINTS, *TIP, "tip_error_m", "rcm_error_m", "phase"] if c not in col]
    if missing:
        raise TaskError(f"{path}: missing column {missing[0]}")
    force = "needle_force_N" in col
    names = ["t_s", *JOINTS, *TIP, "tip_error_m", "rcm_error_m"]
    names += ["needle_force_N", "needle_fx_N", "needle_fy_N", "needle_fz_N"] if force else []
    data, phase = _read_rows(path, [col[n] for n in names], col["phase"])
    if len(data) == 0:
        raise TaskError(f"{path}: no rows")

    def cols(first: str, count: int = 1) -> np.ndarray:  # views of the one array read: no copies
        i = names.index(first)
        return data[:, i] if count == 1 else data[:, i:i + count]

    return Log(kind=kind, t_s=cols("t_s"), q=cols("q1", 8), tip=cols(TIP[0], 3), tip_error_m=cols("tip_error_m"),
               rcm_error_m=cols("rcm_error_m"), phase=phase, needle_force_N=cols("needle_force_N") if force else None,
               needle_wrench=cols("needle_fx_N", 3) if force else None)


def read_summary(folder: Path) -> dict[str, Any]:
    path = folder / "summary.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise TaskError(f"DIR: {path} is missing (the folder's summary names its task)") from None
    except (OSError, ValueError) as exc:
        raise TaskError(f"{path}: unreadable ({exc})") from None


def folder_task(folder: Path, task_file: Path | None) -> Any:
    """The LoadedTask of a folder: `task_file` if given, else the bundled task named by summary.json."""
    from ..spec.resources import find_bundled_task
    from ..spec.task_file import load_task

    if task_file is not None:
        return load_task(task_file)
    name = read_summary(folder).get("task")
    path = find_bundled_task(str(name)) if name else None
    if path is None:
        raise TaskError(f"--task: {folder / 'summary.json'} names task {name!r}, not a bundled task; "
                        "give its task file with --task")
    return load_task(path)
