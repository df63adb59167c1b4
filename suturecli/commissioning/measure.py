"""The measurements of `suture commission`, one function each, on a connected Probe.

Each leaves the arm at rest and the project back in its listen node. Times are wall-clock [s] on this PC,
from the moment a packet left it to the moment the controller's answer (a reply, an entry message, the
arm at rest on Modbus) arrived, so they include the link's latency, as `suture run` sees them.
"""

from __future__ import annotations

import time

from ..errors import HardwareError
from ..hardware.tm_script import queue_tag_line
from ..hardware.tm_state import DI_ERROR, DI_ESTOP
from .probe import KEEPALIVE_S, KEEPALIVE_TAG, ROLL_SPEED, SEGMENT_S, Probe, has_dip, rest_time

TIMEOUT_WAIT_S = 3.0  # a data timeout longer than this is reported as not found (null)
PACKET_SIZES = (1, 2, 3, 4, 6, 8, 12, 16)  # points per packet tried, fewest first
STOP_OPTIONS = (0, 1, 2)  # StopAndClearBuffer options: ClearCurrentPacket, ClearAndExitCurrent, ClearAllPacket


def status_block_read(probe: Probe) -> bool:
    """Whether one Modbus read of the discrete inputs 7201..7208 is answered (not a Modbus exception)."""
    return probe.modbus.accepts_discrete_read(DI_ERROR, DI_ESTOP - DI_ERROR + 1, probe.unit)


def data_timeout(probe: Probe) -> float | None:
    """Seconds of silence after a TMSCT packet until the node leaves (its entry message comes back when the
    flow loops into it again); None if it does not leave within TIMEOUT_WAIT_S (timeout off or longer)."""
    probe.in_node()
    entries = probe.listen.node_entries
    t_sent = time.monotonic()  # before the packet leaves: the timeout is never under-reported
    sid = probe.script([queue_tag_line(KEEPALIVE_TAG)])
    deadline = t_sent + TIMEOUT_WAIT_S
    while probe.listen.node_entries == entries:
        if time.monotonic() > deadline:
            return None
        probe.listen.poll(0.002)
    t_back = probe.listen.last_rx
    probe.listen.check_reply(sid, [])
    return round(t_back - t_sent, 4)


def tmsta_keeps_alive(probe: Probe, timeout_s: float | None) -> bool | None:
    """Whether TMSTA 00 queries alone (every KEEPALIVE_S) keep the node from timing out, over three data
    timeouts (at least 0.5 s); None without a data timeout to beat."""
    if timeout_s is None:
        return None
    probe.in_node()
    probe.script([queue_tag_line(KEEPALIVE_TAG)])
    entries = probe.listen.node_entries
    end = time.monotonic() + max(3.0 * timeout_s, 0.5)
    while time.monotonic() < end:
        try:
            alive = probe.listen.in_listen_mode()
        except HardwareError:
            alive = False
        if not alive or probe.listen.node_entries != entries:
            return False
        time.sleep(KEEPALIVE_S)
    return True


def _tag_done(probe: Probe, tag: int) -> bool:
    return tag in probe.listen.tags_reached or probe.listen.query_tag(tag) == "true"


def tag_push(probe: Probe) -> bool:
    """Whether a reached queue tag is pushed unasked (False: only a TMSTA 01 query says it is reached)."""
    probe.in_node()
    tag = probe.new_tag()
    scripts = probe.roll_packets([3], tag)
    t_sent = probe.send_all(scripts)
    probe.watch(t_sent + 3 * SEGMENT_S + 0.5)
    if tag in probe.listen.tags_reached:
        return True
    if probe.listen.query_tag(tag) == "true":
        return False
    raise HardwareError(f"TM listen node {probe.listen.endpoint}: queue tag {tag} not reached 0.5 s after its motion")


def _rolls_through(probe: Probe, size: int) -> bool:
    """One roll in two packets of `size` points: whether joint 6's speed showed no stop between them."""
    probe.in_node()
    t_sent = probe.send_all(probe.roll_packets([size, size], probe.new_tag()))
    samples = probe.watch(t_sent + 2 * size * SEGMENT_S + 0.6)  # to the end: a dip may touch rest
    if not any(abs(s.v6) >= 0.3 * ROLL_SPEED for s in samples):
        raise HardwareError(f"TM Modbus {probe.modbus.endpoint}: joint 6 did not move on a {size}-point PVT "
                            f"packet (register 7913 reads its speed)")
    return not has_dip(samples)


def min_points_per_packet(probe: Probe) -> int | None:
    """The fewest PVT points per packet that the arm rolls through from one packet into the next without
    coming to rest (two packets of that size); None if even PACKET_SIZES[-1] points stop between packets.

    A size counts only if two rolls in a row show no stop: on a loaded PC sparse Modbus samples can miss a
    stop, never invent one, so a single smooth roll is not proof.
    """
    for size in PACKET_SIZES:
        if _rolls_through(probe, size) and _rolls_through(probe, size):
            return size
    return None


def stop_probe(probe: Probe) -> tuple[int | None, float | None]:
    """(the first StopAndClearBuffer option that clears every queued packet, the first stop's reply time).

    A 2 s roll goes out in two packets; 0.3 s in, the stop. The option cleared every packet if, over the
    next 1.2 s, joint 6 travels less than 0.4 s of the roll would take it (a stop, however slow, goes less
    far); otherwise the second packet ran on, and the next option is tried.
    """
    reply_s = None
    for option in STOP_OPTIONS:
        probe.in_node()
        t_sent = probe.send_all(probe.roll_packets([10, 10], probe.new_tag()))
        probe.watch(t_sent + 0.3)
        q_stop = probe.sample().q6
        t_stop = time.monotonic()
        sid = probe.script([f"StopAndClearBuffer({option})"])
        answer, t_answer = None, t_stop
        while answer is None or time.monotonic() < t_stop + 1.2:
            probe.watch(time.monotonic() + 0.005)
            if answer is None:
                answer, t_answer = probe.reply(sid), time.monotonic()
                if answer is None and t_answer > t_stop + 5.0:
                    raise HardwareError(f"TM listen node {probe.listen.endpoint}: no reply to "
                                        f"StopAndClearBuffer({option}) within 5 s")
        if answer and reply_s is None:
            reply_s = round(t_answer - t_stop, 4)
        ran_on = abs(probe.sample().q6 - q_stop) > 0.4 * ROLL_SPEED
        if ran_on:
            probe.watch(time.monotonic() + 20 * SEGMENT_S + 0.5, stop_at_rest=True)  # let the rest of it end
        elif answer:
            return option, reply_s
    return None, reply_s


def stale_tags(probe: Probe, option: int | None) -> bool:
    """Whether, after a stop, the stopped motion's end tag is reported done once the next motion arrives."""
    probe.in_node()
    stale = probe.new_tag()
    t_sent = probe.send_all(probe.roll_packets([20], stale))
    probe.watch(t_sent + 0.3)
    if abs(probe.sample().v6) < 0.3 * ROLL_SPEED:
        raise HardwareError(f"TM Modbus {probe.modbus.endpoint}: joint 6 not rolling 0.3 s into a 2 s roll")
    probe.script([f"StopAndClearBuffer({0 if option is None else option})"])
    probe.watch(time.monotonic() + 0.3)
    if _tag_done(probe, stale):
        raise HardwareError(f"TM listen node {probe.listen.endpoint}: queue tag {stale} reported done although "
                            f"its motion was stopped before its end")
    probe.in_node()
    nxt = probe.new_tag()
    t_sent = probe.send_all(probe.roll_packets([6], nxt))
    probe.watch(t_sent + 0.15)  # well before the new motion's end
    found = _tag_done(probe, stale)
    probe.watch(t_sent + 6 * SEGMENT_S + 0.5, stop_at_rest=True)
    return found


def node_exit(probe: Probe, timeout_s: float | None) -> tuple[bool | None, float | None]:
    """(whether the node's data timeout stops queued motion, seconds from the last packet to the arm at rest).

    One packet holds a roll that lasts 1.2 s past the data timeout; then nothing is sent. None, None without
    a data timeout.
    """
    if timeout_s is None:
        return None, None
    probe.in_node()
    n = round((timeout_s + 1.2) / SEGMENT_S)
    duration = n * SEGMENT_S
    t_sent = probe.send_all(probe.roll_packets([n], probe.new_tag()))
    samples = probe.watch(t_sent + duration + 1.0, keep_alive=False, stop_at_rest=True)
    rest = rest_time(samples)
    if rest is None:
        raise HardwareError(f"TM Modbus {probe.modbus.endpoint}: joint 6 not at rest 1 s after its motion's end")
    stopped = rest < t_sent + duration - 0.3
    probe.in_node(timeout_s + 3.0)
    return stopped, round(rest - t_sent, 4)
