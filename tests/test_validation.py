"""Validation messages: every problem at once, near misses for unknown keys, the unit a number was read in."""

from __future__ import annotations

import pytest
import yaml
from pydantic import ValidationError
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.spec.resources import default_task_path
from suturecli.spec.task import Task
from suturecli.spec.validation import validation_problems

runner = CliRunner()


def _problems(**changes) -> list[str]:
    data = yaml.safe_load(default_task_path().read_text())
    for path, value in changes.items():
        node = data
        *keys, last = path.split("__")
        for k in keys:
            node = node.setdefault(k, {})
        node[last] = value
    with pytest.raises(ValidationError) as err:
        Task.model_validate(data)
    return validation_problems(err.value, Task)


def test_every_problem_is_reported_one_per_line():
    """Three independent mistakes give three lines, in file order, and no "(and N more)"."""
    lines = _problems(needle__radius=-1.0, gains__k3=1.0, motion__waypoints=2)
    assert len(lines) == 3
    assert lines[0].startswith("needle.radius: Input should be greater than 0 (got -1 m)")
    assert lines[1] == "gains.k3: unknown key (allowed here: k1, k2)"
    assert lines[2].startswith("motion.waypoints: Input should be greater than or equal to 10")


def test_a_length_above_its_bound_asks_millimetres():
    """motion.clearance_m: 15 is read in metres, above 0.2 m; the line offers 15 mm = 0.015 m."""
    assert _problems(motion__clearance_m=15) == [
        "motion.clearance_m: 15 read in metres must be at most 0.2 m; millimetres? 15 mm = 0.015 m"]


def test_a_list_or_number_field_reports_the_member_that_was_written():
    """A bad element of a per-joint list is named at its index; a bad scalar is named without list noise."""
    lines = _problems(sim__kp=[900, 900, "fast", 900, 900, 900, 900, 900], sim__kd="x")
    assert lines == ["sim.kp[2]: expected a number, got str 'fast'", "sim.kd: expected a number, got str 'x'"]


def test_an_option_error_names_the_option(tmp_path):
    """--rate 5 is reported as --rate, not as the task key sim.rate_hz; --control foo names --control."""
    result = runner.invoke(app, ["sim", str(default_task_path()), "--rate", "5", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert result.stderr.strip() == "error: --rate: Input should be greater than or equal to 100 (got 5 Hz)"
    result = runner.invoke(app, ["sim", "--control", "foo", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert result.stderr.strip() == "error: --control: Input should be 'task' or 'joint'"


def test_help_shows_choices_and_defaults_and_no_bool_placeholders():
    """Flags carry no <bool>; --control lists its choices; --rate, --kp, --kd say their defaults."""
    result = runner.invoke(app, ["sim", "--help"], env={"COLUMNS": "200"})
    out = result.stdout
    assert result.exit_code == 0 and "<bool>" not in out
    assert "task|joint" in out
    for default in ("sim.rate_hz, 1000", "sim.kp, 2.25e4", "sim.kd, 300"):
        assert default in out
    for command in ("plan", "run", "batch", "check", "emulate", "tasks", "init"):
        assert "<bool>" not in runner.invoke(app, [command, "--help"], env={"COLUMNS": "200"}).stdout, command
