"""One candidate port on a worker: plan the task as `suture plan` does and measure its margins."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from ..model.kinematics import Kinematics
from ..spec.task import LoadedTask

# The worker's kinematics of the last robot it planned for: a port map plans one robot hundreds of times, and
# a Kinematics carries its reach figures (`planning.reach`, ~0.4 s to compute). Keyed by the robot's file
# contents, since each job brings its own copy of the files.
_KINEMATICS: dict[str, Kinematics] = {}


def _robot_key(loaded: LoadedTask) -> tuple[str, Path]:
    from ..model.robot import load_robot_config
    from ..spec.resources import resolve_robot_file

    path = resolve_robot_file(loaded.task.robot, loaded.source.parent if loaded.source else None).resolve()
    config = load_robot_config(path)
    digest = hashlib.sha256(path.read_bytes() + b"\0" + (path.parent / config.urdf).read_bytes())
    return digest.hexdigest(), path


def kinematics_for(loaded: LoadedTask) -> Kinematics:
    """The task's robot kinematics, reused while the robot's files are the same."""
    from ..model.robot import load_robot

    key, path = _robot_key(loaded)
    kin = _KINEMATICS.get(key)
    if kin is None:
        _KINEMATICS.clear()
        kin = _KINEMATICS[key] = Kinematics(load_robot(str(path)))
    return kin


def execute_port(task_path: Path) -> dict[str, Any]:
    """Plan the task file and return its plan summary (`ok` exactly as `suture plan` judges it) with the
    port margins (`analysis.margins`) under `port`; writes nothing. InfeasibleError as `plan_task` raises it,
    without an untried remedy."""
    from ..analysis.margins import port_margins
    from ..planning.remedies import plan_checked
    from ..spec.task_file import load_task
    from .plan_job import plan_summary

    loaded = load_task(task_path)
    kin = kinematics_for(loaded)
    plan = plan_checked(loaded, kin, search=False)  # a candidate prints no untried remedy (the map is the search)
    summary = plan_summary(plan, kin).summary
    summary.pop("throws", None)
    summary["port"] = port_margins(plan, kin, summary)
    return summary
