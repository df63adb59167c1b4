"""Every phase of `suture run` sees the listen node's exit (issue 20 item 1): the client process is frozen (SIGSTOP)
longer than the node's data timeout in one phase, so the node leaves and enters again, then resumed (SIGCONT).

A `suture run` subprocess against an in-process emulator on 127.0.0.1 at speed 1, data timeout 0.1 s. Asserted:
exit 3, the cause in summary.json, and the latency from the event (the node leaving, or the resume if later)
to the client's stop, both in the emulator's event log. Whole runs on a shared machine: `realtime`.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from suturecli.emulator.recording import _last_line
from suturecli.emulator.server import Emulator
from suturecli.planning.segment import SUTURE
from suturecli.spec.resources import default_task_path

pytestmark = pytest.mark.realtime

FREEZE_S = 0.4  # four data timeouts
BOUND_S = 0.2
CLIENT_STOPS = ("stop", "script refused")  # a stop script taken, or refused by a node that is out


def _cmd(emu: Emulator, out: Path, *extra: str) -> list[str]:
    exe = str(Path(sys.executable).with_name("suture"))
    return [exe, "run", str(default_task_path()), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
            "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--out", str(out), *extra]


class Client:
    """A `suture run` process whose output is collected as it comes."""

    def __init__(self, cmd: list[str], stdin: bool = False) -> None:
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.text = ""
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for chunk in iter(lambda: self.proc.stdout.read(1), ""):
            self.text += chunk

    def wait_for(self, cond, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not cond():
            assert self.proc.poll() is None, f"suture run ended early:\n{self.text}"
            assert time.monotonic() < deadline, f"phase not reached:\n{self.text}"
            time.sleep(0.005)

    def freeze(self, emu: Emulator) -> tuple[float, float]:
        """SIGSTOP for FREEZE_S, then SIGCONT; (emulator time of the freeze, of the resume)."""
        t_freeze = emu.now()
        os.kill(self.proc.pid, signal.SIGSTOP)
        time.sleep(FREEZE_S)
        os.kill(self.proc.pid, signal.SIGCONT)
        return t_freeze, emu.now()

    def finish(self, timeout_s: float = 60.0) -> int:
        try:
            return self.proc.wait(timeout_s)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()


def _latency(emu: Emulator, t_freeze: float, t_resume: float) -> float:
    """Seconds from the node's exit (or the resume, if later) to the client's first stop after the resume."""
    left = [t for t, e in emu.events if e.startswith("listen node left") and t >= t_freeze]
    assert left, emu.events
    stops = [t for t, e in emu.events if e.startswith(CLIENT_STOPS) and t >= t_resume]
    assert stops, emu.events
    return (stops[0] - max(left[0], t_resume)) / emu.speed


def _phase_row(out: Path, test) -> bool:
    last = _last_line(out / "run.csv")
    cells = last.split(",") if last else []
    return len(cells) > 2 and test(cells)


def _stopped(client: Client, out: Path, emu: Emulator, t_freeze: float, t_resume: float, recover: bool = False) -> dict:
    code = client.finish()
    assert code == 3, client.text
    summary = json.loads((out / "summary.json").read_text())
    summary = summary["recover"] if recover else summary
    assert summary["stop_cause"] == "project_stopped", summary["stop_detail"]
    assert "listen node" in summary["stop_detail"]
    assert _latency(emu, t_freeze, t_resume) <= BOUND_S
    return summary


@pytest.fixture()
def emu(robot, tmp_path):
    with Emulator(robot, speed=1.0, listen_data_timeout_s=0.1, record=tmp_path / "record.csv") as e:
        yield e


def test_a_freeze_at_the_prompt_stops_the_run_before_anything_moves(emu, tmp_path):
    """Frozen while it asks for confirmation: the keeper thread sees the re-entered node, the prompt is
    interrupted, nothing moves, exit 3."""
    out = tmp_path / "out"
    client = Client(_cmd(emu, out), stdin=True)
    client.wait_for(lambda: "Move the robot now?" in client.text)
    q0 = emu.joints_rad()
    t_freeze, t_resume = client.freeze(emu)
    summary = _stopped(client, out, emu, t_freeze, t_resume)
    assert summary["completed"] is False and summary["commissioned"] is False
    assert np.array_equal(emu.joints_rad(), q0)
    assert "not commissioned" in client.text


def test_a_freeze_in_the_approach_stops_the_run(emu, tmp_path):
    """Frozen 1.5 s into the PTP approach from the emulator's home pose (the supervised wait for its tag)."""
    out = tmp_path / "out"
    client = Client(_cmd(emu, out, "--yes"))
    client.wait_for(lambda: _phase_row(out, lambda c: c[1] == "approach" and float(c[0]) >= 1.5))
    t_freeze, t_resume = client.freeze(emu)
    _stopped(client, out, emu, t_freeze, t_resume)


def test_a_freeze_mid_throw_stops_the_run_and_one_in_the_recovery_stops_it_too(emu, default_plan, tmp_path):
    """Frozen 1 s into the first throw (the PVT stream): stopped with the needle in the tissue; then `--recover`
    frozen 1 s into its way back out: stopped again, each time within 0.2 s of the node's exit."""
    out = tmp_path / "out"
    emu.set_joints_rad(default_plan.q[0])
    t_throw = float(default_plan.t[np.flatnonzero(default_plan.phase == SUTURE)[0]] - default_plan.t[0]) + 1.0
    client = Client(_cmd(emu, out, "--yes"))
    client.wait_for(lambda: _phase_row(out, lambda c: c[1] != "approach" and float(c[2]) >= t_throw))
    t_freeze, t_resume = client.freeze(emu)
    _stopped(client, out, emu, t_freeze, t_resume)

    recover = Client(_cmd(emu, out, "--yes", "--recover"))
    recover.wait_for(lambda: _phase_row(out, lambda c: c[1] == "recover" and float(c[2]) >= 1.0))
    t_freeze, t_resume = recover.freeze(emu)
    _stopped(recover, out, emu, t_freeze, t_resume, recover=True)
