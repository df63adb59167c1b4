"""`suture run` with the default files against each emulator quirk: it completes on every quirk its
not-commissioned defaults are safe on, and refuses in one line where only commissioning can make it safe;
with a commissioned robot file it runs within what commissioning found. Also `suture emulate --speed 4`
serving a default run to the end (the data timeout is wall-clock silence)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from emulator_helpers import EmulatorProcess

from suturecli.emulator.server import Emulator


def run(emu: Emulator | EmulatorProcess, out: Path, task: str = "single-stitch") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "suturecli", "run", task, "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
         "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes", "--out", str(out)],
        check=False, capture_output=True, text=True, timeout=600)


def commissioned_task(emu: Emulator, folder: Path, default_task_path: Path) -> Path:
    """The default task pointed at a robot file that `suture commission --write` made against emu."""
    import yaml

    robot_copy = folder / "robot-commissioned.yaml"
    p = subprocess.run(
        [sys.executable, "-m", "suturecli", "commission", "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
         "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes",
         "--out", str(folder / "commission"), "--write", str(robot_copy)],
        check=False, capture_output=True, text=True, timeout=240)
    assert robot_copy.exists(), p.stderr
    data = yaml.safe_load(default_task_path.read_text())
    data["robot"] = str(robot_copy)
    task = folder / "single-stitch.yaml"
    task.write_text(yaml.safe_dump(data))
    return task


SAFE_BY_DEFAULT = ["status-no-keepalive", "stop0-current-packet", "no-tag-push", "stale-tags",
                   "slow-stop-reply:0.2", "packet-join:4", "status-block-refused", "data-timeout:0.1"]
# Each quirk above is on in exactly one of these runs, with the others of its group: a controller may have
# several of them at once, and the client's defaults must be safe on the combination. Only quirks that cannot
# hide one another share a run: no-tag-push would hide stale-tags (a stale tag is a push), so those two are
# apart. Each quirk alone is tested on the emulator (test_quirks.py) and found by `suture commission`
# (test_commission.py).
QUIRK_GROUPS = [
    ("status-no-keepalive", "data-timeout:0.1", "no-tag-push", "packet-join:4", "status-block-refused"),
    ("stale-tags", "stop0-current-packet", "slow-stop-reply:0.2"),
]


def test_the_quirk_groups_cover_each_safe_quirk_once():
    assert sorted(q for group in QUIRK_GROUPS for q in group) == sorted(SAFE_BY_DEFAULT)


@pytest.mark.realtime
@pytest.mark.parametrize("quirks", QUIRK_GROUPS, ids="+".join)
def test_default_run_completes_on_the_quirks_its_defaults_are_safe_on(robot, tmp_path, quirks):
    """Not commissioned, the run says so, completes (exit 0) and records commissioned: false."""
    with EmulatorProcess(*(arg for q in quirks for arg in ("--quirk", q)), folder=tmp_path) as emu:
        p = run(emu, tmp_path / "out")
    assert p.returncode == 0, p.stderr
    assert "not commissioned" in p.stdout + p.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["completed"] is True and summary["commissioned"] is False
    for quirk in quirks:  # each was on: the emulator says so when it starts
        assert quirk in emu.log.read_text()


@pytest.mark.realtime
def test_run_refuses_in_one_line_on_a_controller_without_the_dead_man_stop(robot, tmp_path, default_task_path):
    """exit-keeps-motion: commissioning finds no dead-man stop; `suture run` with that robot file refuses before
    any motion, in one line."""
    with Emulator(robot, quirks=["exit-keeps-motion"]) as emu:
        task = commissioned_task(emu, tmp_path, default_task_path)
        motions = len(emu.motion.started)
        p = run(emu, tmp_path / "run", str(task))
        assert len(emu.motion.started) == motions  # nothing moved
    assert p.returncode != 0 and len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert "commission" in p.stderr


@pytest.mark.realtime
def test_commissioned_run_streams_packets_the_arm_joins(robot, tmp_path, default_task_path):
    """packet-join:8 (beyond run.min_points_per_packet's default 4): with the commissioned robot file the run
    sends packets of at least 8 points and completes without the arm coming to rest between packets."""
    with Emulator(robot, quirks=["packet-join:8"]) as emu:
        task = commissioned_task(emu, tmp_path, default_task_path)
        runs_before = len(emu.motion.started)
        p = run(emu, tmp_path / "run", str(task))
        kinds = [k for _, k in emu.motion.started[runs_before:]]
    assert p.returncode == 0, p.stderr
    assert kinds.count("pvt") == 1  # one PVT chain: every packet joined the one before
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["commissioned"] is True and summary["completed"] is True


@pytest.mark.realtime
def test_default_run_completes_against_an_emulator_at_4x(robot, tmp_path):
    """`suture emulate --speed 4` serves a default `suture run` with the default files to the end."""
    exe = str(Path(sys.executable).with_name("suture"))
    emu = subprocess.Popen([exe, "emulate", "--speed", "4", "--tm-port", "0", "--modbus-port", "0", "--servo-port",
                            "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        line = emu.stdout.readline()  # "emulating ... listen node :P, Modbus :P, servos :P (speed 4x, ...)"
        ports = [int(w.strip(":,")) for w in line.split() if w.startswith(":")]
        assert len(ports) == 3 and "speed 4x" in line, line
        # The look-ahead is plan time: at 4x the default 0.4 s is 0.1 s of wall-clock queue, one slow loop cycle
        # on a busy host. Scaled by 4 it keeps its wall-time meaning, as the FAST tests do (see the note in
        # tests/hardware/emulator_helpers.py); the robot file is the default one.
        import yaml

        from suturecli.spec.resources import default_task_path
        from suturecli.spec.task import Run

        data = yaml.safe_load(default_task_path().read_text())
        data.setdefault("run", {})["lookahead_s"] = Run().lookahead_s * 4
        task = tmp_path / "single-stitch.yaml"
        task.write_text(yaml.safe_dump(data))
        p = subprocess.run([exe, "run", str(task), "--robot", "127.0.0.1", "--tm-port", str(ports[0]),
                            "--modbus-port", str(ports[1]), "--servo", f"127.0.0.1:{ports[2]}", "--yes",
                            "--out", str(tmp_path / "out")], check=False, capture_output=True, text=True, timeout=600)
    finally:
        emu.terminate()
        emu.wait(10)
    # Served to the end (the claim: no data timeout or watchdog ends it). The wrist still follows at this PC's
    # loop rate while the arm plays 4x, so its tracking error is ~4x the speed-1 one: the acceptance limits may
    # fail the run (exit 1, said in one line), a safety stop (exit 3) may not.
    assert p.returncode == 0 or (p.returncode == 1 and "outside acceptance limits" in p.stderr), p.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["completed"] is True and summary["stop_cause"] is None
    # The sequence played at 4x: its plan time against the wall clock of run.csv, start to end of the path (the
    # planning, the approach at the robot's own pace and the figures are not the emulator's speed).
    import numpy as np

    log = np.genfromtxt(tmp_path / "out" / "run.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    path = log[log["phase"] != "approach"]
    played = (path["plan_t_s"][-1] - path["plan_t_s"][0]) / (path["t_s"][-1] - path["t_s"][0])
    assert 3.5 <= played <= 4.5, played
