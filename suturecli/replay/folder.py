"""Read a plan, sim or run folder for a replay: which log it holds (plan.csv, sim.csv or run.csv), its rows,
and the task it was made from (summary.json's `task`: a bundled task of that name, or the task file given)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TaskError
from .scene_data import Log

LOGS = ("run.csv", "sim.csv", "plan.csv")  # one folder holds one; a run folder may also be a recovery's
JOINTS = [f"q{i}" for i in range(1, 9)]
TIP = ["tip_x_m", "tip_y_m", "tip_z_m"]


def find_log(folder: Path) -> Path:
    """The folder's log, or TaskError naming the folder."""
    if not folder.is_dir():
        raise TaskError(f"DIR: {folder} is not a folder")
    for name in LOGS:
        if (folder / name).is_file():
            return folder / name
    raise TaskError(f"DIR: {folder} holds none of {', '.join(LOGS)} (a plan, sim or run folder)")


def read_log(path: Path) -> Log:
    """The rows of plan.csv / sim.csv / run.csv (floats exactly as written; numpy's C parser: 40 000 rows in
    a fraction of a second)."""
    kind = path.stem
    with path.open(newline="", encoding="utf-8") as fh:
        header = next(csv.reader(fh), [])
    col = {name: i for i, name in enumerate(header)}
    missing = [c for c in ["t_s", *JOINTS, *TIP, "tip_error_m", "rcm_error_m", "phase"] if c not in col]
    if missing:
        raise TaskError(f"{path}: missing column {missing[0]}")
    names = ["t_s", *JOINTS, *TIP, "tip_error_m", "rcm_error_m"]
    if "needle_force_N" in col:
        names += ["needle_force_N", "needle_fx_N", "needle_fy_N", "needle_fz_N"]
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[col[n] for n in names], dtype=float, ndmin=2)
        phase = np.loadtxt(path, delimiter=",", skiprows=1, usecols=col["phase"], dtype=str, ndmin=1)
    except ValueError as exc:
        raise TaskError(f"{path}: unreadable row ({exc})") from None
    if len(data) == 0:
        raise TaskError(f"{path}: no rows")
    c = {n: data[:, i] for i, n in enumerate(names)}
    force = c.get("needle_force_N")
    wrench = np.stack([c[n] for n in ("needle_fx_N", "needle_fy_N", "needle_fz_N")], axis=1) if force is not None \
        else None
    return Log(kind=kind, t_s=c["t_s"], q=np.stack([c[n] for n in JOINTS], axis=1),
               tip=np.stack([c[n] for n in TIP], axis=1), tip_error_m=c["tip_error_m"], rcm_error_m=c["rcm_error_m"],
               phase=[str(p) for p in phase], needle_force_N=force, needle_wrench=wrench)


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
