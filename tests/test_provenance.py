"""Provenance in every summary.json (issue 21): version, file hashes, calibration, start time, command line."""

from __future__ import annotations

import datetime
import hashlib
import json

import yaml
from batch_tasks import small_task

from suturecli import __version__
from suturecli.spec.resources import resolve_robot_file
from suturecli.workflows.plan_job import execute_plan
from suturecli.workflows.provenance import PROVENANCE_KEYS, provenance_fields


def _robot_copy(tmp_path, calibrated: str | None):
    src = resolve_robot_file("tm5-700-lnd")
    data = yaml.safe_load(src.read_text())
    data["urdf"] = str((src.parent / data["urdf"]).resolve())
    data["tool"]["adapter_length_m"] = 0.121
    if calibrated is not None:
        data["calibrated_utc"] = calibrated
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_plan_records_what_produced_it(tmp_path):
    """plan's summary.json: the version, the task's and robot file's SHA-256 of their bytes, the calibration
    applied with its date, when it started and the command line."""
    robot = _robot_copy(tmp_path, "2026-11-02T09:30:00Z")
    task = tmp_path / "t.yaml"
    task.write_text(yaml.safe_dump(small_task(robot=str(robot))))
    before = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    execute_plan(task, tmp_path / "out", figures=False)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert set(PROVENANCE_KEYS) <= set(s)
    assert s["suturecli_version"] == __version__
    assert s["task_sha256"] == hashlib.sha256(task.read_bytes()).hexdigest()
    assert s["robot_sha256"] == hashlib.sha256(robot.read_bytes()).hexdigest()
    cal = s["calibration"]
    assert cal["file"] == str(robot.resolve()) and cal["date_utc"] == "2026-11-02T09:30:00Z"
    assert cal["adapter_length_m"] == 0.121 and cal["jaw_tip_offset_m"] is None
    started = datetime.datetime.strptime(s["started_utc"], "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=datetime.timezone.utc)
    assert before <= started <= datetime.datetime.now(datetime.timezone.utc)
    assert isinstance(s["command_line"], str)


def test_an_infeasible_plan_records_it_too(tmp_path):
    """The summary of an infeasible task carries the same keys."""
    from suturecli.errors import InfeasibleError

    task = tmp_path / "far.yaml"
    task.write_text(yaml.safe_dump(small_task(trocar=[0.67, 0.0, 1.6])))
    try:
        execute_plan(task, tmp_path / "out", figures=False)
    except InfeasibleError:
        pass
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["infeasible"] is True and s["task_sha256"] == hashlib.sha256(task.read_bytes()).hexdigest()


def test_the_command_line_names_the_program_not_its_path():
    fields = provenance_fields(None, None, "2026-01-01T00:00:00Z", ["/some/venv/bin/suture", "plan", "my task.yaml"])
    assert fields["command_line"] == "suture plan 'my task.yaml'" and fields["task_sha256"] is None
