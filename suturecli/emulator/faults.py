"""Faults the emulator can inject (`suture emulate --fault KIND@SECONDS`), timed from the first motion."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..errors import TaskError
from .modbus_devices import TmTable
from .motion_queue import ERR_ESTOP

FAULT_KINDS = ("estop", "drop", "stall", "servo", "garble")
STICK = "stick"  # stick:J@S: joint J (1..8) stops following its command, feedback stays live
ALL_KINDS = (*FAULT_KINDS, f"{STICK}:J")


class Fault(NamedTuple):
    """A fault to inject `at_s` emulator seconds after the first motion starts (`joint`: 1..8, for stick)."""

    kind: str
    at_s: float
    joint: int | None = None


def parse_fault(text: str) -> Fault:
    """Parse `KIND@SECONDS`, e.g. `estop@2.5` or `stick:2@3`; a bad one is a TaskError naming the text."""
    kind, sep, at = text.partition("@")
    name, colon, joint_text = kind.partition(":")
    if not sep or (name not in FAULT_KINDS and name != STICK) or (name in FAULT_KINDS and colon):
        raise TaskError(f"--fault: {text!r} must be KIND@SECONDS with KIND one of {', '.join(ALL_KINDS)}")
    joint = None
    if name == STICK:
        if not joint_text.isdigit() or not 1 <= int(joint_text) <= 8:
            raise TaskError(f"--fault: joint {joint_text!r} in {text!r} must be a joint number 1..8 (stick:J@SECONDS)")
        joint = int(joint_text)
    try:
        at_s = float(at)
    except ValueError:
        raise TaskError(f"--fault: {at!r} in {text!r} is not a number of seconds") from None
    if not at_s >= 0.0:
        raise TaskError(f"--fault: time {at!r} must be >= 0 s")
    return Fault(name, at_s, joint)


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
    start = ctrl.motion.moving_since
    if start is None:
        return
    for i, f in enumerate(ctrl.faults):
        if i in ctrl._fired or t < start + f.at_s:
            continue
        ctrl._fired.add(i)
        ctrl.events.append((t, f"fault {f.kind}" + (f" joint {f.joint}" if f.joint else "")))
        apply_fault(ctrl, f)
