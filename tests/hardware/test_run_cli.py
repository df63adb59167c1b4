"""`suture run` and `suture emulate` end to end on 127.0.0.1: files, exit codes, one-line errors."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.emulator.recording import read_record, record_errors
from suturecli.emulator.server import Emulator
from suturecli.errors import InfeasibleError
from suturecli.hardware.executor import stall_note
from suturecli.hardware.program import check_arm_path, pvt_grid
from suturecli.hardware.servo import ServoClient
from suturecli.spec.resources import default_task_path, robots_dir

runner = CliRunner()


def _args(emu: Emulator, out: Path, *extra: str) -> list[str]:
    return ["run", str(default_task_path()), "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
            "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--out", str(out),
            *extra]


def _one_error_line(result) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    return lines[0]


@pytest.mark.realtime
def test_run_completes_from_off_start_with_files(robot, default_plan, tmp_path):
    """From beside the dock pose run approaches, streams dock to dock, completes (exit 0), writes run.csv, summary, PNGs;
    the emulator's servo arm, as its own record measures it, tracks the plan (tip <= 0.5 mm, RCM <= 0.2 mm) with
    never more than the look-ahead queued, and the run set the drives' watchdog.

    At emulator speed 1: the tip accuracy asserted is the real one, which a 2x emulator would halve the
    control PC's timing margin for (the wrist's drives take positions only; a stalled loop stalls them).
    """
    rec = tmp_path / "rec.csv"
    with Emulator(robot, record=rec) as emu:
        emu.set_joints_rad(default_plan.q[0] + np.radians([5.0, 0, 0, 0, 0, 5.0, 10.0, -10.0]))
        exe = str(Path(sys.executable).with_name("suture"))
        args = _args(emu, tmp_path / "out", "--yes")
        result = subprocess.run([exe, *args], capture_output=True, text=True,
                                timeout=300, check=False)  # a whole run in its own process
        kinds = [k for _, k in emu.motion.started]
        path_start = next(t for t, kind in emu.motion.started if kind == "pvt")
        deepest = max(depth for _, depth in emu.queue_depths)
        servo = ServoClient.open(f"127.0.0.1:{emu.servo_port}", robot.config.servo)
        try:
            watchdog = servo.read_watchdog_s()
        finally:
            servo.close()
    assert result.returncode == 0, result.stdout + result.stderr
    assert kinds == ["ptp", "pvt"]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["completed"] is True and summary["ok"] is True and summary["stop_cause"] is None
    assert summary["rcm_error_max_m"] <= 5e-4 and summary["tip_error_max_m"] <= 5e-4
    t, q = read_record(rec)
    err = record_errors(default_plan, t, q, path_start, stride=2)
    assert err.tip_error_max_m <= 5e-4 and err.rcm_error_max_m <= 2e-4, \
        f"{err}{stall_note(summary['loop_longest_gap_s'])}"
    segment = robot.config.tm.min_segment_s
    assert deepest <= default_plan.loaded.task.run.lookahead_s + segment + 0.01  # never more than the look-ahead
    assert watchdog == (robot.config.servo.watchdog_s,) * 4
    assert summary["starts_outside_body"] and summary["ends_outside_body"]
    log = np.genfromtxt(tmp_path / "out" / "run.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    phases = [p for p in dict.fromkeys(log["phase"]) if p != "dock"]  # "dock" is the path's first and last instant
    assert phases == ["approach", "insert", "suture", "retract"]
    assert len(log) == summary["samples"] + np.sum(log["phase"] == "approach")
    for name in ("run_joints.png", "run_errors.png"):
        assert (tmp_path / "out" / name).stat().st_size > 10_000
    assert "window.sutureView" in (tmp_path / "out" / "view.html").read_text()  # the replay beside the figures


def test_run_shows_plan_and_declining_moves_nothing(robot, tmp_path):
    """Without --yes run shows what it will do and asks; answering no exits 2 and nothing moves."""
    with Emulator(robot) as emu:
        result = runner.invoke(app, _args(emu, tmp_path / "out"), input="n\n")
        assert emu.motion.started == []
    assert result.exit_code == 2
    assert "dock pose q1..q6 [deg]" in result.stdout and "Move the robot now?" in result.stdout
    assert _one_error_line(result) == "error: run not confirmed; nothing was moved"


def test_refused_port_names_host_and_port(tmp_path, closed_port):
    """A listen-node port nobody listens on: exit 3, one line naming 127.0.0.1:port."""
    result = runner.invoke(app, ["run", str(default_task_path()), "--robot", "127.0.0.1", "--tm-port",
                                 str(closed_port), "--yes", "--out", str(tmp_path)])
    assert result.exit_code == 3
    assert f"127.0.0.1:{closed_port}: connection refused" in _one_error_line(result)


@pytest.mark.parametrize("option, other, named", [
    ("--tm-port", "modbus_port", "127.0.0.1:{port}"),
    ("--modbus-port", "tm_port", "TM Modbus 127.0.0.1:{port}"),
], ids=["listen-port-gets-modbus", "modbus-port-gets-listen-node"])
def test_wrong_protocol_on_a_port(robot, tmp_path, option, other, named):
    """A port answering the other protocol: exit 3, one line naming that port, before any motion."""
    with Emulator(robot) as emu:
        port = getattr(emu, other)
        args = _args(emu, tmp_path, "--yes")
        args[args.index(option) + 1] = str(port)
        result = runner.invoke(app, args)
        assert emu.motion.started == []
    assert result.exit_code == 3
    assert named.format(port=port) in _one_error_line(result)


def test_robot_not_in_listen_node(robot, tmp_path):
    """A project outside its listen node: exit 3, one line saying so and naming host:port."""
    with Emulator(robot) as emu:
        emu.set_listen(False)
        result = runner.invoke(app, _args(emu, tmp_path, "--yes"))
    assert result.exit_code == 3
    line = _one_error_line(result)
    assert f"127.0.0.1:{emu.tm_port}" in line and "not in its listen node" in line


def _refused_in_error(robot, out: Path) -> None:
    """A controller already in error (0x1002): the run exits 3 naming the code, and nothing moves."""
    with Emulator(robot) as emu:
        emu.inject_error(0x1002)
        result = runner.invoke(app, _args(emu, out, "--yes"))
        assert emu.motion.started == []
    assert result.exit_code == 3
    assert "not ready, nothing was moved: robot reports an error, code 0x1002" in _one_error_line(result)


def test_robot_in_error_is_refused_before_motion(robot, tmp_path):
    """A controller already in error: exit 3 naming the code, and nothing moves."""
    _refused_in_error(robot, tmp_path)


def test_robot_in_error_is_refused_however_slow_the_check(robot, tmp_path, monkeypatch):
    """The readiness check's status read delayed past several of the listen keeper's beats (a loaded PC): still
    `not ready, nothing was moved`, not a safety stop by the keeper thread that read the error first."""
    from suturecli.hardware.tm_state import TmStateClient

    read_status = TmStateClient.read_status

    def slow_first_read(self):
        if not getattr(self, "_slowed", False):
            self._slowed = True
            time.sleep(0.3)  # the keeper beats every 20 ms
        return read_status(self)

    monkeypatch.setattr(TmStateClient, "read_status", slow_first_read)
    _refused_in_error(robot, tmp_path)


def test_silent_server_times_out(tmp_path):
    """A server that accepts but never answers: exit 3 after the timeout, naming the port."""
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)
        port = srv.getsockname()[1]
        result = runner.invoke(app, ["run", str(default_task_path()), "--robot", "127.0.0.1", "--tm-port",
                                     str(port), "--yes", "--out", str(tmp_path)])
    assert result.exit_code == 3
    assert f"127.0.0.1:{port}: no TMSTA 00 answer within 1 s" in _one_error_line(result)


def _task_with_robot(tmp_path: Path, **servo_changes) -> Path:
    robot = yaml.safe_load((robots_dir() / "tm5-700-lnd.yaml").read_text())
    robot["urdf"] = str(robots_dir() / robot["urdf"])
    robot["servo"].update(servo_changes)
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(robot))
    task = yaml.safe_load(default_task_path().read_text())
    task["robot"] = str(tmp_path / "robot.yaml")
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task))
    return tmp_path / "task.yaml"


def test_plan_outside_servo_limits_exits_1_before_connecting(tmp_path, closed_port):
    """A disc path beyond servo.disc_limit_rad is infeasible: exit 1 naming disc and angle, summary.json with the
    category, without touching the robot."""
    task = _task_with_robot(tmp_path, disc_limit_rad=0.5)
    result = runner.invoke(app, ["run", str(task), "--robot", "127.0.0.1", "--tm-port", str(closed_port),
                                 "--yes", "--out", str(tmp_path / "out")])
    assert result.exit_code == 1
    line = _one_error_line(result)
    assert "servo: " in line and "disc" in line and "servo.disc_limit_rad +-28.6 deg" in line
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["ok"] is False and summary["infeasible_category"] == "wrist_limit"
    assert not (tmp_path / "out" / "run.csv").exists()


def test_plan_too_fast_for_servos_exits_1(tmp_path, closed_port):
    """A disc path faster than servo.max_speed_rad_s is infeasible (category speed): exit 1 naming the speed."""
    task = _task_with_robot(tmp_path, max_speed_rad_s=0.1)
    result = runner.invoke(app, ["run", str(task), "--robot", "127.0.0.1", "--tm-port", str(closed_port),
                                 "--yes", "--out", str(tmp_path / "out")])
    assert result.exit_code == 1 and "servo.max_speed_rad_s 0.1 rad/s" in _one_error_line(result)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["infeasible_category"] == "speed"


def test_arm_path_beyond_tm_limits_names_joint_time_value():
    """A PVT path beyond a TM position or speed limit raises InfeasibleError naming joint, time and value."""
    t = np.array([0.0, 0.5])
    lo, hi, vmax = -np.ones(6), np.ones(6), np.ones(6)
    q = np.zeros((2, 6))
    q[1, 2] = 1.2
    with pytest.raises(InfeasibleError, match=r"joint_3 needs 68\.75 deg at t = 0\.500 s, outside -57\.\.57 deg"):
        check_arm_path(t, q, np.zeros((2, 6)), lo, hi, vmax)
    qd = np.zeros((2, 6))
    qd[0, 4] = -2.0
    with pytest.raises(InfeasibleError, match=r"joint_5 needs 114\.6 deg/s at t = 0\.000 s"):
        check_arm_path(t, np.zeros((2, 6)), qd, lo, hi, vmax)


def test_pvt_segments_are_never_shorter_than_the_minimum():
    """The PVT grid splits a duration into equal segments of at least tm.min_segment_s."""
    for duration in (0.025, 0.06, 6.0, 7.3333):
        dt = np.diff(np.concatenate([[0.0], pvt_grid(duration, 0.025)]))
        assert dt.min() >= 0.025 - 1e-12 and np.isclose(dt.sum(), duration)


def test_bad_servo_spec_is_exit_2(tmp_path):
    """--servo with a non-numeric port: exit 2 naming the option, before any connection."""
    result = runner.invoke(app, ["run", str(default_task_path()), "--robot", "127.0.0.1", "--servo",
                                 "127.0.0.1:x", "--yes", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert _one_error_line(result) == "error: --servo: port 'x' in '127.0.0.1:x' is not a number"


def _emulate(*extra: str) -> subprocess.Popen:
    exe = str(Path(sys.executable).with_name("suture"))
    cmd = [exe, "emulate", "--tm-port", "0", "--modbus-port", "0", "--servo-port", "0", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_emulate_serves_until_signalled(tmp_path, sig):
    """suture emulate prints its ports, serves a TM client, and exits 0 on SIGINT/SIGTERM."""
    proc = _emulate("--record", str(tmp_path / "rec.csv"))
    try:
        line = proc.stdout.readline()
        port = int(line.split("listen node :")[1].split(",")[0])
        with socket.create_connection(("127.0.0.1", port), timeout=2) as s:
            s.sendall(b"$TMSTA,2,00,*41\r\n")  # a client that connects later is not greeted: it asks
            assert s.recv(100).startswith(b"$TMSTA,15,00,true,Listen1,*")
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "emulator stopped" in out and err == ""
    assert (tmp_path / "rec.csv").read_text().startswith("t_s,q1,q2,q3,q4,q5,q6,q7,q8\n")


def test_emulate_bad_fault_is_exit_2():
    """--fault with an unknown kind: exit 2, one line naming it."""
    result = runner.invoke(app, ["emulate", "--fault", "melt@2"])
    assert result.exit_code == 2 and "'melt@2'" in _one_error_line(result)


def test_emulate_unwritable_record_is_exit_2(tmp_path):
    """--record into a folder that does not exist: exit 2, one line naming the file."""
    result = runner.invoke(app, ["emulate", "--tm-port", "0", "--modbus-port", "0", "--servo-port", "0",
                                 "--record", str(tmp_path / "no" / "rec.csv")])
    assert result.exit_code == 2 and "--record: cannot write" in _one_error_line(result)


def test_emulate_busy_port_is_exit_2(robot):
    """suture emulate on a port already in use is a usage error: exit 2, one line naming the option and port."""
    with Emulator(robot) as emu:
        result = runner.invoke(app, ["emulate", "--tm-port", str(emu.tm_port), "--modbus-port", "0",
                                     "--servo-port", "0"])
    assert result.exit_code == 2 and f"--tm-port: cannot listen on 127.0.0.1:{emu.tm_port}" in _one_error_line(result)


@pytest.mark.realtime
def test_sigterm_during_run_stops_the_robot(robot, tmp_path):
    """SIGTERM to `suture run` mid-trajectory stops the robot (emulator sees the stop) and exits."""
    with Emulator(robot, speed=1.0) as emu:
        exe = str(Path(sys.executable).with_name("suture"))
        proc = subprocess.Popen([exe, *_args(emu, tmp_path / "out", "--yes")], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 30
        while not emu.motion.started and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
        stops = [e for _, e in emu.events if e.startswith("stop")]
    assert proc.returncode == 3 and stops, err
    assert err.strip().splitlines() == [err.strip()] and "interrupted by the operator" in err


def test_run_help_has_an_example():
    """run and emulate have help text with an example."""
    for cmd in ("run", "emulate"):
        result = runner.invoke(app, [cmd, "--help"])
        assert result.exit_code == 0 and "Example: suture" in result.stdout



def test_emulate_refuses_impossible_ports_and_speeds():
    """`suture emulate` with a port outside 0..65535 or a non-positive speed exits 2 with one line."""
    from typer.testing import CliRunner

    from suturecli.cli import app

    runner = CliRunner()
    for args, needle in ((["--tm-port", "99999"], "--tm-port: 99999"), (["--speed", "0"], "--speed: 0"),
                         (["--servo-port", "-1"], "--servo-port: -1")):
        result = runner.invoke(app, ["emulate", *args])
        assert result.exit_code == 2
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0]
