"""`suture commission` against the emulator: the defaults, each quirk found through the controller's protocols
only, exit codes, commission.json's keys and the `--write` copy of the robot file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from suturecli.emulator.server import Emulator

KEYS = ["tmsta_keeps_node_alive", "data_timeout_s", "node_exit_stops_motion", "node_exit_stop_s",
        "stop_clear_all_option", "stop_reply_s", "tag_push", "stale_tags_after_stop", "min_points_per_packet",
        "status_block_read", "ok"]


def commission(emu: Emulator, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "suturecli", "commission", "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
         "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--yes",
         "--out", str(out), *extra],
        check=False, capture_output=True, text=True, timeout=240)


def check_defaults(found: dict, timeout_s: float = 0.1) -> None:
    """What the default emulator (the controller the vendor's driver assumes) shows."""
    assert found["tmsta_keeps_node_alive"] is True
    assert timeout_s <= found["data_timeout_s"] <= timeout_s + 0.05  # plus the entry message's way back
    assert found["node_exit_stops_motion"] is True
    # silence -> node left -> the arm decelerates (3 deg/s at 13 rad/s^2: ms) and reads at rest on Modbus
    assert timeout_s <= found["node_exit_stop_s"] <= timeout_s + 0.15
    assert found["stop_clear_all_option"] == 0
    assert 0.0 < found["stop_reply_s"] < 0.1
    assert found["tag_push"] is True and found["stale_tags_after_stop"] is False
    assert found["min_points_per_packet"] == 1 and found["status_block_read"] is True


@pytest.mark.realtime
def test_default_controller_is_commissioned_ok_and_written_into_a_robot_copy(robot, tmp_path):
    with Emulator(robot) as emu:
        p = commission(emu, tmp_path / "c", "--write", str(tmp_path / "copy" / "robot.yaml"))
    assert p.returncode == 0, p.stderr + p.stdout
    found = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert list(found) == KEYS and found["ok"] is True
    check_defaults(found)
    for key in KEYS:
        assert key in p.stdout  # the table names every key
    # The copy validates where it is written (its URDF made absolute) and carries the measurements and the date.
    from suturecli.model.robot import load_robot

    copy = load_robot(str(tmp_path / "copy" / "robot.yaml"))
    block = copy.config.tm.commissioned
    assert block is not None and block.model_dump(exclude={"date"}) == found
    assert block.date.startswith("20") and block.date.endswith("Z")
    assert Path(copy.config.urdf).is_absolute()
    original = yaml.safe_load(Path(robot.yaml_path).read_text())
    written = yaml.safe_load((tmp_path / "copy" / "robot.yaml").read_text())
    assert written["tm"].pop("commissioned") and written.pop("urdf")
    original.pop("urdf")
    assert written == original  # nothing else changed
    assert "# TMflow listen node" in (tmp_path / "copy" / "robot.yaml").read_text()  # comments kept


# quirk -> the keys it changes from the defaults (checked exactly or by a predicate)
QUIRKS = {
    "status-no-keepalive": {"tmsta_keeps_node_alive": False},
    "stop0-current-packet": {"stop_clear_all_option": 2},
    "no-tag-push": {"tag_push": False},
    "stale-tags": {"stale_tags_after_stop": True},
    "slow-stop-reply:0.25": {"stop_reply_s": lambda v: 0.25 <= v <= 0.4},
    "packet-join:6": {"min_points_per_packet": 6},
    "status-block-refused": {"status_block_read": False},
    "data-timeout:0.3": {"data_timeout_s": lambda v: 0.3 <= v <= 0.35,
                         "node_exit_stop_s": lambda v: 0.3 <= v <= 0.45},
    "exit-keeps-motion": {"node_exit_stops_motion": False, "ok": False,
                          "node_exit_stop_s": lambda v: v >= 1.3 - 0.05},  # the whole 1.3 s roll ran
}


@pytest.mark.realtime
@pytest.mark.parametrize("quirk", list(QUIRKS))
def test_each_quirk_is_found(robot, tmp_path, quirk):
    with Emulator(robot, quirks=[quirk]) as emu:
        p = commission(emu, tmp_path)
    assert (tmp_path / "commission.json").exists(), p.stderr
    found = json.loads((tmp_path / "commission.json").read_text())
    assert list(found) == KEYS
    expected = QUIRKS[quirk]
    assert p.returncode == (0 if expected.get("ok", True) else 1), p.stderr
    for key, want in expected.items():
        assert want(found[key]) if callable(want) else found[key] == want, (key, found[key])
    defaults = {k: v for k, v in found.items() if k not in expected and k not in ("data_timeout_s", "node_exit_stop_s")}
    reference = {"tmsta_keeps_node_alive": True, "node_exit_stops_motion": True, "stop_clear_all_option": 0,
                 "tag_push": True, "stale_tags_after_stop": False, "min_points_per_packet": 1,
                 "status_block_read": True, "ok": True}
    assert {k: v for k, v in defaults.items() if k in reference} == {k: v for k, v in reference.items()
                                                                     if k in defaults}
    if quirk == "exit-keeps-motion":
        assert len(p.stderr.strip().splitlines()) == 1 and "dead-man" in p.stderr


def test_no_controller_is_one_line_exit_3_naming_the_endpoint(closed_port, tmp_path):
    p = subprocess.run([sys.executable, "-m", "suturecli", "commission", "--robot", "127.0.0.1", "--tm-port",
                        str(closed_port), "--yes", "--out", str(tmp_path)], check=False, capture_output=True, text=True, timeout=120)
    assert p.returncode == 3 and len(p.stderr.strip().splitlines()) == 1
    assert f"127.0.0.1:{closed_port}" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "commission.json").exists()


@pytest.mark.parametrize("args, needle", [(["--servo", "host:notaport"], "--servo"),
                                          (["--task", "no-such-task"], "no-such-task")])
def test_bad_option_is_one_line_exit_2(args, needle, tmp_path):
    p = subprocess.run([sys.executable, "-m", "suturecli", "commission", "--robot", "127.0.0.1", "--yes",
                        "--out", str(tmp_path), *args], check=False, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and needle in p.stderr


def test_declined_prompt_moves_nothing(robot, tmp_path):
    with Emulator(robot) as emu:
        p = subprocess.run(
            [sys.executable, "-m", "suturecli", "commission", "--robot", "127.0.0.1", "--tm-port", str(emu.tm_port),
             "--modbus-port", str(emu.modbus_port), "--servo", f"127.0.0.1:{emu.servo_port}", "--out", str(tmp_path)],
            input="n\n", check=False, capture_output=True, text=True, timeout=120)
        assert emu.motion.moving_since is None
    assert p.returncode == 3 and "out of any body" in p.stdout + p.stderr
    assert not (tmp_path / "commission.json").exists()


@pytest.mark.realtime
def test_a_listen_node_without_data_timeout_is_not_ok(robot, tmp_path):
    """Data Timeout off in TMflow: no timeout within 3 s, so nothing stops a dead PC's queued motion: ok false,
    exit 1, and what cannot be measured without a timeout is null."""
    with Emulator(robot, listen_data_timeout_s=0.0) as emu:
        p = commission(emu, tmp_path)
    found = json.loads((tmp_path / "commission.json").read_text())
    assert p.returncode == 1 and found["ok"] is False
    assert [found[k] for k in ("tmsta_keeps_node_alive", "data_timeout_s", "node_exit_stops_motion",
                               "node_exit_stop_s")] == [None] * 4
    assert found["stop_clear_all_option"] == 0 and found["tag_push"] is True
