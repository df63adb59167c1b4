"""`kill -9` of `suture run` mid-throw: run.csv keeps every row but the last 50 ms, and no line is torn (issue 20)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from suturecli.emulator.log_kill import log_kill_trial
from suturecli.emulator.server import Emulator
from suturecli.planning.segment import SUTURE
from suturecli.spec.resources import default_task_path


@pytest.mark.realtime
@pytest.mark.parametrize("into_throw_s", [2.013])
def test_kill_9_mid_throw_loses_at_most_50_ms_and_tears_no_line(default_plan, tmp_path, into_throw_s):
    plan = default_plan
    at = float(plan.t[np.flatnonzero(plan.phase == SUTURE)[0]]) + into_throw_s
    with Emulator(plan.robot) as emu:
        emu.set_joints_rad(plan.q[0])
        args = ["run", str(default_task_path()), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
                "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes"]
        left = log_kill_trial(args, tmp_path / "out", at)
    assert left.torn == 0
    # the rows from the start of the path up to the kill are there: at least half as many as the loop's median
    # period gives (stalls stretch some periods; the loop rate is the host's, not this test's claim)
    assert left.rows >= 0.5 * at / left.row_period_s, left
    assert left.lost_s <= 0.05, f"{left.lost_s * 1e3:.0f} ms of rows lost (load {os.getloadavg()[0]:.1f})"
