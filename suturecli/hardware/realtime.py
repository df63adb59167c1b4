"""Real-time scheduling for the control loop while it drives the robot.

The wrist's drives take position targets only, so every stall of the control PC's loop is a stall of the
wrist while the arm plays its queued PVT points: at 1 rad/s of wrist speed a 30 ms stall puts the needle
tip about 0.3 mm off. Robot drivers of the field ask the OS for a fixed-priority real-time class for
their control loop for this reason (libfranka's RealtimeConfig, ros2_control's realtime tools); this
does the same with SCHED_FIFO and says plainly when the OS refuses (no CAP_SYS_NICE or RLIMIT_RTPRIO).

A real-time class does not help against the interpreter's own pauses: CPython's cyclic garbage collector
walks every tracked object of the heap in a full collection, and a `suture run` process holds ~75 000 of
them after importing Pinocchio and planning (a full collection took 170-225 ms here, more than the drives'
0.1 s watchdog). The samples a run keeps make such collections come back every few thousand cycles.
`collector_paused` takes them out of the loop: the heap is collected and frozen before it, and automatic
collection is off while it runs (the loop's own garbage goes by reference counting; what cycles it makes
are collected when it ends).
"""

from __future__ import annotations

import contextlib
import gc
import os
from collections.abc import Iterator


@contextlib.contextmanager
def realtime_priority(priority: int, who: str = "control loop", setting: str = "run.realtime_priority",
                      stalls: str = "stalls of this PC delay the wrist") -> Iterator[str]:
    """Run the block under SCHED_FIFO at `priority` (1..99; 0 = do not ask); yield one line saying what holds.

    `who` names what runs real-time in that line, `setting` where a 0 came from, `stalls` what a refusal costs.
    On Linux the policy is the calling thread's (threads it starts inherit it); the previous policy is restored
    afterwards, so figures and files are written at normal priority.
    """
    if priority <= 0:
        yield f"{who}: normal priority ({setting} 0)"
        return
    if not hasattr(os, "sched_setscheduler"):
        yield f"{who}: normal priority (this OS has no SCHED_FIFO)"
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        yield f"{who}: normal priority (SCHED_FIFO {priority} refused: {exc.strerror}); {stalls}"
        return
    try:
        yield f"{who}: SCHED_FIFO priority {priority}"
    finally:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, policy, param)


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Run the block with no cyclic garbage collection: the heap so far collected and frozen out of later
    collections, automatic collection off until the block ends (then a collection of what it left)."""
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()  # survivors move to the permanent generation: later collections never walk them
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
        gc.collect()
