"""Shared fixtures; the terminal width is pinned so rich output is stable in CLI tests.

Tests marked `realtime` (a whole `suture run` against the emulator, judged on wall-clock timing) run one at a
time in their collection order, after every other test: with pytest-xdist (`-n auto --dist loadgroup
--no-loadscope-reorder`, pyproject.toml) the other tests are shared by every worker, and the realtime tests are
one group, handed out last (collection order, which puts them last) to one worker, whose first realtime test
waits until the other workers are idle (`_wait_for_the_other_workers`).
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

import pytest

os.environ.setdefault("COLUMNS", "120")
os.environ.setdefault("MPLBACKEND", "Agg")


# What the project itself says when the PC it runs on stalled: the drives' watchdog ran out on a PC that sent nothing
# for 0.1 s, a Modbus answer did not come within 0.1 s, the listen node went silent, an accuracy miss with a loop
# gap over 50 ms (workflows/run_job.py). The real control PC runs the loop alone under SCHED_FIFO; a shared CI
# machine sometimes does not give it that. A realtime test that fails with one of these is run again, at most
# STALL_RERUNS times (pytest-rerunfailures; shown as R in the progress and counted in the summary line); any
# other failure, and the same stall every time, fails.
STALL_SIGNS = [r"servo watchdog holds", r"control PC stalled", r"this PC stalled", r"No response received",
               r"listen node silent"]
STALL_RERUNS = 3


REALTIME_GROUP = "realtime"  # the xdist_group of every realtime test: one work unit, so one worker, in order


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(config, items):
    """Move the realtime tests behind all others (a stable sort: each group keeps its collection order) and into
    one xdist group (one worker runs them, handed out last); let a realtime test that failed on a stall of this
    machine run again (STALL_SIGNS)."""
    items.sort(key=lambda item: item.get_closest_marker("realtime") is not None)
    for item in items:
        if item.get_closest_marker("realtime") is None:
            continue
        item.add_marker(pytest.mark.xdist_group(REALTIME_GROUP))
        if item.get_closest_marker("flaky") is None:
            item.add_marker(pytest.mark.flaky(reruns=STALL_RERUNS, only_rerun=STALL_SIGNS))


HARNESS_PRIORITY = 70  # SCHED_FIFO of a realtime test's own thread: below the control loop (80) and the emulator (90)
IDLE_CPU_S = 0.02  # the other workers used less CPU than this over IDLE_WINDOW_S: they have finished
IDLE_WINDOW_S = 0.5
IDLE_WAIT_S = 600.0  # the most the realtime group waits for them
_others_idle = False


def _processes() -> dict[int, tuple[int, float]]:
    """pid -> (parent pid, CPU time [s] it and its reaped children used) of every process (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                out[int(entry.name)] = (int(fields[1]), sum(int(v) for v in fields[11:15]) / tick)
    return out


def _others_cpu_s(parent: int, me: int) -> float:
    """CPU time [s] used so far by the other workers (children of `parent` but `me`) and everything they started."""
    procs = _processes()
    children: dict[int, list[int]] = {}
    for pid, (ppid, _) in procs.items():
        children.setdefault(ppid, []).append(pid)
    todo = [pid for pid in children.get(parent, []) if pid != me]
    total = 0.0
    while todo:
        pid = todo.pop()
        total += procs[pid][1]
        todo += children.get(pid, [])
    return total


def _wait_for_the_other_workers() -> None:
    """Under pytest-xdist, hold the first realtime test until every other worker is idle: the group is handed
    out while they still run their last tests, and a whole run in real time must have the machine to itself,
    as the control PC does. (Linux /proc; elsewhere, or without xdist, no wait.)"""
    global _others_idle
    if _others_idle or "PYTEST_XDIST_WORKER" not in os.environ or not Path("/proc").is_dir():
        return

    parent, me = os.getppid(), os.getpid()
    deadline = time.monotonic() + IDLE_WAIT_S
    used = _others_cpu_s(parent, me)
    while time.monotonic() < deadline:
        time.sleep(IDLE_WINDOW_S)
        before, used = used, _others_cpu_s(parent, me)
        if used - before < IDLE_CPU_S:
            break
    _others_idle = True


STEAL_MAX = 0.05  # the host may take at most this share of this machine's CPU time for a realtime test to start
STEAL_WINDOW_S = 1.0  # ... since the last realtime test, or else over each of STEAL_QUIET windows in a row
STEAL_QUIET = 2
HOST_WAIT_S = 120.0  # the most one realtime test waits for that
HOST_WAIT_TOTAL_S = 900.0  # ... and all of them together (the CI's time limit is 90 min)
HOST_WAIT_PROPERTY = "host_wait"  # user property of a test that waited: (seconds, steal share if it gave up or -1)


def _cpu_times() -> tuple[int, int] | None:
    """(steal, total) CPU time of this machine so far [ticks] (/proc/stat; None where there is none). Steal is
    the time the hypervisor gave this virtual machine's CPUs to others."""
    try:
        values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:9]]
    except (OSError, ValueError, IndexError):
        return None
    return values[7], sum(values)


def _steal_since(mark: tuple[int, int] | None) -> float | None:
    now = _cpu_times()
    if mark is None or now is None or now[1] - mark[1] < 50:  # under ~0.25 s of 2 CPUs: too short to tell
        return None
    return (now[0] - mark[0]) / (now[1] - mark[1])


_since_last_test: list[tuple[int, int] | None] = [None]  # CPU times at the end of the last realtime test
_host_waited_s = [0.0]  # by the realtime tests so far


def _wait_for_the_host(item: pytest.Item) -> None:
    """Hold a realtime test until the host has stopped taking this (virtual) machine's CPUs away.

    A realtime test judges a run on wall-clock time, as the real control PC, a machine of its own, would be
    judged. SCHED_FIFO makes the run win against other work on this machine (a CPU hog on one core), but not
    against the hypervisor: with 20-40 % of the CPU time stolen (measured on the 2-core CI machine on a busy
    host) the client stalls for 100 ms and more, and the test fails for want of a real-time machine, not of
    the project. So the test starts once steal has stayed under STEAL_MAX since the last realtime test ended
    (no wait), or else over STEAL_QUIET windows of STEAL_WINDOW_S in a row, or after HOST_WAIT_S (HOST_WAIT_TOTAL_S
    for all of them; then it runs anyway, and its result stands). The waits are listed in the summary."""
    share = _steal_since(_since_last_test[0])
    if share is not None and share <= STEAL_MAX:
        return
    t0, limit_s = time.monotonic(), min(HOST_WAIT_S, HOST_WAIT_TOTAL_S - _host_waited_s[0])
    if limit_s <= 0.0:
        return
    try:
        _wait_for_quiet(item, t0, limit_s)
    finally:
        _host_waited_s[0] += time.monotonic() - t0


def _wait_for_quiet(item: pytest.Item, t0: float, limit_s: float) -> None:
    quiet, share = 0, None
    while quiet < STEAL_QUIET:
        mark = _cpu_times()
        if mark is None:
            return
        time.sleep(STEAL_WINDOW_S)
        share = _steal_since(mark)
        quiet = quiet + 1 if share is not None and share <= STEAL_MAX else 0
        if quiet < STEAL_QUIET and time.monotonic() - t0 >= limit_s:
            item.user_properties.append((HOST_WAIT_PROPERTY, (time.monotonic() - t0, share or 0.0)))
            return
    waited = time.monotonic() - t0 - STEAL_QUIET * STEAL_WINDOW_S
    if waited > 0.5:
        item.user_properties.append((HOST_WAIT_PROPERTY, (waited, -1.0)))


def pytest_terminal_summary(terminalreporter):
    """How long the realtime tests waited for the host (_wait_for_the_host), so a slow suite says why (from
    the reports' user properties: under pytest-xdist the waits happen in a worker)."""
    waits = sorted({(rep.nodeid, *value) for reports in terminalreporter.stats.values() for rep in reports
                    for name, value in getattr(rep, "user_properties", ()) if name == HOST_WAIT_PROPERTY})
    if not waits:
        return  # each phase's report carries the test's properties: the set keeps one of each
    total = sum(w for _, w, _ in waits)
    terminalreporter.write_line(f"realtime tests waited {total:.0f} s in all for the host to stop stealing this "
                                f"machine's CPU time (> {STEAL_MAX:.0%}):")
    for nodeid, waited, share in waits:
        end = f", ran anyway at {share:.0%} steal" if share >= 0 else ""
        terminalreporter.write_line(f"  {nodeid}: {waited:.0f} s{end}")


@pytest.fixture(autouse=True)
def _realtime_harness(request):
    """A realtime test's own thread must never hold up the emulator's, which shares this process.

    The emulator stands in for a controller with its own CPU, but its thread shares this interpreter (and its
    lock) with the test's: a test thread preempted by other work while it holds the lock, or a garbage
    collection over the ~220 000 objects the suite holds by then (a full one took 1.7 s of wall time here),
    stalls the emulator as no controller stalls. So the test's thread runs under SCHED_FIFO below
    the control loop and the emulator (when granted; SCHED_RESET_ON_FORK: `suture run` and forked control
    PCs start at normal priority, as a user's run does), the heap so far is frozen out of the collector, and
    automatic collection is off during the test (a ControlPC turns it back on for the control PC's process).
    """
    if request.node.get_closest_marker("realtime") is None:
        yield
        return
    from suturecli.hardware.realtime import collector_paused

    _wait_for_the_other_workers()
    _wait_for_the_host(request.node)
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(HARNESS_PRIORITY))
    except (OSError, AttributeError):  # not granted, or no POSIX scheduling: the thread stays as it was
        pass
    try:
        with collector_paused():  # the same pause as `suture run`'s control loop
            yield
    finally:
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setscheduler(0, policy, param)
        _since_last_test[0] = _cpu_times()


@pytest.fixture(scope="session")
def robot():
    from suturecli.model.robot import load_robot

    return load_robot("tm5-700-lnd")


@pytest.fixture()
def kin(robot):
    from suturecli.model.kinematics import Kinematics

    return Kinematics(robot)


@pytest.fixture(scope="session")
def default_task_path() -> Path:
    from suturecli.spec.resources import default_task_path

    return default_task_path()


@pytest.fixture(scope="session")
def default_plan(default_task_path):
    from suturecli.planning.planner import plan_task
    from suturecli.spec.task_file import load_task

    return plan_task(load_task(default_task_path))
