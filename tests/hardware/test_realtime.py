"""The control loop's real-time scheduling: granted or named, and always given back."""

from __future__ import annotations

import os

import pytest

from suturecli.hardware.realtime import realtime_priority

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="no POSIX scheduling on this OS")


def test_fifo_is_granted_or_its_refusal_named_and_the_policy_restored():
    """Inside the block the loop runs SCHED_FIFO at the priority asked, or the line says it was refused; after it, as before."""
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    with realtime_priority(10) as line:
        inside = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    if inside == (os.SCHED_FIFO, 10):
        assert line == "control loop: SCHED_FIFO priority 10"
    else:
        assert inside == before and "SCHED_FIFO 10 refused" in line


def test_priority_zero_asks_for_nothing():
    """run.realtime_priority 0 leaves the scheduling alone and says so."""
    before = os.sched_getscheduler(0)
    with realtime_priority(0) as line:
        assert os.sched_getscheduler(0) == before
    assert line == "control loop: normal priority (run.realtime_priority 0)"


def test_the_emulator_serves_under_fifo_above_the_control_loop_or_says_why_not(robot):
    """The emulator's serving thread (the controller's own CPU) asks for SCHED_FIFO above the control loop's 80."""
    from suturecli.emulator.server import REALTIME_PRIORITY, Emulator
    from suturecli.spec.task import Run

    assert REALTIME_PRIORITY > Run.model_fields["realtime_priority"].default
    with Emulator(robot, arm="ideal") as emu:
        tid = emu._thread.native_id
        inside = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
    if emu.scheduling == f"emulator: SCHED_FIFO priority {REALTIME_PRIORITY}":
        assert inside == (os.SCHED_FIFO, REALTIME_PRIORITY)
    else:
        assert f"SCHED_FIFO {REALTIME_PRIORITY} refused" in emu.scheduling and inside[0] != os.SCHED_FIFO
    with Emulator(robot, arm="ideal", realtime_priority=0) as emu:
        assert os.sched_getscheduler(emu._thread.native_id) != os.SCHED_FIFO
    assert emu.scheduling == "emulator: normal priority (realtime_priority 0)"


def test_the_collector_is_paused_in_the_block_and_its_garbage_collected_after():
    """collector_paused: the heap frozen out of collections and automatic collection off inside; after it
    collection is on again and the block's reference cycles are gone."""
    import gc
    import weakref

    from suturecli.hardware.realtime import collector_paused

    class Node:
        pass

    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        a, b = Node(), Node()
        a.other, b.other = b, a  # a cycle only the collector frees
        gone = weakref.ref(a)
        del a, b
        assert gone() is not None  # no collection inside the block
    assert gc.isenabled() and gone() is None
