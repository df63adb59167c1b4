"""Stopping the robot: priority stop, a fresh socket, the Modbus stop coil; servos held meanwhile."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from ..errors import HardwareError
from .links import Links
from .servo import ServoClient
from .tm_listen import TmListenClient
from .tm_script import STOP_QUEUED
from .tm_state import TmStateClient


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Ignore SIGINT/SIGTERM while stopping: a second Ctrl-C must not cut the stop short."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


def emergency_stop(links: Links) -> list[str]:
    """Stop the arm and hold the servos by every path available; return what worked (never raises)."""
    # The arm's stop goes out first, the servos hold while it travels, then the reply is checked.
    sid = links.listen.start_stop() if links.listen is not None else None
    held = _hold_servos(links)
    answer = links.listen.await_stop(sid, 0.05) if links.listen is not None else "none"
    notes = [f"StopAndClearBuffer(0): {answer}"]
    if answer != "ok":
        fresh = TmListenClient(links.ep.host, links.ep.tm_port, timeout_s=0.3)
        try:
            fresh.connect(check_listen=False)
            answer = fresh.send_stop(0.05)
            notes.append(f"StopAndClearBuffer(0) on a new connection: {answer}")
            if answer == "error":  # an older TMflow without the priority form
                fresh.send_script([STOP_QUEUED], wait=False)
                notes.append("StopAndClearBuffer() sent")
        except HardwareError as exc:
            notes.append(f"new listen connection failed: {exc}")
        finally:
            fresh.close()
    if answer != "ok":
        notes.append(_coil_stop(links))
    notes.append(held)
    return notes


def _coil_stop(links: Links) -> str:
    """Write the TM's stop coil on the run's Modbus link, or on a new one if that link is dead."""
    err = "no Modbus link"
    for fresh in (False, True):
        client = links.state
        try:
            if fresh or client is None:
                client = TmStateClient(links.ep.host, links.ep.modbus_port, unit=links.tm_unit, timeout_s=0.3)
                client.connect()
            client.stop_project()
            return "Modbus stop coil 7105 written"
        except HardwareError as exc:
            err = str(exc)
        finally:
            if fresh and client is not None:
                client.close()
    return f"Modbus stop coil failed: {err}"


def _hold_servos(links: Links) -> str:
    """Hold every disc (enable := 0) on the run's servo link, or on a new one if that link is dead."""
    err = "no servo link"
    for attempt in range(2):
        try:
            if attempt == 1 or links.servo is None:
                if links.servo is not None:
                    links.servo.close()
                links.servo = None
                links.servo = ServoClient.open(links.ep.servo, links.servo_cfg)
            links.servo.hold()
            return "servos held"
        except HardwareError as exc:
            err = str(exc)
    return f"servo hold failed: {err}"
