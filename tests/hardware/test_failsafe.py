"""Fail-safe execution (issue 11): a dead or slow control PC, a joint that stops following.

All at emulator speed 1 with its default (servo) arm and the robot file's data timeout and drive watchdog:
these are timing claims. Motion is judged from the emulator's own --record.
"""

from __future__ import annotations

import numpy as np
import pytest

from suturecli.emulator.recording import kill_trial, read_record
from suturecli.emulator.server import Emulator
from suturecli.files.writers import RowWriter
from suturecli.hardware.executor import LOG_HEADER, Endpoints, execute
from suturecli.hardware.program import build_program
from suturecli.model.kinematics import Kinematics, pose_rcm_error
from suturecli.planning.body import BodyMonitor
from suturecli.planning.segment import SUTURE
from suturecli.spec.resources import default_task_path

pytestmark = pytest.mark.realtime  # whole runs against the emulator, judged on wall-clock time


def _throw_s(plan) -> float:
    return float(plan.t[np.flatnonzero(plan.phase == SUTURE)[0]])


@pytest.mark.parametrize("into_throw_s", [1.0, 4.0, 7.0])
def test_a_killed_control_pc_leaves_arm_and_wrist_stopped_together(default_plan, tmp_path, into_throw_s):
    """kill -9 of `suture run` mid-throw: the arm stops <= 0.4 s after the wrist, the jaw tip moves <= 1.5 mm."""
    with Emulator(default_plan.robot, record=tmp_path / "record.csv") as emu:
        emu.set_joints_rad(default_plan.q[0])
        trial = kill_trial(default_task_path(), emu, tmp_path / "out", _throw_s(default_plan) + into_throw_s)
        events = [e for _, e in emu.events]
    r = trial.report
    assert r.arm_after_wrist_s <= 0.4, r
    assert r.jaw_travel_after_wrist_m <= 1.5e-3, r
    assert any(e.startswith("listen node left: data timeout") for e in events)  # the dead man fired
    assert any(e.startswith("servo watchdog") for e in events)
    assert trial.log_rows > 100  # run.csv kept every sample up to the kill


def test_a_stuck_joint_stops_the_run_before_the_shaft_is_1_mm_off(default_plan, tmp_path):
    """stick:2 mid-throw: the supervisor stops (exit 3 cause) and the record's RCM error stays under 1 mm."""
    plan = default_plan
    at = _throw_s(plan) + 3.0
    with Emulator(plan.robot, record=tmp_path / "record.csv", faults=[f"stick:2@{at}"]) as emu:
        emu.set_joints_rad(plan.q[0])
        ep = Endpoints("127.0.0.1", emu.tm_port, emu.modbus_port, f"127.0.0.1:{emu.servo_port}")
        with RowWriter(tmp_path / "run.csv", LOG_HEADER) as log:
            out = execute(plan, build_program(plan), ep, log, lambda text: True)
    assert not out.completed and out.breach.cause == "joint_stuck", out.breach  # named first (issue 21)
    t, q = read_record(tmp_path / "record.csv")
    kin, monitor = Kinematics(plan.robot), BodyMonitor(plan.loaded.task)
    worst = max(pose_rcm_error(p, plan.trocar) for p in map(kin.pose, q[t >= at - 0.5]) if monitor.in_body(p))
    assert worst < 1e-3, f"RCM error reached {worst * 1e3:.2f} mm"


class _StallingLog(RowWriter):
    """A log whose 2000th row takes 0.25 s: the control PC stalls mid-run."""

    def write(self, row):
        super().write(row)
        self.n = getattr(self, "n", 0) + 1
        if self.n == 2000:
            import time

            time.sleep(0.25)


def test_a_slow_control_pc_stops_the_run_before_the_queue_runs_dry(default_plan, tmp_path):
    """A 0.25 s stall of the control PC (data timeout off): the run stops on the held wrist, the arm never runs dry."""
    plan = default_plan
    with Emulator(plan.robot, record=tmp_path / "record.csv", listen_data_timeout_s=0.0) as emu:
        emu.set_joints_rad(plan.q[0])
        ep = Endpoints("127.0.0.1", emu.tm_port, emu.modbus_port, f"127.0.0.1:{emu.servo_port}")
        with _StallingLog(tmp_path / "run.csv", LOG_HEADER) as log:
            out = execute(plan, build_program(plan), ep, log, lambda text: True)
        events = [e for _, e in emu.events]
    # The stall outlasts the drives' 0.1 s watchdog and eats most of the 0.4 s look-ahead: the first sample
    # after it finds the wrist held or the queue nearly dry (which, depends on where in its cycle the loop
    # stalled); either is a deliberate stop naming the stalled PC, never the tip error that follows.
    assert out.breach is not None and out.breach.cause in ("servo_fault", "stream"), out.breach
    assert ("servo watchdog holds" in out.breach.detail and "stalled" in out.breach.detail) or \
        "fell behind" in out.breach.detail
    assert not any(e.startswith("queue dry") for e in events)  # stopped while motion was still queued
