"""Streamed PVT on the emulator: pieces appended seamlessly, the queue running dry, PVT-mode rules."""

from __future__ import annotations

import time

import numpy as np
import pytest
from emulator_helpers import wait_tag

from suturecli.emulator.motion_queue import MotionQueue, PvtBlock
from suturecli.emulator.server import Emulator
from suturecli.errors import HardwareError
from suturecli.hardware.tm_listen import TmListenClient
from suturecli.hardware.tm_script import PVT_ENTER, PVT_EXIT, pvt_lines, pvt_point_lines, queue_tag_line

H = 0.025  # PVT segment time [s] (tm.min_segment_s)


def smooth_path(duration_s: float = 1.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PVT points of a rest-to-rest cosine move of J1 (0.15 rad) and J2 (-0.1 rad) sampled every H."""
    t = np.arange(1, round(duration_s / H) + 1) * H
    s = 0.5 * (1 - np.cos(np.pi * t / duration_s))
    sd = 0.5 * np.pi / duration_s * np.sin(np.pi * t / duration_s)
    amp = np.array([0.15, -0.1, 0, 0, 0, 0])
    return s[:, None] * amp, sd[:, None] * amp, np.full(len(t), H)


def _run(robot, tmp_path, name: str, send) -> tuple[np.ndarray, Emulator]:
    """Record what the emulator's arm does while `send(emu, client)` talks to it; rows relative to the PVT start."""
    rec = tmp_path / f"{name}.csv"
    with Emulator(robot, record=rec) as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        send(emu, client)
        wait_tag(client, 9)
        time.sleep(0.3)  # the servo settles
        client.close()
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    data[:, 0] -= emu.motion.started[0][0]
    return data, emu


def _one_packet(emu, client) -> None:
    q, qd, dt = smooth_path()
    client.send_script(pvt_lines(q, qd, dt) + [queue_tag_line(9)])


def _streamed(emu, client, piece: int = 8, keep_ahead_s: float = 0.4) -> None:
    """PVTEnter + the first points, then points only whenever less than keep_ahead_s is queued, then PVTExit."""
    q, qd, dt = smooth_path()
    client.send_script([PVT_ENTER, *pvt_point_lines(q[:piece], qd[:piece], dt[:piece])])
    k = piece
    while k < len(dt):
        if emu.queued_ahead_s() < keep_ahead_s:
            lines = pvt_point_lines(q[k : k + piece], qd[k : k + piece], dt[k : k + piece])
            k += piece
            client.send_script(lines + ([PVT_EXIT, queue_tag_line(9)] if k >= len(dt) else []))
        else:
            client.send_heartbeat()
            client.poll(0.005)


def test_streamed_pvt_moves_the_arm_exactly_as_one_packet(robot, tmp_path):
    """PVT sent in pieces of 8 points, 0.4 s ahead, gives the same recorded joints as the one-packet form."""
    one, emu1 = _run(robot, tmp_path, "one", _one_packet)
    streamed, emu2 = _run(robot, tmp_path, "streamed", _streamed)
    assert [k for _, k in emu1.motion.started] == [k for _, k in emu2.motion.started] == ["pvt"]
    assert not any(e.startswith("queue dry") for _, e in emu2.events)
    assert len(emu2.queue_depths) == 8 and max(d for _, d in emu2.queue_depths) <= 0.4 + 8 * H + 1e-9
    # Both records sit on the same control-cycle grid from the start of the PVT: compare at common cycles.
    cycles1, cycles2 = np.rint(one[:, 0] / 1e-3).astype(int), np.rint(streamed[:, 0] / 1e-3).astype(int)
    common, i1, i2 = np.intersect1d(cycles1, cycles2, return_indices=True)
    on_path = (common >= 0) & (common <= 1700)
    assert on_path.sum() > 100  # cycles both records hold (ticks are every ~2 ms of wall time)
    assert np.abs(one[i1[on_path], 1:7] - streamed[i2[on_path], 1:7]).max() < 1e-9
    q_end = smooth_path()[0][-1]
    assert np.allclose(streamed[-1, 1:7], q_end, atol=1e-7)


def test_queue_dry_decelerates_without_a_jump_and_resumes_from_rest(robot, tmp_path):
    """Points running out in PVT mode: the arm decelerates at the stop rate past the last point, then later points
    start from where it stopped and reach their goal."""
    v = 0.3
    t = np.arange(1, 9) * 0.05
    q, qd = np.zeros((8, 6)), np.zeros((8, 6))
    q[:, 0], qd[:, 0] = v * (t - 0.025), v  # J1 cruising at v after a first segment of constant acceleration
    rec = tmp_path / "dry.csv"
    with Emulator(robot, record=rec, listen_data_timeout_s=0.2) as emu:  # the 0.15 s pause below stays inside it
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script([PVT_ENTER, *pvt_point_lines(q, qd, np.full(8, 0.05))])
        deadline = time.monotonic() + 3
        while not any(e.startswith("queue dry") for _, e in emu.events):
            assert time.monotonic() < deadline
            client.send_heartbeat()
            client.poll(0.02)
        time.sleep(0.15)
        q2 = np.zeros((2, 6))
        q2[:, 0] = [q[-1, 0] + 0.02, q[-1, 0] + 0.03]
        client.send_script([*pvt_point_lines(q2, np.zeros((2, 6)), np.array([0.2, 0.2])), PVT_EXIT, queue_tag_line(2)])
        wait_tag(client, 2)
        time.sleep(0.3)
        client.close()
    data = np.loadtxt(rec, delimiter=",", skiprows=1)
    t_dry = next(tt for tt, e in emu.events if e.startswith("queue dry"))
    a_stop = robot.config.response.arm.stop_decel_rad_s2[0]
    T = v / a_stop
    kinds = emu.motion.started
    assert [k for _, k in kinds] == ["pvt", "pvt"] and kinds[1][0] > t_dry + T  # restarted only once at rest
    t_s, q1 = data[:, 0], data[:, 1]
    stopped = np.interp(kinds[1][0], t_s, q1)
    overshoot = stopped - q[-1, 0]
    assert 0.5 * v * T - 2 * v * 1e-3 <= overshoot <= 0.5 * v * T + 2 * v * 1e-3  # v T / 2 past the last point
    dt_rec = np.diff(t_s)
    speed = np.diff(q1) / np.where(dt_rec > 0, dt_rec, np.inf)
    # No jump anywhere: the only speed above v is the servo making up its lag a1/w^2 of the first segment's
    # acceleration a1 = v / 0.05, which e = e0 (1 + w t) exp(-w t) does at most at e0 w / e.
    w = 2 * np.pi * robot.config.response.arm.bandwidth_hz
    assert speed.max() <= (v + (v / 0.05) / w**2 * w / np.e) * 1.02
    assert abs(q1[-1] - q2[-1, 0]) < 1e-6


def test_tags_between_pieces_come_without_stopping_the_arm(robot):
    """A QueueTag after the first piece is pushed when the arm passes that point; the motion does not stop there."""
    q, qd, dt = smooth_path()
    with Emulator(robot) as emu:
        client = TmListenClient("127.0.0.1", emu.tm_port)
        client.connect()
        client.send_script([PVT_ENTER, *pvt_point_lines(q[:20], qd[:20], dt[:20]), queue_tag_line(4)])
        client.send_script(pvt_point_lines(q[20:], qd[20:], dt[20:]) + [PVT_EXIT, queue_tag_line(5)])
        wait_tag(client, 4)
        t_tag = emu.now()
        assert 5 not in client.tags_reached
        wait_tag(client, 5)
        client.close()
    start = emu.motion.started[0][0]
    assert 20 * H <= t_tag - start <= 20 * H + 0.06
    assert [k for _, k in emu.motion.started] == ["pvt"] and not any("dry" in e for _, e in emu.events)


@pytest.mark.parametrize(
    ("scripts", "bad_line"),
    [
        ([["PVTPoint(1,0,0,0,0,0,0,0,0,0,0,0,0.05)"]], 1),  # no PVTEnter
        ([["PVTEnter(0)", "PVTPoint(1,0,0,0,0,0,0,0,0,0,0,0,0.05)"], ["PVTEnter(0)"]], 1),  # already open
        ([["PVTEnter(0)"], ['PTP("JPP",0,0,0,0,0,0,10,200,0,false)']], 1),  # PTP inside PVT mode
        ([["PVTEnter(0)"], ["StopAndClearBuffer(0)"], ["PVTPoint(1,0,0,0,0,0,0,0,0,0,0,0,0.05)"]], 1),  # stop closed it
        ([["PVTEnter(0)", "PVTExit()"], ["PVTExit()"]], 1),  # exit twice
    ],
    ids=["point-without-enter", "enter-twice", "ptp-in-pvt-mode", "stop-closes-pvt-mode", "exit-twice"],
)
def test_pvt_mode_rules(ideal_emulator, scripts, bad_line):
    """PVT mode spans packets: points need an open mode, only points/exit/tags/priority stops inside it."""
    client = TmListenClient("127.0.0.1", ideal_emulator.tm_port)
    client.connect()
    try:
        for lines in scripts[:-1]:
            assert client.send_script(lines).ok
        with pytest.raises(HardwareError, match=f"rejected \\(ERROR; line {bad_line}"):
            client.send_script(scripts[-1])
    finally:
        client.close()


def test_short_segment_in_a_piece_is_a_warning(ideal_emulator):
    """A streamed point with a segment under tm.min_segment_s is accepted with a warning on its line."""
    client = TmListenClient("127.0.0.1", ideal_emulator.tm_port)
    client.connect()
    try:
        assert client.send_script(["PVTEnter(0)", "PVTPoint(0.1,0,0,0,0,0,0,0,0,0,0,0,0.05)"]).lines == ()
        reply = client.send_script(["PVTPoint(0.2,0,0,0,0,0,0,0,0,0,0,0,0.05)", "PVTPoint(0.3,0,0,0,0,0,0,0,0,0,0,0,0.01)"])
        assert reply.ok and reply.lines == (2,)
    finally:
        client.close()


def test_queue_depth_counts_the_motion_ahead():
    """pvt_ahead_s is the rest of the running chain plus what is queued, and shrinks as the arm moves."""
    big = np.full(6, 10.0)
    mq = MotionQueue(np.zeros(6), -big, big, big)
    pts = np.linspace(0.01, 0.1, 10)[:, None] * np.ones(6)
    mq.push(PvtBlock(pts, np.zeros((10, 6)), np.full(10, 0.05), opens=True, closes=False))
    mq.advance(1.0)
    assert mq.pvt_ahead_s(1.0) == pytest.approx(0.5)
    mq.push(PvtBlock(pts + 0.1, np.zeros((10, 6)), np.full(10, 0.05), opens=False, closes=False))
    assert mq.pvt_ahead_s(1.2) == pytest.approx(0.8)  # appended to the running chain
    mq.advance(2.1)
    assert mq.pvt_ahead_s(2.1) == 0.0 and mq.pvt_mode  # ran dry at 2.0: still in PVT mode
    assert mq.events and mq.events[0][0] == pytest.approx(2.0) and mq.events[0][1].startswith("queue dry")
