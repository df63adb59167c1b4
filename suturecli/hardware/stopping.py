"""Stopping the robot (docs/hardware.md "The stop"): stop scripts at once, servos held, the arm's rest judged
over Modbus; the TMflow project is stopped (coil 7105) only when the arm still moves.

A reply to a stop may come late (its latency is not documented) while the stop itself acts at once, so
the reply is not what decides: the arm's joints read over Modbus are. Stopping the project cannot be
undone from the PC (`--recover` needs the listen node), so it is the last resort: when the arm still moves
`tm.stop_reply_timeout_s` after the stop went out, or at once when the controller refused every stop script.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator

import numpy as np

from ..errors import HardwareError
from .commissioning import CommissionedSettings
from .links import Links
from .servo import ServoClient
from .tm_listen import ListenNodeLeft, TmListenClient
from .tm_script import PVT_EXIT, STOP_PRIORITY, STOP_QUEUED, stop_clear_line
from .tm_state import TmStateClient

REST_WINDOW_S = 0.03  # the arm's joints judged over this long
REST_RAD_S = 2e-3  # every joint slower than this over the window: at rest (a servo's settling tail, encoder noise)
READ_PERIOD_S = 0.005
FRESH_TIMEOUT_S = 0.3  # a connection opened during a stop: the stop cannot wait longer on it


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Ignore SIGINT/SIGTERM while stopping: a second Ctrl-C must not cut the stop short."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)}
    try:
        yield
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


def stop_scripts(settings: CommissionedSettings) -> list[str]:
    """The stop scripts, in order: the commissioned option that clears every packet, or (not known) the
    priority form, which acts at once, then the plain form the vendor's driver aborts a trajectory with."""
    if settings.stop_clear_all_option is not None:
        return [stop_clear_line(settings.stop_clear_all_option)]
    return [STOP_PRIORITY, STOP_QUEUED]


def emergency_stop(links: Links, settings: CommissionedSettings, reply_timeout_s: float,
                   pvt_open: bool = False) -> list[str]:
    """Stop the arm and hold the servos by every path needed; return what was done (never raises).

    A connection that is gone (a dropped link, not a refusal) is tried once more on a new socket before the
    deadline counts against it: the listen node may still take the stop, and the coil cannot be undone.
    """
    scripts = stop_scripts(settings)
    t0 = time.monotonic()
    stops = _Stops(links.listen, scripts)
    held = _hold_servos(links)
    rest, answers, notes = _await_rest(links, stops, t0, t0 + reply_timeout_s)
    notes += [f"{s}: {a}" for s, a in zip(scripts, answers)]
    if rest is not None:
        notes.append(f"arm at rest {rest * 1e3:.0f} ms after the stop (Modbus joints)")
    elif "ok" in answers and not _modbus_alive(links):
        notes.append("arm motion unreadable (Modbus): the stop's reply is taken")
        rest = 0.0
    if rest is None:
        notes.append(f"arm still moving {time.monotonic() - t0:.2f} s after the stop" if _modbus_alive(links)
                     else "arm motion unreadable and no stop accepted")
        notes.append(_coil_stop(links))  # the sure stop first: the arm is already moving past its deadline
        notes += _stop_on_fresh_socket(links, scripts)
    elif pvt_open and stops.listen is not None:
        # PVT mode may survive the stop; the next run (`--recover`) must find the node out of it.
        notes.append(f"{PVT_EXIT}: {stops.listen.send_stop(0.05, PVT_EXIT)}")
    stops.close()
    notes.append(held)
    return notes


class _Stops:
    """The stop scripts in flight on one listen connection: the run's, or a new one once that is lost."""

    def __init__(self, listen: TmListenClient | None, scripts: list[str]) -> None:
        self.scripts, self.listen, self.fresh = scripts, listen, False
        self.sids = [listen.start_stop(s) if listen is not None else None for s in scripts]
        self.answers = ["none" if sid is None else "pending" for sid in self.sids]

    def collect(self) -> None:
        if self.listen is None or "pending" not in self.answers:
            return
        try:
            self.listen.poll(0.0)
        except ListenNodeLeft:  # CPERR F1: the node takes no script at all
            self.answers = ["refused" if a == "pending" else a for a in self.answers]
            return
        except HardwareError:  # the connection is gone: nothing pending will be answered on it
            self.answers = ["none" if a == "pending" else a for a in self.answers]
            return
        for i, sid in enumerate(self.sids):
            if self.answers[i] == "pending":
                reply = self.listen.await_stop(sid, 0.0)
                self.answers[i] = "pending" if reply == "none" else reply

    def lost(self) -> bool:
        """Every stop unanswered because the connection went (not refused), and no new one tried yet."""
        return not self.fresh and all(a == "none" for a in self.answers)

    def renew(self, links: Links) -> str:
        """Send the stops again on a new connection to the listen node (once)."""
        self.fresh = True
        try:
            fresh = _fresh_listen(links)
        except HardwareError as exc:
            return f"new listen connection failed: {exc}"
        self.listen = fresh
        self.sids = [fresh.start_stop(s) for s in self.scripts]
        self.answers = ["none" if sid is None else "pending" for sid in self.sids]
        return "the run's listen connection was lost: the stop sent again on a new one"

    def close(self) -> None:
        if self.fresh and self.listen is not None:
            self.listen.close()

    def final(self) -> list[str]:
        return [a if a != "pending" else "none" for a in self.answers]


def _await_rest(links: Links, stops: _Stops, t_stop: float,
                deadline: float) -> tuple[float | None, list[str], list[str]]:
    """Read the arm's joints until they rest (every joint slower than REST_RAD_S over REST_WINDOW_S) or the
    deadline, or until every stop script was refused while the arm moves; collect the stop replies meanwhile.
    Returns (seconds from t_stop to the start of the resting window, None if not at rest), the answers
    ('ok', 'error', 'refused', 'none') and notes on links renewed."""
    notes: list[str] = []
    reads: list[tuple[float, np.ndarray]] = []  # (time, q1..q6 [rad]) of every read
    moving, state_renewed = False, False
    while True:
        stops.collect()
        if stops.lost():
            notes.append(stops.renew(links))
            continue
        now = time.monotonic()
        q = _read_joints(links)
        if q is None and not state_renewed:  # the Modbus link may be gone, not the robot: one new connection
            state_renewed = True
            notes.append(_renew_state(links))
            q = _read_joints(links)
        if q is not None:
            reads.append((now, q))
            old = [(t, v) for t, v in reads if now - t >= REST_WINDOW_S]
            if old:
                t_old, q_old = old[-1]
                speed = float(np.max(np.abs(q - q_old))) / (now - t_old)
                if speed < REST_RAD_S:
                    return t_old - t_stop, stops.final(), notes
                moving = True
        refused = all(a in ("error", "refused", "none") for a in stops.answers)
        # Refused everywhere and seen moving (or unreadable): nothing will stop it but the coil; do not wait.
        if now >= deadline or (refused and (moving or q is None)):
            return None, stops.final(), notes
        time.sleep(READ_PERIOD_S)


def _read_joints(links: Links) -> np.ndarray | None:
    try:
        return links.state.read_joints_rad() if links.state is not None else None
    except HardwareError:
        return None


def _renew_state(links: Links) -> str:
    """Replace the run's TM Modbus link by a new connection (the old one failed a read)."""
    try:
        fresh = _fresh_state(links)
    except HardwareError as exc:
        return f"new TM Modbus connection failed: {exc}"
    if links.state is not None:
        links.state.close()
    links.state = fresh
    return "the run's TM Modbus link failed a read: a new connection reads the arm"


def _modbus_alive(links: Links) -> bool:
    try:
        return links.state is not None and links.state.read_joint_registers() is not None
    except HardwareError:
        return False


def _fresh_listen(links: Links) -> TmListenClient:
    """A new connection to the listen node, unchecked (a stop goes out whatever the node's state)."""
    fresh = TmListenClient(links.ep.host, links.ep.tm_port, timeout_s=FRESH_TIMEOUT_S)
    fresh.connect(check_listen=False)
    return fresh


def _fresh_state(links: Links) -> TmStateClient:
    """A new TM Modbus connection (the run's failed)."""
    fresh = TmStateClient(links.ep.host, links.ep.modbus_port, unit=links.tm_unit, timeout_s=FRESH_TIMEOUT_S)
    fresh.connect()
    return fresh


def _stop_on_fresh_socket(links: Links, scripts: list[str]) -> list[str]:
    fresh: TmListenClient | None = None
    try:
        fresh = _fresh_listen(links)
        return [f"{s} on a new connection: {fresh.send_stop(0.05, s)}" for s in scripts]
    except HardwareError as exc:
        return [f"new listen connection failed: {exc}"]
    finally:
        if fresh is not None:
            fresh.close()


def _coil_stop(links: Links) -> str:
    """Write the TM's stop coil on the run's Modbus link, or on a new one if that link is dead."""
    err = "no Modbus link"
    for fresh in (False, True):
        client = links.state
        try:
            if fresh or client is None:
                client = None  # a failed connect must not leave `finally` closing the run's own link
                client = _fresh_state(links)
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
