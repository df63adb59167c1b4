"""`suture run --air-offset`: the whole sequence rehearsed above the patient, under the same supervisor (issue 22).

The motion checked is the emulator's own --record (what the arm executed), against the real task's body by
the independent checker of tests/body_rule.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from body_rule import check_task_motion
from emulator_helpers import FAST, EmulatorProcess, fast_emulator
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.planning.segment import SUTURE
from suturecli.spec.task_file import load_task

runner = CliRunner()
# The default task takes the instrument 124 mm below the wall, so its rehearsal needs 0.15 m; 15 cm higher the
# default set-up is out of the arm's reach, so these tests rehearse the default task lowered by 0.15 m (its
# rehearsal then runs where the default task runs).
OFFSET = "0.15"
LOWER_M = 0.15


@pytest.fixture(scope="module")
def low_task_path(fast_task_path, tmp_path_factory) -> Path:
    """The (fast) default task with the trocar, the tissue and the table 0.15 m lower."""
    data = yaml.safe_load(fast_task_path.read_text())

    def low(p):
        return [p[0], p[1], p[2] - LOWER_M]

    data["trocar"] = low(data["trocar"])
    data["tissue"]["point"] = low(data["tissue"]["point"])
    data["stitches"] = [{"entry": low(s["entry"]), "exit": low(s["exit"])} for s in data["stitches"]]
    data["environment"] = {"table_z_m": -0.2}
    path = tmp_path_factory.mktemp("low") / "single-stitch.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _cli(emu, out: Path, task: Path, *extra: str) -> subprocess.CompletedProcess:
    exe = str(Path(sys.executable).with_name("suture"))
    args = ["run", str(task), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port), "--modbus-port",
            str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--out", str(out), "--yes", *extra]
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=600, check=False)


def _outside_real_body(robot, task_path: Path, rec: Path) -> None:
    real = load_task(task_path).task
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    report = check_task_motion(robot, real, data[:, 1:9], stride=2)
    assert len(report.in_body) > 100 and not report.in_body.any()


@pytest.mark.realtime
def test_air_run_completes_above_the_patient_at_half_speed(robot, low_task_path, fast_plan, tmp_path):
    """Exit 0; every executed sample outside the real body; the summary says it was an air run; half speed."""
    rec = tmp_path / "rec.csv"
    with EmulatorProcess("--speed", str(FAST), "--record", str(rec), folder=tmp_path) as emu:
        result = _cli(emu, tmp_path / "out", low_task_path, "--air-offset", OFFSET)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["air_run"] == {"offset_m": 0.15, "speed_scale": 0.5}
    assert summary["completed"] and summary["ok"]
    _outside_real_body(robot, low_task_path, rec)
    log = np.genfromtxt(tmp_path / "out" / "run.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    throw = log["phase"] == "suture"
    planned = fast_plan.t[fast_plan.phase == SUTURE]
    # the throws take twice the task's time (durations / 0.5; the lowered task times its throw as the default),
    # played FAST x by the emulator: t_s is wall-clock time
    assert np.ptp(log["t_s"][throw]) == pytest.approx(2.0 * np.ptp(planned) / FAST, rel=0.05)


@pytest.mark.realtime
def test_air_run_stops_on_a_dropped_link_as_a_real_run(robot, low_task_path, tmp_path):
    """A link drop mid-throw in the air run: the supervisor stops it (exit 3), the summary keeps the air run and
    the cause, and the arm stayed out of the real body."""
    from suturecli.planning.air_run import plan_air_run

    air = plan_air_run(load_task(low_task_path), float(OFFSET), 0.5)
    mid_throw = float(air.t[np.flatnonzero(air.phase == SUTURE)[0]]) + 4.0
    rec = tmp_path / "rec.csv"
    with fast_emulator(robot, record=rec, faults=[f"drop@{mid_throw}"]) as emu:
        emu.set_joints_rad(air.q[0])  # docked: the first motion is the plan's, so the fault is timed on it
        result = _cli(emu, tmp_path / "out", low_task_path, "--air-offset", OFFSET)
    assert result.returncode == 3, result.stdout + result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["air_run"]["offset_m"] == 0.15 and summary["stop_cause"] and not summary["completed"]
    _outside_real_body(robot, low_task_path, rec)


def test_air_offset_too_small_is_refused_before_connecting(low_task_path, tmp_path, closed_port):
    result = runner.invoke(app, ["run", str(low_task_path), "--robot", "127.0.0.1", "--tm-port", str(closed_port),
                                 "--out", str(tmp_path), "--air-offset", "0.1"])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--air-offset" in lines[0] and "use at least --air-offset 0.15" in lines[0]
    assert not (tmp_path / "run.csv").exists()


@pytest.mark.parametrize("args, named", [(["--speed-scale", "0.5"], "--speed-scale"),
                                         (["--air-offset", "0.2", "--speed-scale", "0"], "--speed-scale"),
                                         (["--air-offset", "-1"], "--air-offset")])
def test_air_options_are_checked(tmp_path, closed_port, args, named):
    result = runner.invoke(app, ["run", "single-stitch", "--robot", "127.0.0.1", "--tm-port", str(closed_port),
                                 "--out", str(tmp_path), *args])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {named}")
