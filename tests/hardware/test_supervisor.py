"""The supervisor: every stop reason, as a rule and against the emulator on 127.0.0.1."""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np
import pytest
from emulator_helpers import FAST, fast_emulator

from suturecli.emulator.server import Fault
from suturecli.files.writers import RowWriter
from suturecli.hardware.executor import LOG_HEADER, Endpoints, execute
from suturecli.hardware.program import build_program
from suturecli.hardware.supervisor import Feedback, Supervisor
from suturecli.hardware.tm_state import TmStatus
from suturecli.planning.segment import SUTURE
from suturecli.spec.task import RunLimits

pytestmark = pytest.mark.realtime  # whole runs against the emulator, judged on wall-clock time

SPEED = FAST
OK_STATUS = TmStatus(False, True, False, 0)


def _fb(**kw) -> Feedback:
    base = {"tip_error_m": 0.0, "rcm_error_m": 0.0, "feedback_age_s": 0.0, "status": OK_STATUS,
            "servo_faults": (False,) * 4}
    return Feedback(**{**base, **kw})


@pytest.mark.parametrize(
    ("fb", "cause"),
    [
        (_fb(status=TmStatus(True, False, True, 7)), "estop"),
        (_fb(status=TmStatus(True, True, False, 0x1001)), "robot_error"),
        (_fb(status=TmStatus(False, False, False, 0)), "project_stopped"),
        (_fb(servo_faults=(False, True, False, False)), "servo_fault"),
        (_fb(servo_held=(True, False, False, False), tip_error_m=3e-3), "servo_fault"),  # a held wrist first
        (_fb(feedback_age_s=0.2), "feedback_stale"),
        (_fb(rcm_error_m=3e-3), "rcm"),
        (_fb(tip_error_m=3e-3), "tip"),
    ],
)
def test_each_rule_names_its_cause(fb, cause):
    """Each limit or flag on its own produces a breach with its own cause."""
    assert Supervisor(RunLimits()).check(fb, on_path=True).cause == cause


def test_clean_sample_passes_and_path_limits_only_on_the_path():
    """A clean sample passes; RCM, tip and feedback-age limits do not apply off the path (approach)."""
    sup = Supervisor(RunLimits())
    assert sup.check(_fb(), on_path=True) is None
    assert sup.check(_fb(rcm_error_m=1.0, tip_error_m=1.0, feedback_age_s=9.0, in_body=False), on_path=False) is None


def test_rcm_limit_applies_only_with_the_instrument_in_the_body():
    """On the path the RCM limit binds only in the body; on the approach being in the body is itself a breach."""
    sup = Supervisor(RunLimits())
    assert sup.check(_fb(rcm_error_m=0.03, in_body=False), on_path=True) is None  # docked outside
    assert sup.check(_fb(rcm_error_m=0.03, in_body=True), on_path=True).cause == "rcm"
    assert sup.check(_fb(in_body=True), on_path=False).cause == "body"


def test_breach_detail_names_value_and_limit():
    """The RCM breach line names the measured error and the task's limit in mm."""
    b = Supervisor(RunLimits(rcm_error_m=2e-3)).check(_fb(rcm_error_m=2.5e-3), on_path=True)
    assert b.detail == "RCM error 2.500 mm > run.limits.rcm_error_m 2.000 mm"


@pytest.fixture(scope="module")
def plan(fast_plan):
    """The default task's plan with the look-ahead scaled to the FAST emulator."""
    return fast_plan


@pytest.fixture(scope="module")
def program(fast_plan):
    return build_program(fast_plan)


def _run(plan, program, tmp_path, faults=(), during=None, log_cls=RowWriter, arm="servo", delay_s=0.1, quirks=()):
    """Run on a docked emulator (already at the start pose); `during(emu)` runs in a thread after delay_s.

    Tests of how fast the supervisor stops use arm="ideal": their "no motion after the stop" checks that the
    emulator obeys the stop at once; the servo arm's deceleration after a stop is tested in test_emulator_arm.py.
    """
    rec = tmp_path / "record.csv"
    emu = fast_emulator(plan.robot, record=rec, faults=faults, arm=arm, quirks=list(quirks))
    emu.start()
    try:
        emu.set_joints_rad(plan.q[0])
        if during is not None:
            threading.Timer(delay_s, during, args=(emu,)).start()
        ep = Endpoints("127.0.0.1", emu.tm_port, emu.modbus_port, f"127.0.0.1:{emu.servo_port}")
        with log_cls(tmp_path / "run.csv", LOG_HEADER) as log:
            outcome = execute(plan, program, ep, log, lambda text: True)
        time.sleep(0.05)  # let the record show the time after the stop
    finally:
        emu.stop()
    return outcome, emu, np.loadtxt(rec, delimiter=",", skiprows=1)


def _stopped_cleanly(emu, record, since: str, bound_s: float, stops: tuple[str, ...] = ("stop",)) -> float:
    """Wall time [s] from the event `since` to the emulator's first stop; asserts no motion after the stop."""
    t_event = next(t for t, e in emu.events if e.startswith(since))
    # The client's stop: a stop script or the coil (`stops`); after an E-stop, which leaves the node with the arm
    # already at rest, the first stop script the node refused.
    t_stop = next(t for t, e in emu.events if e.startswith(stops))
    # The arm stops at the priority stop; the discs at the servo hold that follows it within milliseconds.
    t_still = max([t_stop] + [t for t, e in emu.events if e.startswith("servo hold") and t >= t_stop])
    after = record[record[:, 0] > t_still]
    assert len(after) > 5
    assert np.array_equal(after[:, 1:], np.repeat(after[:1, 1:], len(after), axis=0)), "motion after the stop"
    latency = (t_stop - t_event) / SPEED
    assert 0.0 <= latency <= bound_s
    return latency


def test_completes_on_the_emulator_with_its_log_on_disk_as_it_goes(plan, program, tmp_path):
    """With no fault the docked run completes, feedback RCM <= 5e-4 m and tip error <= 0.5 mm (ideal arm: the
    servo arm's accuracy at speed 1 is test_failsafe's); run.csv holds the samples so far while the run is still
    going (each row flushed as it arrives)."""
    seen = []

    def watch(_emu) -> None:
        # sample the file a few times while the run goes on (independent of how fast it starts: the file is
        # opened at the first sample, after the connection and the checks)
        deadline = time.monotonic() + 30.0
        while not (tmp_path / "run.csv").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        for _ in range(6):
            seen.append(len((tmp_path / "run.csv").read_text().splitlines()))
            time.sleep(0.1)

    out, emu, record = _run(plan, program, tmp_path, during=watch, arm="ideal")
    assert out.completed and out.breach is None, out.breach
    assert [k for _, k in emu.motion.started] == ["pvt"] and not any(e.startswith("stop") for _, e in emu.events)
    assert np.allclose(record[-1, 1:7], plan.q[-1, :6], atol=1e-6)
    assert out.in_body.any() and not out.in_body[0] and not out.in_body[-1]
    assert out.rcm_error[out.in_body].max() <= 5e-4 and out.tip_error.max() <= 5e-4
    assert out.path_t[-1] >= program.duration_s - 0.1
    final = len((tmp_path / "run.csv").read_text().splitlines())
    assert len(seen) == 6 and seen[-1] > seen[0] >= 1  # the file grows while the run is going
    assert seen[-1] < final


@pytest.mark.parametrize(
    ("kind", "cause", "extra_s"),
    [("estop", "estop", 0.0), ("drop", "link", 0.0), ("servo", "servo_fault", 0.0), ("garble", "link", 0.0),
     ("stall", "feedback_stale", RunLimits().feedback_age_s)],
)
def test_fault_stops_within_100_ms_of_being_observable(plan, program, tmp_path, kind, cause, extra_s):
    """Each emulator fault stops the run (its cause named) within 100 ms of being observable, then no motion."""
    out, emu, record = _run(plan, program, tmp_path, faults=[Fault(kind, 0.4)], arm="ideal")
    assert not out.completed and out.breach.cause == cause, out.breach
    _stopped_cleanly(emu, record, "fault", 0.1 + extra_s, ("stop", "script refused") if kind == "estop" else ("stop",))
    log = np.genfromtxt(tmp_path / "run.csv", delimiter=",", names=True)
    # The log reaches the fault: its last sample is at most 25 ms of wall time (SPEED x that on the plan) before it.
    assert log["plan_t_s"][-1] >= 0.4 - SPEED * 0.025


def test_garble_detail_names_the_checksum(plan, program, tmp_path):
    """A garbled packet stops the run with a line naming the bad checksum and the packet."""
    out, _, _ = _run(plan, program, tmp_path, faults=[Fault("garble", 0.2)])
    assert "checksum" in out.breach.detail and "'$TM" in out.breach.detail  # the packet that came garbled


def test_robot_error_stops(plan, program, tmp_path):
    """A controller error mid-run (7201 set, code in 7320) stops the run naming the code."""
    out, emu, record = _run(plan, program, tmp_path, during=lambda e: e.inject_error(0x1001), arm="ideal")
    assert out.breach.cause == "robot_error" and "0x1001" in out.breach.detail
    _stopped_cleanly(emu, record, "error", 0.1)


def test_leaving_the_listen_node_stops(plan, program, tmp_path):
    """The project leaving its listen node mid-run (TMSTA 00 false, or CPERR F1 to the next piece) stops the run."""
    def leave(emu):
        deadline = time.monotonic() + 30.0
        while not emu.motion.started and time.monotonic() < deadline:  # mid-run: once the path moves
            time.sleep(0.005)
        time.sleep(0.1)
        emu.set_listen(False)
        emu.events.append((emu.now(), "left listen node"))

    out, emu, record = _run(plan, program, tmp_path, during=leave, arm="ideal")
    assert out.breach.cause == "project_stopped", out.breach
    assert "TMSTA 00 false" in out.breach.detail or "CPERR F1" in out.breach.detail
    assert "Modbus stop coil 7105 written" in out.stop_notes  # the node refuses scripts (F1): the coil stops it
    _stopped_cleanly(emu, record, "left", 0.1)


def _bump(joint: int, delta: float):
    def go(emu):
        q = emu.joints_rad()
        q[joint] += delta
        emu.set_joints_rad(q)
        emu.events.append((emu.now(), "bump"))

    return go


def _in_throw_s(plan, after_s: float) -> float:
    """Wall seconds from the stream's start to `after_s` into the first throw (the emulator runs SPEED x)."""
    return (plan.t[int(np.flatnonzero(plan.phase == SUTURE)[0])] + after_s) / SPEED


def test_rcm_breach_stops(plan, program, tmp_path):
    """The arm pushed off the trocar (joint 1 by 0.02 rad) during the throw stops the run on the RCM limit."""
    out, emu, record = _run(plan, program, tmp_path, during=_bump(0, 0.02), arm="ideal",
                            delay_s=_in_throw_s(plan, 1.0))
    assert out.breach.cause == "rcm", out.breach
    _stopped_cleanly(emu, record, "bump", 0.1)


def test_tip_breach_stops(plan, program, tmp_path):
    """The wrist yaw knocked by 0.3 rad (RCM untouched) stops the run on the tip limit."""
    out, emu, record = _run(plan, program, tmp_path, during=_bump(7, 0.3), arm="ideal")
    assert out.breach.cause == "tip", out.breach
    _stopped_cleanly(emu, record, "bump", 0.1)


class _InterruptingLog(RowWriter):
    """A log that raises KeyboardInterrupt on its 40th row, as Ctrl-C during the run would."""

    def write(self, row):
        super().write(row)
        self.n = getattr(self, "n", 0) + 1
        if self.n == 40:
            raise KeyboardInterrupt


def test_interrupt_stops_the_robot(plan, program, tmp_path):
    """Ctrl-C during the run stops the robot and holds the servos before returning."""
    out, emu, _ = _run(plan, program, tmp_path, log_cls=_InterruptingLog)
    assert out.breach.cause == "interrupted", out.breach
    assert "StopAndClearBuffer(0): ok" in out.stop_notes and "servos held" in out.stop_notes
    assert any(e.startswith("stop") for _, e in emu.events)


def test_a_late_stop_reply_with_the_arm_at_rest_leaves_the_project_running(plan, program, tmp_path):
    """slow-stop-reply:0.2 (the stop acts at once, its reply comes 0.2 s later): the arm at rest is what the stop
    is judged by, so the project is not stopped (coil 7105), and `--recover` can still reach the listen node."""
    out, emu, _ = _run(plan, program, tmp_path, log_cls=_InterruptingLog, quirks=["slow-stop-reply:0.2"])
    assert out.breach.cause == "interrupted", out.breach
    assert "servos held" in out.stop_notes, out.stop_notes
    assert not any("7105" in note for note in out.stop_notes), out.stop_notes
    events = [e for _, e in emu.events]
    assert "stop coil" not in events, events
    assert any(e.startswith("stop") for e in events), events  # the stop script acted


def test_tight_limits_come_from_the_task(plan, program, tmp_path):
    """run.limits of the task are what the supervisor applies (a 1e-12 m RCM limit stops at once)."""
    task = plan.loaded.task
    limits = task.run.limits.model_copy(update={"rcm_error_m": 1e-12})
    run = task.run.model_copy(update={"limits": limits})
    loaded = plan.loaded.model_copy(update={"task": task.model_copy(update={"run": run})})
    out, _, _ = _run(dataclasses.replace(plan, loaded=loaded), program, tmp_path)
    assert out.breach.cause == "rcm" and out.breach.detail.endswith("> run.limits.rcm_error_m 0.000 mm"), out.breach


def test_a_listen_node_left_because_of_an_estop_is_reported_as_the_estop():
    """If the robot's status shows E-stop or an error once stopped, that is the cause; otherwise the node's leaving."""
    from types import SimpleNamespace

    from suturecli.errors import HardwareError
    from suturecli.hardware.executor import _root_cause
    from suturecli.hardware.supervisor import Breach

    left = Breach("project_stopped", "robot left its listen node (127.0.0.1:5890 TMSTA 00 false)")

    def run_reading(status):
        def read_status():
            if isinstance(status, Exception):
                raise status
            return status

        return SimpleNamespace(links=SimpleNamespace(state=SimpleNamespace(read_status=read_status)),
                               supervisor=Supervisor(RunLimits()))

    estop = _root_cause(run_reading(TmStatus(True, False, True, 7)), left)
    assert estop.cause == "estop" and "E-stop" in estop.detail and "listen node" in estop.detail
    assert _root_cause(run_reading(TmStatus(True, True, False, 0x1001)), left).cause == "robot_error"
    assert _root_cause(run_reading(TmStatus(False, False, False, 0)), left) == left  # the project just stopped
    assert _root_cause(run_reading(HardwareError("TM Modbus 127.0.0.1:502: gone")), left) == left
    other = Breach("tip", "tip error 0.6 mm > 0.5 mm")
    assert _root_cause(run_reading(TmStatus(True, False, True, 7)), other) == other


@pytest.mark.parametrize("joint", [2, 3])
def test_a_stuck_joint_is_named_before_the_rcm_error_it_causes(plan, program, tmp_path, joint):
    """Joint J stuck mid-throw (emulator stick:J): the stop names joint_J (cause joint_stuck), with the RCM
    and tip errors still under their limits (the first cause, not its consequence)."""
    stick = f"stick:{joint}@{SPEED * _in_throw_s(plan, 1.0)}"
    out, _, _ = _run(plan, program, tmp_path, faults=[stick], arm="ideal")
    assert out.breach is not None and out.breach.cause == "joint_stuck", out.breach
    assert out.breach.detail.startswith(f"joint_{joint} stopped following its command: commanded "), out.breach
    assert out.rcm_error[out.in_body].max() < RunLimits().rcm_error_m
    assert out.tip_error.max() < RunLimits().tip_error_m


def test_joint_follow_rule_on_synthetic_motion():
    """The per-joint rule: joint_2 planned at 50 mrad/s that stays put while joint_1 follows is named; joints
    that follow are not, nor a whole arm that lags (all joints still: the start of a motion, a slow controller)."""
    from suturecli.hardware.supervisor import JointFollow

    t = np.linspace(0.0, 1.0, 1001)
    q = np.zeros((1001, 8))
    q[:, 0] = 0.03 * t  # joint_1 planned at 30 mrad/s
    q[:, 1] = 0.05 * t  # joint_2 planned at 50 mrad/s
    times = np.arange(0.0, 0.5, 0.01)
    rows = np.rint(times * 1000).astype(int)  # the plan sample at each time
    follow = JointFollow(t, q)
    assert all(follow.check(s, s, q[k]) is None for s, k in zip(times, rows))  # following
    lagging = JointFollow(t, q)
    assert all(lagging.check(s, s, q[0]) is None for s in times)  # the whole arm behind its plan time
    stuck = JointFollow(t, q)
    found = [stuck.check(s, s, np.array([q[k, 0], *q[0, 1:]])) for s, k in zip(times, rows)]
    first = next(b for b in found if b is not None)
    assert first.cause == "joint_stuck" and first.detail.startswith("joint_2 stopped following its command")
    assert "commanded 2.86 deg/s, measured 0.00" in first.detail
    slow = q.copy()
    slow[:, 0] = 0.52e-3 * t  # joint_1 planned at 0.03 deg/s (52 urad a window, under FOLLOW_MIN_RAD): not judged
    still = JointFollow(t, slow)
    assert all(still.check(s, s, np.array([slow[0, 0], *slow[k, 1:]])) is None for s, k in zip(times, rows))
    pushed = JointFollow(t, q)  # joint_2 thrown 20 mrad back (a bump): not stuck, the RCM and tip limits judge it
    assert all(pushed.check(s, s, np.array([q[k, 0], q[k, 1] - (0.02 if s > 0.2 else 0.0), *q[k, 2:]])) is None
               for s, k in zip(times, rows))


def test_a_recovery_starts_from_the_measured_error_and_tightens_to_the_run_limits():
    """A recovery found 0.555 mm off the trocar (past the 0.5 mm limit, issue 21): its first samples pass; the
    error may not grow past the smallest so far + 0.2 mm; once back under the run's limit that limit applies."""
    from suturecli.hardware.supervisor import RECOVERY_MARGIN_M, RecoverySupervisor

    lim = RunLimits()
    sup = RecoverySupervisor(lim, start_rcm_m=0.555e-3, start_tip_m=0.0)
    assert sup.check(_fb(rcm_error_m=0.555e-3, in_body=True), on_path=True) is None
    assert sup.check(_fb(rcm_error_m=0.7e-3, in_body=True), on_path=True) is None  # within 0.555 + 0.2 mm
    b = sup.check(_fb(rcm_error_m=0.555e-3 + RECOVERY_MARGIN_M + 1e-5, in_body=True), on_path=True)
    assert b.cause == "rcm" and "the recovery's limit (smallest so far + 0.2 mm)" in b.detail
    sup = RecoverySupervisor(lim, start_rcm_m=0.555e-3, start_tip_m=0.0)
    assert sup.check(_fb(rcm_error_m=0.1e-3, in_body=True), on_path=True) is None  # back on the plan
    b = sup.check(_fb(rcm_error_m=0.51e-3, in_body=True), on_path=True)  # the run's own limit again
    assert b.cause == "rcm" and b.detail.endswith("> run.limits.rcm_error_m 0.500 mm")
