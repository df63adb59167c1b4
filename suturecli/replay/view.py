"""Write a folder's view.html or replay.mcap: read its log and task, plan the task for the planned tip path (or
take the plan just made), and render the page or the ROS 2 messages."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from .folder import find_log, folder_task, read_log
from .scene_data import Log

VIEW_FILE = "view.html"
MCAP_FILE = "replay.mcap"


def replay_inputs(folder: Path, task_file: Path | None = None, loaded: Any = None,
                  plan: Any = None) -> tuple[Log, Any, Any, np.ndarray]:
    """(log, task, robot, planned tip path) of a plan, sim or run folder.

    loaded/plan: the task and its plan when the caller has them (the plan, sim and run commands), else the task
    comes from `task_file` or summary.json's bundled task name and, for a sim or run, is planned again
    (planning is deterministic: the same planned path).
    """
    from ..model.robot import load_robot

    log = read_log(find_log(Path(folder)))
    if loaded is None:
        loaded = plan.loaded if plan is not None else folder_task(Path(folder), task_file)
    if plan is None and log.kind == "plan":
        planned_tip = log.tip
    else:
        if plan is None:
            from ..planning.planner import plan_task

            plan = plan_task(loaded)
        planned_tip = plan.tip_d
    robot = plan.robot if plan is not None else load_robot(loaded.task.robot,
                                                           loaded.source.parent if loaded.source else None)
    return log, loaded, robot, planned_tip


def write_view(folder: Path, task_file: Path | None = None, loaded: Any = None, plan: Any = None) -> Path:
    """DIR/view.html for a plan, sim or run folder; returns its path (see replay_inputs)."""
    from .page import write_page
    from .scene_data import replay_data

    folder = Path(folder)
    log, loaded, robot, planned_tip = replay_inputs(folder, task_file, loaded, plan)
    title = f"{loaded.name}: {log.kind} replay ({folder.name})"
    path, _ = write_page(replay_data(log, loaded, robot, planned_tip, title), folder / VIEW_FILE)
    return path


def export_mcap(folder: Path, out: Path | None = None, task_file: Path | None = None) -> tuple[Path, Counter]:
    """DIR/replay.mcap (or `out`) for a plan, sim or run folder; returns its path and messages per topic."""
    from .mcap_export import write_mcap, writer_class
    from .scene_data import PATH_POINTS, decimate, scene_objects

    writer_class()  # the optional packages first: a clear line before any work
    folder = Path(folder)
    log, loaded, robot, planned_tip = replay_inputs(folder, task_file)
    achieved = log.tip[decimate(log.tip, PATH_POINTS)] if log.kind != "plan" else np.zeros((0, 3))
    path = Path(out) if out is not None else folder / MCAP_FILE
    if not path.parent.is_dir():
        from ..errors import TaskError

        raise TaskError(f"--out: folder {path.parent} does not exist")
    counts = write_mcap(log, robot, scene_objects(loaded), planned_tip[decimate(planned_tip, PATH_POINTS)],
                        achieved, path)
    return path, counts
