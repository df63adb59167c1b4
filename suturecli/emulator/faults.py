"""Faults the emulator can inject (`suture emulate --fault KIND@SECONDS`), timed from the first motion."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ..errors import TaskError
from .modbus_devices import TmTable
from .motion_queue import ERR_ESTOP

FAULT_KINDS = ("estop", "drop", "stall", "servo", "garble")
STICK = "stick"  # stick:J@S[:D]: joint J (1..8) stops following its command (for D s), feedback stays live
ALL_KINDS = (*FAULT_KINDS, f"{STICK}:J")


class Fault(NamedTuple):
    """A fault to inject `at_s` emulator seconds after the first motion starts (`joint`: 1..8, for stick;
    `duration_s`: a stick lets go this long after it fired, None: never)."""

    kind: str
    at_s: float
    joint: int | None = None
    duration_s: float | None = None


def _seconds(value: str, text: str, what: str) -> float:
    try:
        v = float(value)
    except ValueError:
        raise TaskError(f"--fault: {value!r} in {text!r} is not a number of seconds") from None
    if not v >= 0.0:
        raise TaskError(f"--fault: {what} {value!r} must be >= 0 s")
    return v


def parse_fault(text: str) -> Fault:
    """Parse `KIND@SECONDS`, e.g. `estop@2.5`, `stick:2@3` or `stick:2@3:0.5` (stuck for 0.5 s); a bad one is a
    TaskError naming the text."""
    kind, sep, at = text.partition("@")
    at, colon_d, dur = at.partition(":")
    if colon_d and not kind.startswith(f"{STICK}:"):
        raise TaskError(f"--fault: {text!r}: only stick:J@SECONDS:DURATION takes a duration")
    name, colon, joint_text = kind.partition(":")
    if not sep or (name not in FAULT_KINDS and name != STICK) or (name in FAULT_KINDS and colon):
        raise TaskError(f"--fault: {text!r} must be KIND@SECONDS with KIND one of {', '.join(ALL_KINDS)}")
    joint = None
    if name == STICK:
        if not joint_text.isdigit() or not 1 <= int(joint_text) <= 8:
            raise TaskError(f"--fault: joint {joint_text!r} in {text!r} must be a joint number 1..8 (stick:J@SECONDS)")
        joint = int(joint_text)
    at_s = _seconds(at, text, "time")
    duration = _seconds(dur, text, "duration") if colon_d else None
    return Fault(name, at_s, joint, duration)


def apply_fault(ctrl: Any, fault: Fault) -> None:
    """What `fault` does to an `EmulatedController` (under its lock), at the moment it fires."""
    if fault.kind == "estop":  # the E-stop chain: project stopped, controller in error, node gone
        ctrl.table.estop = True
        ctrl.table.project_running = False
        ctrl.listen_mode = ctrl._reenter = False
        ctrl.motion.fault(ERR_ESTOP)
        ctrl._refresh_table()
    elif fault.kind == "drop":  # every connection closed by the robot side
        ctrl._drop_all()
    elif fault.kind == "stall":  # the state tables freeze while the arm goes on
        ctrl._refresh_table()
        ctrl._frozen = TmTable(**{k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(ctrl.table).items()})
        ctrl._frozen_counts = [int(c) for c in ctrl._disc_counts()]
    elif fault.kind == "servo":  # every disc drive in fault
        for d in ctrl.drives:
            d.fault = True
    elif fault.kind == "garble":  # listen-node replies with bad checksums
        ctrl.garble = True
    elif fault.kind == STICK:  # joint J stops following its command; its feedback stays live (it stays put)
        joint = int(fault.joint)
        if joint <= 6:
            ctrl.arm.stick(joint - 1)
        else:
            ctrl._wrist_stuck[joint - 6] = ctrl._wrist_joints(raw=True)[joint - 6]


def fire_due_faults(ctrl: Any, t: float) -> None:
    """Fire the controller's faults that are due at emulator time t (timed from its first motion), once each."""
    for i, at in list(ctrl._fired.items()):  # a stick for D seconds lets go D after it fired
        f = ctrl.faults[i]
        if f.duration_s is not None and t >= at + f.duration_s and release_fault(ctrl, f):
            ctrl.events.append((t, f"release {f.kind} joint {f.joint}"))
    start = ctrl.motion.moving_since
    if start is None:
        return
    for i, f in enumerate(ctrl.faults):
        if i in ctrl._fired or t < start + f.at_s:
            continue
        ctrl._fired[i] = t
        ctrl.events.append((t, f"fault {f.kind}" + (f" joint {f.joint}" if f.joint else "")))
        apply_fault(ctrl, f)


def release_fault(ctrl: Any, fault: Fault) -> bool:
    """Let a stuck joint follow its command again (False if it was already free)."""
    if fault.kind != STICK or fault.joint is None:
        return False
    if fault.joint <= 6:
        if math.isnan(ctrl.arm.stuck_at[fault.joint - 1]):
            return False
        ctrl.arm.stuck_at[fault.joint - 1] = np.nan
        return True
    if math.isnan(ctrl._wrist_stuck[fault.joint - 6]):
        return False
    ctrl._wrist_stuck[fault.joint - 6] = np.nan
    return True


def operator_reset(ctrl: Any) -> None:
    """What the operator does after a stop before a recovery: release the E-stop, clear the controller's error,
    reset the drives, restart the project into its listen node; frozen tables and garbling end (a stuck joint
    stays stuck until its duration ends). Call with the emulator running; takes its lock."""
    with ctrl._lock:
        ctrl.table.estop = False
        ctrl.table.project_running = True
        ctrl.motion.error_code = 0
        ctrl._frozen = ctrl._frozen_counts = None
        ctrl.garble = False
        for d in ctrl.drives:
            d.fault = False
        ctrl._refresh_table()
        if not ctrl.listen_mode:
            ctrl._enter_node(ctrl._sim_t)
    ctrl._flush_posts()
