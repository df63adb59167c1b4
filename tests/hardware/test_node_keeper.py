"""The listen node fed and watched where the run's thread blocks (connect, checks, prompt, stop): against the
emulator on 127.0.0.1 with its data timeout on (0.1 s, wall time at speed 1)."""

from __future__ import annotations

import time

import pytest

from suturecli.hardware.node_keeper import KeeperBreach, NodeKeeper
from suturecli.hardware.tm_listen import TmListenClient
from suturecli.hardware.tm_state import TmStateClient

TIMEOUT_S = 0.1
BOUND_S = 0.2  # issue 20: every phase sees the event within 0.2 s


@pytest.fixture()
def live(robot):
    """An emulator with the robot file's 0.1 s data timeout, a listen client, its Modbus state and a keeper."""
    from suturecli.emulator.server import Emulator

    emu = Emulator(robot, speed=1.0, listen_data_timeout_s=TIMEOUT_S)
    emu.start()
    listen = TmListenClient("127.0.0.1", emu.tm_port)
    listen.connect()
    keeper = NodeKeeper(listen, tmsta_counts=False, silence_s=0.1)
    keeper.state = TmStateClient("127.0.0.1", emu.modbus_port)
    keeper.state.connect()
    keeper.start()
    try:
        yield emu, listen, keeper
    finally:
        keeper.close()
        keeper.state.close()
        listen.close()
        emu.stop()


def _left(emu) -> list[float]:
    return [t for t, e in emu.events if e.startswith("listen node left")]


def test_feeding_keeps_the_node_in_while_the_run_thread_is_busy(live):
    """1 s with the run's thread doing something else: the node's 0.1 s data timeout never fires; suspended for a
    supervised loop that stalled (it never fed the node, so it holds no lease) it fires: the dead man."""
    emu, listen, keeper = live
    with keeper.feeding():
        time.sleep(1.0)
    assert _left(emu) == [] and listen.packets_sent >= 1.0 / 0.02 * 0.8
    with keeper.feeding(), keeper.suspended():
        time.sleep(0.4)
    assert len(_left(emu)) == 1


def _blocked_until_breach(keeper, trigger, emu) -> tuple[str, float]:
    """Block the run's thread in a sleep (as in the prompt) while `trigger(emu)` fires after 0.3 s; return the
    breach's cause and the seconds from the trigger to the KeeperBreach."""
    with pytest.raises(KeeperBreach), keeper.watching():
        time.sleep(0.3)
        t_event = time.monotonic()
        trigger(emu)
        time.sleep(5.0)  # interrupted by the keeper
    return keeper.breach.cause, time.monotonic() - t_event


def _estop(emu):
    with emu._lock:
        emu.table.estop = emu.table.error = True


@pytest.mark.parametrize(
    ("trigger", "cause"),
    [
        (lambda emu: emu.set_listen(False), "project_stopped"),  # the node left (TMSTA 00 false)
        (lambda emu: (emu.set_listen(False), emu.set_listen(True)), "project_stopped"),  # left and entered again
        (_estop, "estop"),
        (lambda emu: emu.inject_error(0x1001), "robot_error"),
    ],
    ids=["exit", "re-entry", "estop", "robot-error"],
)
def test_a_blocked_run_thread_is_interrupted_within_0_2_s(live, trigger, cause):
    """While the run's thread blocks, the node's exit or re-entry, an E-stop or a robot error interrupts it with
    the cause named, within 0.2 s."""
    emu, _, keeper = live
    got, latency = _blocked_until_breach(keeper, trigger, emu)
    assert got == cause
    assert latency <= BOUND_S


def test_a_silent_node_is_a_link_breach():
    """A robot that answers nothing (a server that accepts and never speaks) for more than the silence bound is
    cause `link`, named as silence."""
    import socket

    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        listen = TmListenClient("127.0.0.1", server.getsockname()[1])
        listen.connect(check_listen=False)
        keeper = NodeKeeper(listen, tmsta_counts=False, silence_s=0.1)
        keeper.start()
        t0 = time.monotonic()
        try:
            with pytest.raises(KeeperBreach), keeper.watching():
                time.sleep(5.0)
        finally:
            keeper.close()
            listen.close()
    assert keeper.breach.cause == "link" and "silent" in keeper.breach.detail
    assert time.monotonic() - t0 <= 0.1 + BOUND_S


def _entry_breach(listen, entries, tmsta_counts=False):
    """node_breach polled until the node's entry message is in (at most 2 s)."""
    from suturecli.hardware.node_keeper import node_breach

    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        breach = node_breach(listen, entries, 10.0, tmsta_counts)
        if breach is not None:
            return breach
        time.sleep(0.01)
    raise AssertionError("no breach within 2 s")


def test_a_re_entry_after_this_pc_went_silent_is_named_its_stall(live):
    """The node's data timeout fired because this PC sent nothing for 0.4 s (the keeper suspended, as a stalled
    loop leaves it): the re-entry names the stall and its length."""
    emu, listen, keeper = live
    with keeper.feeding():
        time.sleep(0.1)
    entries = listen.node_entries
    with keeper.feeding(), keeper.suspended():
        time.sleep(0.4)
    emu.set_listen(True)  # the flow goes back into the node after its data timeout
    breach = _entry_breach(listen, entries)
    assert breach.cause == "project_stopped"
    assert "the control PC stalled" in breach.detail and "re-entered" in breach.detail
    gap_ms = int(breach.detail.split("no data for ")[1].split(" ms")[0])
    assert 350 <= gap_ms <= 2000


def test_a_re_entry_while_this_pc_fed_the_node_is_not_called_a_stall(live):
    """Left and entered again while the keeper fed the node every 20 ms: not this PC's stall."""
    emu, listen, keeper = live
    with keeper.feeding():
        time.sleep(0.1)
        entries = listen.node_entries
        emu.set_listen(False)
        emu.set_listen(True)
        breach = _entry_breach(listen, entries)
    assert breach.cause == "project_stopped" and "its data timeout?" in breach.detail
    assert "stalled" not in breach.detail
