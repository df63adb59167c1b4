"""`suture run` docks, inserts, retracts and recovers without breaching the body wall (issue 10).

Every check of the arm's motion uses the emulator's own --record (what it executed), recomputed with the
URDF by the independent checker in tests/body_rule.py, not the run's log.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from body_rule import assert_body_rule, check_task_motion
from emulator_helpers import FAST, EmulatorProcess
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.emulator.server import Emulator
from suturecli.planning.segment import SUTURE
from suturecli.spec.resources import default_task_path

pytestmark = pytest.mark.realtime  # whole runs against the emulator, judged on wall-clock time

runner = CliRunner()
# Found by sampling arm poses: the instrument is below the wall level beside the body (outside it), and every
# candidate route to the dock pose (direct, withdrawn along the instrument, via the port's line) sweeps through it.
BESIDE_THE_BODY = [1.826, 2.867, 2.302, 1.94, -0.427, 1.673, 0.0, 0.0]


def _args(emu: Emulator, out, *extra: str, task=None) -> list[str]:
    """The run's arguments; out None: the default output folder."""
    return ["run", str(task or default_task_path()), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
            "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}",
            *(["--out", str(out)] if out is not None else []), "--yes", *extra]


def _cli(emu: Emulator, out, task, *extra: str, cwd=None) -> subprocess.CompletedProcess:
    """`suture run` in its own process (a whole run: no contention with the emulator's thread here)."""
    exe = str(Path(sys.executable).with_name("suture"))
    return subprocess.run([exe, *_args(emu, out, *extra, task=task)], capture_output=True, text=True, timeout=300,
                          check=False, cwd=cwd)


def _one_line(result) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    return lines[0]


def _record(path, plan):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return check_task_motion(plan.robot, plan.loaded.task, data[:, 1:9], stride=4)


def test_run_from_the_emulators_home_pose_never_breaches_the_wall(robot, fast_plan, fast_task_path, tmp_path):
    """From the home pose (arm upright) the run docks, sutures and retracts: exit 0, the record keeps the rule."""
    default_plan = fast_plan
    rec = tmp_path / "rec.csv"
    with EmulatorProcess("--speed", str(FAST), "--record", str(rec), folder=tmp_path) as emu:
        result = _cli(emu, tmp_path / "out", fast_task_path)
    assert result.returncode == 0, result.stdout + result.stderr
    report = _record(rec, default_plan)
    assert_body_rule(report, default_plan.loaded.task.docking.cannula_m)
    assert np.allclose(np.loadtxt(rec, delimiter=",", skiprows=1)[-1, 1:7], default_plan.q[-1, :6], atol=1e-6)


def test_a_stop_mid_throw_then_recover_backs_out_along_the_plan(robot, default_plan, default_task_path, tmp_path):
    """A link drop mid-throw stops the run (exit 3, instrument left in); --recover backs it out (exit 0), logging
    into the stopped run's default folder ./suture-out/<task>/run/.

    At the robot's own speed (1x): the drives hold the wrist at once when the link drops, while the arm runs on
    until the stop reaches it on a new connection. On a FAST emulator the arm covers FAST times the distance in
    that time, and the needle ended 1.1 mm off the plan, past the 1 mm a recovery starts from (issue 21)."""
    rec = tmp_path / "rec.csv"
    mid_throw = float(default_plan.t[np.flatnonzero(default_plan.phase == SUTURE)[0]]) + 4.0
    with Emulator(robot, record=rec, faults=[f"drop@{mid_throw}"]) as emu:
        emu.set_joints_rad(default_plan.q[0])  # docked: the first motion is the plan's, so the fault is timed on it
        stopped = _cli(emu, None, default_task_path, cwd=tmp_path)
        folder = tmp_path / "suture-out" / "single-stitch" / "run"
        first = json.loads((folder / "summary.json").read_text())
        # stopped by the dropped link mid-throw, not by anything before it (then the next run would go on)
        assert stopped.returncode == 3 and first["stop_cause"] == "link", stopped.stderr
        again = runner.invoke(app, _args(emu, tmp_path / "again"))  # a plain run refuses to move
        assert again.exit_code == 3 and "--recover" in _one_line(again)
        recovered = _cli(emu, None, default_task_path, "--recover", cwd=tmp_path)
    assert recovered.returncode == 0, recovered.stdout + recovered.stderr
    report = _record(rec, default_plan)
    stop_row = int(np.argmax(report.in_body))  # the record enters the body once, and leaves it at the end
    assert report.in_body[stop_row:].any() and not report.in_body[-1]
    assert_body_rule(report, default_plan.loaded.task.docking.cannula_m)
    log = np.genfromtxt(folder / "run.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert "suture" in set(log["phase"]) and log["phase"][-1] == "recover"  # one log, recovery appended
    assert np.all(np.diff(log["t_s"].astype(float)) >= 0.0)  # t_s continues through the recovery
    record = json.loads((folder / "summary.json").read_text())
    # the stopped run stays what it was; the recovery is added under `recover`
    assert record["ok"] is False and record["completed"] is False and record["stop_cause"] == "link"
    assert record["stop_time_s"] is not None and record["recover"]["completed"] is True
    assert record["recover"]["recover_start_t_s"] > float(log["t_s"][log["phase"] == "suture"][-1])
    assert (folder / "run_joints.png").is_file() and (folder / "run_errors.png").is_file()
    assert not (tmp_path / "suture-out" / "single-stitch" / "run-2").exists()  # nothing outside the run's folder


def test_no_safe_approach_is_refused_before_any_motion(robot, tmp_path):
    """An arm whose every route to the dock pose crosses the body: one line saying what to do, nothing moves."""
    with Emulator(robot) as emu:
        emu.set_joints_rad(BESIDE_THE_BODY)
        result = runner.invoke(app, _args(emu, tmp_path / "out"))
        assert emu.motion.started == []
    assert result.exit_code == 1  # infeasible, not malformed
    assert "no safe approach" in _one_line(result) and "free-drive" in result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["ok"] is False and summary["infeasible_category"] == "docking"
    assert (tmp_path / "out" / "infeasible.png").is_file()


def test_start_in_the_body_off_the_trocar_is_refused(robot, default_plan, tmp_path):
    """An instrument already in the body away from the trocar: exit 3, nothing moves, the line says so."""
    q = default_plan.q[int(np.flatnonzero(default_plan.phase == SUTURE)[0])].copy()
    q[0] += 0.1  # swing the whole arm: the shaft leaves the trocar by several centimetres
    with Emulator(robot) as emu:
        emu.set_joints_rad(q)
        result = runner.invoke(app, _args(emu, tmp_path / "out"))
        assert emu.motion.started == []
    assert result.exit_code == 3
    assert "away from the trocar" in _one_line(result) and "nothing was moved" in result.stderr


@pytest.mark.parametrize("recover", [False, True], ids=["plain-run", "recover"])
def test_off_the_plan_inside_the_body_needs_manual_retraction(robot, default_plan, tmp_path, recover):
    """Through the trocar but 3 mm off the plan: a run points at --recover, --recover asks for manual retraction."""
    q = default_plan.q[int(np.flatnonzero(default_plan.phase == SUTURE)[0]) + 3000].copy()
    q[7] += 0.08  # the wrist yaw off by 4.6 deg: the tip a few mm away, the shaft still through the trocar
    with Emulator(robot) as emu:
        emu.set_joints_rad(q)
        result = runner.invoke(app, _args(emu, tmp_path / "out", *(["--recover"] if recover else [])))
        assert emu.motion.started == []
    assert result.exit_code == 3
    assert ("manual retraction needed" if recover else "--recover") in _one_line(result)


def test_recover_with_the_instrument_outside_does_nothing(robot, default_plan, tmp_path):
    """--recover at the dock pose: nothing to back out, exit 0, nothing moves, no file is created or changed
    (an earlier completed run's folder stays byte for byte as it was)."""
    done = tmp_path / "done"
    done.mkdir()
    (done / "summary.json").write_text('{"completed": true, "ok": true}')
    (done / "run.csv").write_text("t_s\n0\n")
    before = {p.name: p.read_bytes() for p in done.iterdir()}
    with Emulator(robot) as emu:
        emu.set_joints_rad(default_plan.q[0])
        result = runner.invoke(app, _args(emu, tmp_path / "out", "--recover"))
        again = runner.invoke(app, _args(emu, done, "--recover"))
        assert emu.motion.started == []
    assert result.exit_code == 0 and "nothing to recover" in result.stdout
    assert again.exit_code == 0 and "no file was changed" in again.stdout
    assert not (tmp_path / "out").exists()
    assert {p.name: p.read_bytes() for p in done.iterdir()} == before
