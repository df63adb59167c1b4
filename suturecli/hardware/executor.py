"""`suture run` on hardware: connect, confirm, approach, stream PVT, keep the servos in step, supervise.

Every feedback sample goes to the log as it arrives. Any breach stops the arm (priority
StopAndClearBuffer, then a fresh socket, then the Modbus stop coil) and holds the servos at once.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import HardwareError, LogWriteError, TaskError
from ..files.writers import JOINT_COLUMNS, TIP_COLUMNS, RowWriter
from ..model.kinematics import Kinematics
from ..planning.approach import Route, instrument_state, safe_route
from ..planning.body import BodyMonitor
from .commissioning import commissioned_settings
from .links import Endpoints, Links
from .node_keeper import KeeperBreach, NodeKeeper
from .program import RunProgram
from .realtime import collector_paused, realtime_priority
from .run_loop import AT_START_RAD, approach, follow_path, path_streamer
from .run_state import RunState
from .servo import Coupling, ServoClient, ServoState
from .stopping import emergency_stop, signals_held
from .supervisor import Breach, JointFollow, Supervisor
from .tm_listen import ListenNodeLeft
from .tm_state import TmStateClient

if TYPE_CHECKING:
    from ..planning.planner import Plan

LOG_HEADER = ["t_s", "phase", "plan_t_s", *JOINT_COLUMNS, *TIP_COLUMNS, "tip_error_m", "rcm_error_m",
              "feedback_age_s", "robot_error", "estop", "servo_fault", "in_body", "tracking_error_rad"]
# A loop cycle takes ~8 ms (p99 ~20 ms with a CPU hog beside it): 50 ms without a sample is this PC stalling, which
# at 1 rad/s of wrist speed puts the jaw tip ~0.5 mm off (realtime.py). Named beside an accuracy miss.
LOOP_STALL_S = 0.05
START_RCM_M = 2e-3  # an instrument found in the body this close to the trocar went in through it


class RunOutcome(NamedTuple):
    """What happened: completed or the breach, when, and the path samples for the summary."""

    completed: bool
    breach: Breach | None
    stop_t_s: float | None
    stop_plan_t_s: float | None
    stop_notes: list[str]
    path_t: np.ndarray  # plan time of each path sample [s]
    path_q: np.ndarray  # (K, 8) measured joints [rad]
    wall_t: np.ndarray
    tip_error: np.ndarray
    rcm_error: np.ndarray
    feedback_rate_hz: float
    in_body: np.ndarray  # (K,) bool per path sample
    listen_packets: int = 0  # packets sent to the listen node from its connection to the end
    listen_longest_gap_s: float = 0.0  # the longest silence towards the node between two of them [s]
    packet_points: tuple[int, ...] = ()  # PVT points of each streamed packet

    @property
    def loop_longest_gap_s(self) -> float:
        """The longest wall-clock time between two samples of the control loop [s]."""
        return float(np.max(np.diff(self.wall_t))) if len(self.wall_t) >= 2 else 0.0

    def stall_note(self) -> str:
        """stall_note(loop_longest_gap_s) of this run."""
        return stall_note(self.loop_longest_gap_s)


def stall_note(loop_longest_gap_s: float) -> str:
    """" (the control loop once went N ms without a sample: this PC stalled)" when it went longer than
    LOOP_STALL_S, else "": said beside an accuracy miss, which such a stall explains (also from a summary.json's
    loop_longest_gap_s)."""
    gap = loop_longest_gap_s
    return f" (the control loop once went {gap * 1e3:.0f} ms without a sample: this PC stalled)" \
        if gap > LOOP_STALL_S else ""


def describe(plan: Plan, program: RunProgram, ep: Endpoints, q_now: np.ndarray, speed_fraction: float,
             route: Route, scheduling: str = "") -> str:
    """The text shown before asking for confirmation."""
    far = float(np.max(np.abs(q_now[:6] - program.q_start[:6])))
    recovering = route.description.startswith("none")  # a recovery starts where the robot stands, in the body
    span = "from where the robot stands back out to the dock pose" if recovering else "from dock pose to dock pose"
    lines = [
        (
            f"task {plan.loaded.name}: {len(plan.loaded.task.stitches)} stitch(es), {program.duration_s:.2f} s of "
            f"motion {span}, {len(program.pvt_t)} PVT points of {program.pvt_dt[0] * 1e3:.1f} ms"
        ),
        f"robot {ep.host} (listen node :{ep.tm_port}, Modbus :{ep.modbus_port}); servos {ep.servo}",
        "dock pose q1..q6 [deg]: " + ", ".join(f"{v:.2f}" for v in np.degrees(program.q_start[:6])),
        (
            f"approach ({route.description}, outside the body): {math.degrees(far):.1f} deg largest joint move at "
            f"{speed_fraction * 100:.0f} % speed"
            if far > AT_START_RAD
            else f"approach: {route.description}" if recovering else "approach: already at the dock pose"
        ),
        f"peak joint speed {np.max(np.abs(program.pvt_qd) / plan.robot.limits.velocity[:6]) * 100:.0f} % of the TM limit",
    ]
    return "\n".join(lines + ([scheduling] if scheduling else []))


def measure_pose(plan: Plan, ep: Endpoints) -> np.ndarray:
    """The robot's joints q1..q8 now (arm over Modbus, wrist from the disc servos), on a short connection."""
    cfg = plan.robot.config
    links = Links(ep, cfg.servo, cfg.tm.modbus_unit, read_timeout_s=0.5)
    try:
        links.state = TmStateClient(ep.host, ep.modbus_port, unit=cfg.tm.modbus_unit, timeout_s=0.5)
        links.state.connect()
        links.servo = ServoClient.open(ep.servo, cfg.servo)
        discs = links.servo.read_state().discs_rad
        return np.concatenate([links.state.read_joints_rad(), Coupling(cfg.coupling).discs_to_joints(discs)[0, 1:3]])
    finally:
        links.close()


def execute(
    plan: Plan, program: RunProgram, ep: Endpoints, log: RowWriter, confirm: Callable[[str], bool],
    recovering: bool = False, supervisor: Supervisor | None = None,
) -> RunOutcome:
    """Run a checked program on the robot at `ep`; stop on any breach. Connection failures raise HardwareError.

    A normal run refuses an instrument already in the body and reaches the dock pose by a route checked
    against the body; a recovery (`recovering`) starts where the robot stands (its plan begins there).
    `supervisor`: default the task's run.limits with the per-joint check (a recovery passes its own).
    From the listen node's connection on, the node is fed and watched in every phase (node_keeper.py).
    """
    robot = plan.robot
    cfg = robot.config
    task_run = plan.loaded.task.run
    settings = commissioned_settings(cfg.tm)
    links = Links(ep, cfg.servo, cfg.tm.modbus_unit, read_timeout_s=min(0.5, task_run.limits.feedback_age_s),
                  status_block_read=settings.status_block_read)
    sup = supervisor or Supervisor(task_run.limits, JointFollow(plan.t, plan.q))
    run = RunState(plan, program, links, log, Kinematics(robot), Coupling(cfg.coupling), sup,
                   BodyMonitor(plan.loaded.task), settings)
    path_streamer(run, 0)  # run.min_points_per_packet must fit run.lookahead_s: refused before connecting
    keeper: NodeKeeper | None = None
    speed_fraction = min(task_run.speed_fraction_approach, cfg.tm.approach_speed_fraction)
    # Real-time from the connection on: the keeper thread inherits it, so a loaded PC cannot starve the node;
    # no collector pause either (realtime.py).
    with realtime_priority(task_run.realtime_priority) as scheduling, collector_paused():
        try:
            links.connect_listen()
            keeper = NodeKeeper(links.listen, settings.tmsta_keeps_node_alive, run.silence_s)
            keeper.start()
            try:
                with keeper.watching():  # connect, checks and the prompt: the keeper feeds the node and watches
                    links.connect_state_and_servo()
                    servo_state = _ready(links)
                    # The keeper watches the robot's status only from here on: a robot already in error or
                    # E-stopped is `not ready`, told by the check above, not by whichever thread read it first.
                    keeper.state = links.state
                    q_now, route = _checks(run, servo_state, recovering)
                    confirmed = confirm(describe(plan, program, ep, q_now, speed_fraction, route, scheduling))
            except KeeperBreach:
                return _stop(run, keeper, keeper.breach or Breach("link", "listen keeper stopped the run"))
            if not confirmed:
                raise TaskError("run not confirmed; nothing was moved")
            run.entries, run.t0, run.keeper = links.listen.node_entries, time.monotonic(), keeper
            with keeper.feeding():  # between the loops (which feed the node themselves) the keeper does
                return _drive(run, speed_fraction, route, keeper)
        finally:
            if keeper is not None:
                keeper.close()
            links.close()


def _ready(links: Links) -> ServoState:
    """The robot ready (no E-stop, error, stopped project) and no drive in fault (HardwareError, exit 3, nothing
    moved); the drives' state as read."""
    breach = Supervisor.status_breach(links.state.read_status())
    if breach is not None:
        raise HardwareError(f"robot {links.state.endpoint} not ready, nothing was moved: {breach.detail}")
    servo_state = links.servo.read_state()
    if any(servo_state.faults):
        raise HardwareError(f"servo {links.servo.endpoint}: a drive reports a fault before the run")
    return servo_state


def _checks(run: RunState, servo_state: ServoState, recovering: bool) -> tuple[np.ndarray, Route]:
    """Where the robot stands (arm read now, wrist from `servo_state`); the route to the dock pose."""
    links, plan = run.links, run.plan
    q_now = np.concatenate([links.state.read_joints_rad(), run.coupling.discs_to_joints(servo_state.discs_rad)[0, 1:3]])
    if recovering:
        return q_now, Route([q_now, q_now], "none: the recovery starts where the robot stands")
    check_start_state(run.kin, plan, q_now)
    return q_now, safe_route(run.kin, plan.loaded, q_now, run.program.q_start)


def check_start_state(kin: Kinematics, plan: Plan, q_now: np.ndarray) -> None:
    """Refuse to move an instrument that is already in the body (HardwareError, exit 3, nothing moved)."""
    state = instrument_state(kin, plan.loaded, q_now)
    if not state.in_body:
        return
    if state.rcm_error_m <= START_RCM_M:
        raise HardwareError(
            f"the instrument is inside the body through the trocar ({state.rcm_error_m * 1e3:.2f} mm from it), as a "
            f"stopped run leaves it; nothing was moved: back it out with `suture run ... --recover`"
        )
    raise HardwareError(
        f"the instrument is inside the body {state.rcm_error_m * 1e3:.1f} mm away from the trocar: the trocar in the "
        f"task or the robot's pose is not what the task says; nothing was moved"
    )


def _drive(run: RunState, speed_fraction: float, route: Route, keeper: NodeKeeper) -> RunOutcome:
    links = run.links
    completed, breach = False, None
    try:
        links.servo.write_watchdog_s(links.servo_cfg.watchdog_s)  # the drives hold if this PC goes silent
        run.command_discs(links.servo.read_state().discs_rad.astype(float))  # hold where they are until told
        links.servo.enable(True)
        with run.wrist_fed():  # the drives fed on their own thread while the loops hold its lease
            breach = approach(run, speed_fraction, route)
            if breach is None:
                completed, breach = follow_path(run)
    except ListenNodeLeft as exc:
        breach = Breach("project_stopped", f"robot left its listen node ({exc})")
    except LogWriteError as exc:  # run.csv cannot be written (a full disk): stop rather than run unrecorded
        breach = Breach("log", str(exc))
    except HardwareError as exc:
        breach = Breach("link", str(exc))
    except KeyboardInterrupt:
        breach = Breach("interrupted", "interrupted by the operator")
    if breach is None:
        return _outcome(run, completed, None, None, None, [])
    return _stop(run, keeper, breach)


def _stop(run: RunState, keeper: NodeKeeper, breach: Breach) -> RunOutcome:
    """Stop the robot (the keeper feeding the node meanwhile) and report the breach's root cause."""
    stop_t = run.now()
    with signals_held(), keeper.feeding():
        notes = emergency_stop(run.links, run.settings, run.plan.robot.config.tm.stop_reply_timeout_s, run.pvt_open)
    breach = _root_cause(run, breach)
    stop_s = run.rows[-1][0] if run.rows else 0.0
    return _outcome(run, False, breach, stop_t, stop_s, notes)


def _root_cause(run: RunState, breach: Breach) -> Breach:
    """An E-stop or robot error also makes the project leave its listen node, and the listen link may tell
    first: once stopped, the robot's status names the cause that came first (nothing if it cannot be read)."""
    if breach.cause != "project_stopped":
        return breach
    try:
        status = run.links.state.read_status()
    except HardwareError:
        return breach
    first = Supervisor.status_breach(status)
    if first is None or first.cause not in ("estop", "robot_error"):
        return breach
    return Breach(first.cause, f"{first.detail}; then {breach.detail}")


def _outcome(run: RunState, completed: bool, breach, stop_t, stop_s, notes) -> RunOutcome:
    rows = run.rows
    if rows:
        s, q, w, te, re, ib = (np.array([r[i] for r in rows]) for i in range(6))
    else:
        s, q, w, te, re, ib = np.zeros(0), np.zeros((0, 8)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool)
    rate = (len(w) - 1) / (w[-1] - w[0]) if len(w) > 1 and w[-1] > w[0] else 0.0
    lst = run.links.listen
    packets = tuple(run.streamer.packet_points) if run.streamer is not None else ()
    return RunOutcome(completed, breach, stop_t, stop_s, notes, s, q.reshape(-1, 8), w, te, re, rate, ib.astype(bool),
                      lst.packets_sent if lst else 0, lst.longest_gap_s if lst else 0.0, packets)
