"""Shared fixtures; the terminal width is pinned so rich output is stable in CLI tests."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("COLUMNS", "120")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def robot():
    from suturecli.model.robot import load_robot

    return load_robot("tm5-700-lnd")


@pytest.fixture()
def kin(robot):
    from suturecli.model.kinematics import Kinematics

    return Kinematics(robot)


@pytest.fixture(scope="session")
def default_task_path() -> Path:
    from suturecli.spec.resources import default_task_path

    return default_task_path()


@pytest.fixture(scope="session")
def default_plan(default_task_path):
    from suturecli.planning.planner import plan_task
    from suturecli.spec.task_file import load_task

    return plan_task(load_task(default_task_path))
