"""The listen node's data timeout (robot file `tm.listen_data_timeout_s`): a silent client stops the arm."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from emulator_helpers import wait_until

from suturecli.emulator.server import Emulator
from suturecli.errors import TaskError
from suturecli.hardware.tm_listen import TmListenClient
from suturecli.hardware.tm_script import ptp_joint_line, pvt_lines, queue_tag_line

CRUISE_RAD_S = 0.3  # J1 speed of the constant-speed PVT the timeouts interrupt


def _event(emu: Emulator, text: str) -> float:
    return next(t for t, e in emu.events if e.startswith(text))


def cruise_pvt(duration_s: float, v: float = CRUISE_RAD_S, h: float = 0.05) -> list[str]:
    """One-packet PVT moving J1 at constant speed v after a first segment of constant acceleration v / h."""
    t = np.arange(1, round(duration_s / h) + 1) * h
    q = np.zeros((len(t), 6))
    qd = np.zeros((len(t), 6))
    q[:, 0], qd[:, 0] = v * (t - h / 2), v
    return pvt_lines(q, qd, np.full(len(t), h))


def test_silent_client_stops_the_arm_within_timeout_plus_deceleration(robot, tmp_path):
    """No packet for the data timeout: the node leaves, the arm decelerates at the stop rate and is still after."""
    rec = tmp_path / "rec.csv"
    with Emulator(robot, record=rec) as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script(cruise_pvt(2.0))
        t_sent = emu.now()  # the reply has come: the script (the last packet) arrived before this
        wait_until(lambda: any(e.startswith("listen node entered") for _, e in emu.events))
        time.sleep(0.3)
        client.close()
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    t, q1 = data[:, 0], data[:, 1]
    timeout = robot.config.tm.listen_data_timeout_s
    t_out = _event(emu, "listen node left: data timeout")
    assert t_sent - 0.02 <= t_out - timeout <= t_sent  # counted from the last packet
    # At the timeout J1 cruises at v; the stop ramp takes T = v / a_stop and covers v T / 2. The servo lags
    # the cruise by one cycle (v cycle_s), which it makes up while stopping.
    v, resp = CRUISE_RAD_S, robot.config.response
    T = v / resp.arm.stop_decel_rad_s2[0]
    q_out = np.interp(t_out, t, q1)
    travel = q1[-1] - q_out
    assert 0.5 * v * T <= travel <= 0.5 * v * T + 2 * v * resp.cycle_s + 2 * v * np.diff(t).max()
    # No jump: the only speed above v is the servo making up the lag a1/w^2 of the first segment's acceleration
    # a1 = v / 0.05, which e = e0 (1 + w t) exp(-w t) does at most at e0 w / e.
    w = 2 * math.pi * resp.arm.bandwidth_hz
    dt_rec = np.diff(t)
    speed = np.diff(q1) / np.where(dt_rec > 0, dt_rec, np.inf)
    assert speed.max() <= (v + (v / 0.05) / (np.e * w)) * 1.02
    # Still from the end of the ramp plus the servo's settling: the ramp's lag a/w^2 decays as (1 + w t) e^(-w t),
    # under 1e-5 rad of the final value once w t >= 10.
    still = t >= t_out + T + 10.0 / w
    assert still.any() and np.abs(q1[still] - q1[-1]).max() < 1e-5
    entered = [tt for tt, e in emu.events if e == "listen node entered"]
    assert entered and t_out + T - 0.002 <= entered[0] <= t_out + T + 0.002  # looped back in once at rest


def test_re_entry_greets_the_clients_connected_then(robot):
    """After a data timeout the node re-enters: the clients connected then get the entry message, later ones not."""
    with Emulator(robot, arm="ideal") as emu:
        talker = TmListenClient("127.0.0.1", emu.tm_port)
        talker.connect()  # TMSTA 00: the last packet; the timeout counts from it
        quiet = TmListenClient("127.0.0.1", emu.tm_port)
        quiet.connect(check_listen=False)  # connected, says nothing
        wait_until(lambda: (talker.poll(0.01), quiet.poll(0.0), talker.node_entries + quiet.node_entries == 2)[2])
        later = TmListenClient("127.0.0.1", emu.tm_port)
        later.connect(check_listen=False)
        later.poll(0.4)  # nobody has spoken since the re-entry: no timeout, no entry message
        assert (talker.node_entries, quiet.node_entries, later.node_entries) == (1, 1, 0)
        assert talker.node_message == "Listen1" and later.in_listen_mode()
        for c in (talker, quiet, later):
            c.close()
    timeout = robot.config.tm.listen_data_timeout_s
    assert [e for _, e in emu.events] == [f"listen node left: data timeout, no packet for {timeout:g} s (fail path)",
                                          "listen node entered"]


def test_a_client_that_keeps_talking_keeps_the_node(robot):
    """TMSTA 00 every 50 ms (inside the 0.1 s data timeout) keeps the node: a 1 s move completes without a timeout."""
    with Emulator(robot) as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script([ptp_joint_line(np.radians([20, 0, 0, 0, 0, 0]), 0.2), queue_tag_line(1)])
        deadline = time.monotonic() + 5.0
        while 1 not in client.tags_reached and time.monotonic() < deadline:
            client.send_heartbeat()
            client.poll(0.05)
        client.close()
    assert 1 in client.tags_reached
    assert not any("data timeout" in e for _, e in emu.events)


def test_zero_timeout_is_off(robot):
    """tm.listen_data_timeout_s = 0 (as in TMflow) never leaves the node: a silent client's move completes."""
    with Emulator(robot, listen_data_timeout_s=0.0) as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script([ptp_joint_line(np.radians([8, 0, 0, 0, 0, 0]), 0.2), queue_tag_line(1)])
        wait_until(lambda: (client.poll(0.02), 1 in client.tags_reached)[1], timeout=5.0)
        client.close()
    assert not any("data timeout" in e for _, e in emu.events)


def test_no_packet_since_entering_arms_nothing(robot):
    """A client that connects and never speaks leaves the node alone (the timeout counts from a packet)."""
    import socket

    with Emulator(robot) as emu, socket.create_connection(("127.0.0.1", emu.tm_port), timeout=1):
        time.sleep(0.5)
    assert emu.events == []


def test_timeout_comes_from_the_robot_file_or_the_argument(robot):
    """The emulator takes tm.listen_data_timeout_s (bundled: 0.1 s) unless told; a negative one is refused."""
    assert robot.config.tm.listen_data_timeout_s == 0.1
    assert Emulator(robot).data_timeout_s == 0.1
    assert Emulator(robot, listen_data_timeout_s=0.5).data_timeout_s == 0.5
    with pytest.raises(TaskError, match="listen_data_timeout_s"):
        Emulator(robot, listen_data_timeout_s=-1.0)
