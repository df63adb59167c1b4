"""`suture calibrate ... --robot/--servo` against the loopback emulator (127.0.0.1 only)."""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterator

import numpy as np
import pytest
from typer.testing import CliRunner

from suturecli.calibration import synthetic as syn
from suturecli.calibration.live import record_samples
from suturecli.cli import app
from suturecli.commands import calibrate as calibrate_cmd
from suturecli.emulator.server import Emulator
from suturecli.model.kinematics import Kinematics
from suturecli.model.robot import load_robot
from suturecli.spec.resources import robots_dir

LOOPBACK = "127.0.0.1"
runner = CliRunner()


@pytest.fixture()
def emulator(robot) -> Iterator[Emulator]:
    em = Emulator(robot, host=LOOPBACK)
    em.start()
    try:
        yield em
    finally:
        em.stop()


def _hand_guide(monkeypatch, em: Emulator, poses: np.ndarray, extra: list[str] = ()) -> list[str]:
    """Replace the prompt: before each Enter the emulator's arm is 'moved by hand' to the next pose."""
    script = [*extra] + ["\n"] * len(poses) + ["q\n"]
    queue = list(poses)
    prompts: list[str] = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        line = script.pop(0)
        if line == "\n":
            em.set_joints_rad(queue.pop(0))
        return line

    monkeypatch.setattr(calibrate_cmd, "_ask", ask)
    return prompts


def test_record_loop_records_undoes_and_finishes():
    """Enter records, u drops the last record, unknown commands are explained, q ends the session."""
    lines = iter(["\n", "\n", "u\n", "zz\n", "\n", "q\n"])
    said: list[str] = []
    values = iter([1.0, 2.0, 3.0])
    out = record_samples(lambda: np.array([next(values)]), lambda s: f"{len(s)}", lambda _: next(lines), said.append)
    assert out.ravel().tolist() == [1.0, 3.0]
    assert any("unknown command 'zz'" in s for s in said)


def test_trocar_from_the_emulator_matches_the_urdf_truth(monkeypatch, emulator, robot):
    """Twelve poses read over Modbus from the emulator give the trocar within 0.05 mm (float32 degrees)."""
    q = syn.trocar_joint_sets(
        Kinematics(robot), np.array(syn.TROCAR_M), syn.default_axis(), 12, 20.0, np.random.default_rng(11)
    )
    prompts = _hand_guide(monkeypatch, emulator, q[:, :6])
    result = runner.invoke(
        app, ["calibrate", "trocar", "--robot", LOOPBACK, "--modbus-port", str(emulator.modbus_port), "--json"]
    )
    assert result.exit_code == 0, result.stderr
    s = json.loads(result.stdout)
    assert s["n_poses"] == 12
    assert np.linalg.norm(np.array(s["trocar_m"]) - np.array(syn.TROCAR_M)) < 0.05e-3
    assert len(prompts) == 13
    assert "no estimate yet" in result.stderr and "trocar (" in result.stderr  # the running estimate


def test_tip_from_the_emulator_reads_the_wrist_from_the_servos(monkeypatch, emulator, tmp_path):
    """Arm joints over TM Modbus and wrist angles from the disc servos give the true tip within 0.05 mm."""
    true_tip = [0.0004, -0.0003, 0.0108]
    kin = Kinematics(load_robot(str(syn.robot_with_tip_offset(tmp_path, true_tip))))
    q = syn.pivot_joint_sets(kin, np.array(syn.PIVOT_M), syn.default_axis(), 10, 15.0, np.random.default_rng(12))
    _hand_guide(monkeypatch, emulator, q)
    result = runner.invoke(
        app,
        [
            "calibrate",
            "tip",
            "--robot",
            LOOPBACK,
            "--modbus-port",
            str(emulator.modbus_port),
            "--servo",
            f"{LOOPBACK}:{emulator.servo_port}",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.stderr
    s = json.loads(result.stdout)
    assert np.linalg.norm(np.array(s["jaw_tip_offset_m"]) - true_tip) < 0.05e-3


def test_wrist_jogs_slowly_and_recovers_the_servo_zero(monkeypatch, tmp_path):
    """Against drives zeroed elsewhere, jogs within limits and three records give the true zero counts."""
    for name in ("tm5-700-lnd.yaml", "tm5_700_lnd.urdf"):
        shutil.copy(robots_dir() / name, tmp_path / name)
    true_file = tmp_path / "tm5-700-lnd.yaml"
    true_zero = [0, 640, -310, 155]
    text = true_file.read_text().replace("zero_counts: [0, 0, 0, 0]", f"zero_counts: {true_zero}")
    true_file.write_text(text)
    em = Emulator(load_robot(str(true_file)), host=LOOPBACK, record=tmp_path / "record.csv")
    em.start()
    try:
        em.set_joints_rad(np.zeros(8))  # wrist straight, jaw at the robot file's grip angle
        script = ["p+\n", "p-\n", "\n", "y+\n", "y-\n", "\n", "\n", "q\n"]
        monkeypatch.setattr(calibrate_cmd, "_ask", lambda prompt: script.pop(0))
        grip_deg = math.degrees(em.servo_cfg.grip_jaw_rad)
        result = runner.invoke(
            app,
            ["calibrate", "wrist", "--servo", f"{LOOPBACK}:{em.servo_port}", "--jaw-deg", str(grip_deg), "--json"],
        )
    finally:
        em.stop()
    assert result.exit_code == 0, result.stderr
    s = json.loads(result.stdout)
    assert s["n_records"] == 3
    assert np.abs(np.array(s["zero_counts"]) - true_zero).max() <= 1, result.stderr
    assert "pitch +1 deg" in result.stderr
    # The emulator's record of the wrist: no disc ever moved faster than the reduced jog speed.
    rec = np.loadtxt(tmp_path / "record.csv", delimiter=",", skiprows=1)
    t, pitch_yaw = rec[:, 0], rec[:, 7:9]
    assert np.ptp(pitch_yaw[:, 0]) > math.radians(0.9)  # the jogs did move the wrist
    window = np.searchsorted(t, t + 0.1)  # 100 ms windows: quantisation and scheduling jitter average out
    ok = window < len(t)
    speed = np.abs(pitch_yaw[window[ok]] - pitch_yaw[ok]) / (t[window[ok]] - t[ok])[:, None]
    jog_limit = 0.1 * em.servo_cfg.max_speed_rad_s * 1.0186 + 0.05  # pitch = 1.0186 a5 (docs/hardware.md "2. The EndoWrist")
    assert speed.max() < jog_limit


def test_unreachable_robot_exits_3_naming_the_endpoint(robot):
    """A refused Modbus port on loopback is a hardware error (exit 3) naming host:port."""
    import socket

    with socket.socket() as s:  # a port that was free a moment ago: nothing listens on it
        s.bind((LOOPBACK, 0))
        port = s.getsockname()[1]
    result = runner.invoke(app, ["calibrate", "trocar", "--robot", LOOPBACK, "--modbus-port", str(port)])
    assert result.exit_code == 3
    assert f"{LOOPBACK}:{port}" in result.stderr.strip().splitlines()[-1]
