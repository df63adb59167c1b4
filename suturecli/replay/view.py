"""Write a folder's view.html: read its log and task, plan the task for the planned tip path (or take the plan
just made), and render the page."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .folder import find_log, folder_task, read_log
from .page import write_page
from .scene_data import replay_data

VIEW_FILE = "view.html"


def write_view(folder: Path, task_file: Path | None = None, loaded: Any = None, plan: Any = None) -> Path:
    """DIR/view.html for a plan, sim or run folder; returns its path.

    loaded/plan: the task and its plan when the caller has them (the plan, sim and run commands), else the task
    comes from `task_file` or summary.json's bundled task name and is planned again (planning is
    deterministic: the same planned path).
    """
    from ..model.robot import load_robot

    folder = Path(folder)
    log = read_log(find_log(folder))
    if loaded is None:
        loaded = plan.loaded if plan is not None else folder_task(folder, task_file)
    if plan is None and log.kind == "plan":
        planned_tip = log.tip
    else:
        if plan is None:
            from ..planning.planner import plan_task

            plan = plan_task(loaded)
        planned_tip = plan.tip_d
    robot = plan.robot if plan is not None else load_robot(loaded.task.robot, loaded.source.parent if loaded.source else None)
    title = f"{loaded.name}: {log.kind} replay ({folder.name})"
    path, _ = write_page(replay_data(log, loaded, robot, planned_tip, title), folder / VIEW_FILE)
    return path
