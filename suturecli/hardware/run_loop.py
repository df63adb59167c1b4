"""The supervised loops of a run: the approach legs, the path with its PVT stream, and the waits between.

Every loop reads the robot each cycle, logs the sample, keeps the listen node fed and hands the sample to
the supervisor; the first breach ends the loop (`executor` then stops the robot).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..errors import HardwareError
from ..model.kinematics import pose_rcm_error
from ..planning.approach import Route
from ..planning.segment import PHASES
from ..planning.trajectory import QUINTIC_PEAK_SPEED
from .node_keeper import node_breach
from .plan_tracker import ProgressTracker
from .registers import registers_to_floats
from .run_state import RunState
from .streamer import PvtStreamer
from .supervisor import Breach, Feedback
from .tm_script import ptp_joint_line, queue_tag_line

if TYPE_CHECKING:
    from ..planning.planner import Plan

TAG_POLL_S = 0.1  # TMSTA 01 asked this often once a motion is due to be done and its tag was not pushed
TAG_TIMEOUT_S = 2.0  # the end of the path must be reported this soon after the arm reached it
START_TIMEOUT_S = 1.0  # the arm must start moving this soon after the trajectory is accepted
AT_START_RAD = 1e-3  # within this of the start pose the approach is skipped
DISC_AT_START_RAD = 5e-3
ARM_STILL_RAD_S = 1e-4  # planned arm speed below which its feedback is not expected to change
AT_END_RAD = 1e-3  # when the robot reports the path done the arm must be this close to its last pose
AT_END_S = 0.05  # the measured plan time this close to the end: the end tag is due


def phase_at(plan: Plan, t_plan: np.ndarray, s: float) -> str:
    """The phase at plan time s (t_plan: the plan's times from its start)."""
    k = int(np.clip(np.searchsorted(t_plan, s), 0, len(t_plan) - 1))
    return PHASES[int(plan.phase[k])]


def sample(run: RunState, approach: bool, s_hint: float | None, tracker: ProgressTracker | None) -> tuple:
    """Read the arm and the servos once; log the row; return (feedback, s, q8, t_read)."""
    links = run.links
    with links.servo.exclusive:  # the wrist feed waits: the wrist read right after the arm, as close in time as can be
        t_read = run.now()
        regs = links.state.read_joint_registers()
        t_servo = run.now()
        servo = links.servo.read_state()
        run.last_discs_t = 0.5 * (t_servo + run.now())  # the four drives read one after another: their middle
    run.feed()  # a loaded PC can take tens of ms per Modbus round trip: feed the node between them
    run.feed_drives()  # and the drives
    status = links.state.read_status()
    run.feed()
    run.feed_drives()
    links.listen.poll(0.0)
    if regs != run.last_regs:
        if run.last_regs is not None:
            run.moved = run.moved or not approach
        run.last_regs, run.last_change = regs, t_read
    q_arm = np.radians(registers_to_floats(regs, 6, f"TM Modbus {links.state.endpoint}"))
    run.last_discs = servo.discs_rad
    wrist = run.coupling.discs_to_joints(servo.discs_rad)[0, 1:3]
    s = tracker.update(q_arm, t_read) if tracker is not None else (s_hint or 0.0)
    t_plan = run.plan_t
    q = np.concatenate([q_arm, wrist])
    if tracker is not None:  # the wrist was read after the arm: on the path, logged and judged at the arm's time
        q = wrist_at_arm_time(q, s, tracker.rate() * (run.last_discs_t - t_read), t_plan, run.plan.q)
    run.last_q = q
    pose = run.kin.pose(q)
    tip = pose.p_base_jaw + pose.R_base_jaw @ run.plan.tip_in_jaw
    rcm = pose_rcm_error(pose, run.plan.trocar)
    in_body = run.monitor.in_body(pose)
    tip_d = np.array([np.interp(s, t_plan, run.plan.tip_d[:, k]) for k in range(3)])
    tip_err = float(np.linalg.norm(tip - tip_d))
    age = t_read - run.last_change
    track = tracker.residual if tracker is not None else 0.0
    fb = Feedback(tip_err, rcm, age, status, servo.faults, in_body, track,
                  *((t_read, s, tuple(q)) if tracker is not None else (None, None, None)),  # per-joint check on the path
                  servo_held=servo.watchdog_held)
    phase = "approach" if approach else phase_at(run.plan, t_plan, s)
    run.log.write([t_read, phase, s, *q, *tip, tip_err, rcm, age, status.error, status.estop, any(servo.faults),
                   in_body, track])
    if not approach:
        run.rows.append((s, q, t_read, tip_err, rcm, in_body))
    return fb, s, q, t_read


def wrist_at_arm_time(q: np.ndarray, s: float, ds: float, t_plan: np.ndarray, plan_q: np.ndarray) -> np.ndarray:
    """q (8,) with the wrist (q7, q8) carried back to the arm's read: the arm was at plan time s when it was read,
    the wrist was read ds of plan time later (tens of ms on a loaded PC, a few ms on a quiet one). The wrist's
    offset from the plan at its own read is kept, put at the plan's wrist at s, so a wrist in step with the plan
    is not reported ahead of the arm by what the plan moved between the two reads."""
    if ds <= 0.0:
        return q
    moved = [np.interp(s + ds, t_plan, plan_q[:, j]) - np.interp(s, t_plan, plan_q[:, j]) for j in (6, 7)]
    out = np.array(q, dtype=float)
    out[6:8] -= moved
    return out


def heartbeat(run: RunState) -> Breach | None:
    """Keep the node fed (docs/hardware.md "Keeping the node fed") and report its exit, re-entry or silence."""
    run.feed()
    return node_breach(run.links.listen, run.entries, run.silence_s, run.settings.tmsta_keeps_node_alive)


class TagWait:
    """Waiting for queue tag `tag`: pushed by the robot, or (past `due_s`, run time) confirmed by TMSTA 01."""

    def __init__(self, run: RunState, tag: int, due_s: float) -> None:
        self.run, self.tag, self.due_s = run, tag, due_s
        self._asked = -np.inf

    def step(self) -> None:
        t = self.run.now()
        if t >= self.due_s and t - self._asked >= TAG_POLL_S and not self.reported():
            self.run.links.listen.ask_tag(self.tag)
            self._asked = t

    def reported(self) -> bool:
        return self.tag in self.run.links.listen.tags_done


def approach(run: RunState, speed_fraction: float, route: Route) -> Breach | None:
    """Move along the checked route to the dock pose: wrist legs by ramped disc targets, arm legs by one PTP
    each, at `speed_fraction` of the limits, one at a time; the instrument must stay outside the body."""
    for kind, target in route.legs():
        breach = wrist_leg(run, speed_fraction, target) if kind == "wrist" else arm_leg(run, speed_fraction, target)
        if breach is not None:
            return breach
    return None


def supervised_wait(run: RunState, done: Callable[[], bool], limit_s: float, step: Callable[[], None],
                    missing: Callable[[], str] = lambda: "") -> Breach | None:
    """Sample, supervise and `step` until `done`; the discs keep receiving their last target meanwhile.
    On timeout the breach says what was `missing`."""
    with run.loop_feeds():
        return _supervised_wait(run, done, limit_s, step, missing)


def _supervised_wait(run: RunState, done: Callable[[], bool], limit_s: float, step: Callable[[], None],
                     missing: Callable[[], str]) -> Breach | None:
    deadline = run.now() + limit_s
    while True:
        fb, _, _, _ = sample(run, True, 0.0, None)
        breach = heartbeat(run) or run.supervisor.check(fb, on_path=False)
        if breach:
            return breach
        step()
        if run.disc_target is not None:
            run.command_discs(run.disc_target)
        if done():
            return None
        if run.now() > deadline:
            why = missing()
            return Breach("approach_timeout", f"dock pose not reached within {limit_s:.1f} s" + (f" ({why})" if why else ""))
        time.sleep(0.002)


def arm_leg(run: RunState, speed_fraction: float, target: np.ndarray) -> Breach | None:
    """One PTP to `target` with a fresh queue tag; done when the tag is reported and the arm is there."""
    links = run.links
    q_now = links.state.read_joints_rad()
    if float(np.max(np.abs(q_now - target[:6]))) <= AT_START_RAD:
        return None
    tag = links.listen.new_tag()
    links.listen.expect_tag(tag)
    _send_fed(run, [ptp_joint_line(target[:6], speed_fraction), queue_tag_line(tag)], links.listen.timeout_s)
    vmax = run.plan.robot.limits.velocity[:6]
    expect = QUINTIC_PEAK_SPEED * float(np.max(np.abs(q_now - target[:6]) / (speed_fraction * vmax)))
    wait = TagWait(run, tag, run.now() + expect)

    def off() -> float:
        return float(np.max(np.abs(run.last_q[:6] - target[:6])))

    def arrived() -> bool:  # a tag alone could be a stale report: the arm must be at the target too
        return wait.reported() and off() <= AT_START_RAD

    def missing() -> str:
        tag_said = "reported" if wait.reported() else "neither pushed nor answered by TMSTA 01"
        return f"PTP queue tag {tag} {tag_said}; arm {np.degrees(off()):.3f} deg from its target"

    return supervised_wait(run, arrived, 2.0 * expect + 5.0, wait.step, missing)


def wrist_leg(run: RunState, speed_fraction: float, target: np.ndarray) -> Breach | None:
    links = run.links
    goal = run.coupling.wrist_to_discs(np.array([target[6]]), np.array([target[7]]),
                                       links.servo_cfg.grip_jaw_rad)[0]
    disc_speed = speed_fraction * links.servo_cfg.max_speed_rad_s
    now = links.servo.read_state().discs_rad.astype(float)
    state = {"target": now.copy(), "t": run.now()}

    def ramp() -> None:
        t = run.now()
        step = disc_speed * (t - state["t"])
        state["target"] += np.clip(goal - state["target"], -step, step)
        state["t"] = t
        run.disc_target = state["target"].copy()

    def reached() -> bool:
        return float(np.max(np.abs(links.servo.read_state().discs_rad - goal))) < DISC_AT_START_RAD

    limit_s = 2.0 * float(np.max(np.abs(now - goal))) / disc_speed + 5.0
    return supervised_wait(run, reached, limit_s, ramp, lambda: "the wrist's discs short of their target")


def follow_path(run: RunState) -> tuple[bool, Breach | None]:
    """Stream the path in look-ahead packets and supervise it until done (True) or a breach; inside
    `run.wrist_fed()`, as every supervised loop."""
    with run.loop_feeds():
        return _follow_path(run)


def _follow_path(run: RunState) -> tuple[bool, Breach | None]:
    prog, links = run.program, run.links
    tag = links.listen.new_tag()
    streamer = run.streamer = path_streamer(run, tag)
    t_plan = run.plan_t
    tracker = ProgressTracker(t_plan, run.plan.q[:, :6])
    feed = run.wrist_feed
    first = streamer.first()
    if streamer.closed:
        links.listen.expect_tag(tag)
    run.pvt_open = True
    _send_fed(run, first.lines, 2.0)
    pending: list[tuple[str, list[str]]] = []
    accepted = run.now()
    run.last_change, run.moved = accepted, False
    end = TagWait(run, tag, np.inf)  # TMSTA 01 is asked once the arm is at the end of the plan
    # Where the planned arm holds still (the wrist opening on the port's line) its feedback cannot change.
    arm_still = np.abs(run.plan.qd[:, :6]).max(axis=1) < ARM_STILL_RAD_S
    while True:
        fb, s, q, t_read = sample(run, False, None, tracker)
        done = streamer.closed and end.reported()  # every PVT point executed
        k = int(np.clip(np.searchsorted(t_plan, s), 0, len(t_plan) - 1))
        if done or not run.moved or arm_still[max(k - 50, 0) : k + 50].any():
            fb = fb._replace(feedback_age_s=0.0)  # standing still is expected: before the start, at the end, holds
        if not run.moved and run.now() - accepted > START_TIMEOUT_S:
            return False, Breach("feedback_stale", f"arm did not start {START_TIMEOUT_S:g} s after the trajectory was accepted")
        s_now = s + tracker.rate() * (run.now() - t_read)  # where the arm is by now: the loop may have stalled
        # The node first: its exit stops the arm, which then breaches tracking or the stream as a consequence.
        breach = heartbeat(run) or run.supervisor.check(fb, on_path=True) or top_up_stream(run, streamer, s, s_now, pending)
        if breach is None and streamer.closed:
            breach = _end_reported(run, end, s, tag)
        if breach:
            return False, breach
        if done:
            run.pvt_open = False
            links.servo.write_targets(prog.discs[-1])  # the wrist at the plan's end at once (the feed stops next)
            run.command_discs(prog.discs[-1])
            off = float(np.abs(q[:6] - run.plan.q[-1, :6]).max())
            if off > AT_END_RAD:
                return False, Breach("link", f"robot reports the trajectory done {np.degrees(off):.2f} deg short of its "
                                             f"last pose (plan t = {s:.3f} s of {prog.duration_s:.3f} s)")
            return True, None
        # The discs follow where the arm is by now (drives with a profile speed: 50 ms ahead, at the speed that
        # meets the plan there), never further ahead than the arm's queue: the wrist feed sends them, every few
        # ms, whatever this loop waits on.
        feed.measured(run.last_discs_t, run.last_discs)
        feed.follow(t_read, s, tracker.rate(), streamer.sent_until_s if not streamer.closed else prog.duration_s)
        run.feed()


def _send_fed(run: RunState, lines: list[str], timeout_s: float) -> None:
    """Send a script and wait for its reply, feeding the listen node and the drives meanwhile (a slow reply must
    starve neither the node's data timeout nor the drives' watchdog)."""
    lst = run.links.listen
    sid = lst.post_script(lines)
    deadline = time.monotonic() + timeout_s
    while lst.check_reply(sid, lines) is None:
        if time.monotonic() > deadline:
            raise HardwareError(f"TM listen node {lst.endpoint}: no TMSCT {sid} reply within {timeout_s:g} s")
        run.feed()
        run.feed_drives()
        lst.poll(0.005)


def path_streamer(run: RunState, tag: int) -> PvtStreamer:
    """The path's PVT streamer: packets of at least run.min_points_per_packet (or the commissioned fewest the
    arm joins, if more), as many as fit run.lookahead_s; `tag` closes it."""
    tm, task_run = run.plan.robot.config.tm, run.plan.loaded.task.run
    min_points = max(task_run.min_points_per_packet, run.settings.min_points_per_packet)
    return PvtStreamer(run.program, task_run.lookahead_s, tm.min_segment_s, tm.pvt_dt_unit, tag, min_points)


def _end_reported(run: RunState, end: TagWait, s: float, tag: int) -> Breach | None:
    """Past the plan's end: ask TMSTA 01 for the end tag until it is reported; give up after TAG_TIMEOUT_S."""
    if s < run.program.duration_s - AT_END_S:
        return None
    if not np.isfinite(end.due_s):
        end.due_s = run.now()  # the arm is at the end: from now on the tag is due
    end.step()
    if not end.reported() and run.now() - end.due_s > TAG_TIMEOUT_S:
        return Breach("link", f"the end of the path (queue tag {tag}) was neither pushed nor answered by TMSTA 01 "
                              f"within {TAG_TIMEOUT_S:g} s of the arm reaching it")
    return None


def top_up_stream(run: RunState, streamer: PvtStreamer, s: float, s_now: float,
            pending: list[tuple[str, list[str]]]) -> Breach | None:
    """Top the controller's queue up to the look-ahead past the measured plan time s; if by now (s_now) the
    queue is about to run dry even so, stop the run deliberately rather than let the arm stall mid-throw.

    The top-up goes first: packets of several points let the queue fall to the look-ahead less one packet
    before it is topped up, and a slow sample must not stop a run that this top-up keeps fed. Only a queue
    already inside its last segment is too late to top up."""
    lst = run.links.listen
    pending[:] = [(sid, lines) for sid, lines in pending if lst.check_reply(sid, lines) is None]
    late = not streamer.closed and streamer.queued_ahead_s(s_now) < streamer.segment_s
    piece = None if late else streamer.next(s)
    if piece is not None:
        if streamer.closed:  # this packet queues the end tag: from now on its report counts
            lst.expect_tag(streamer.end_tag)
        pending.append((lst.post_script(piece.lines), piece.lines))
    if late or streamer.running_dry(s_now):
        return Breach("stream", f"only {streamer.queued_ahead_s(s_now) * 1e3:.0f} ms of motion left queued ahead of "
                                f"the arm at plan t = {s_now:.3f} s: the control PC fell behind (stopped before the arm "
                                f"runs dry)")
    return None
