"""The emulated TM5-700 controller and EndoWrist disc drives, advanced on the emulator clock.

Motion runs on an emulator clock `speed` times faster than the wall clock, in control cycles of the
robot file's `response.cycle_s`. With `arm="servo"` (default) the joints and discs follow their commands
through the position loops of `arm` (parameters: robot file `response`); with `arm="ideal"` they are
exactly where they are commanded and stops act at once. Joint limits come from the robot's URDF
(`load_robot(...).limits`), so there is one description of the arm.

The emulated project loops every exit of its Listen node back into it: after `ScriptExit()`, a priority
`ScriptExit(0)` or a data timeout the node is entered again once the arm is at rest, and the entry message
goes to the clients connected then. The timeouts on link silence (the node's data timeout, the drives'
command watchdog) count wall-clock time whatever `speed` is: they watch the network, not the motion.
`quirks` switches the points the TM documentation leaves open (quirks.py); the node's own state is in
node_flow.py.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import TaskError
from ..hardware.tm_state import COIL_PLAY_PAUSE, COIL_STOP
from .arm import ServoLoop, brake_reference, profile_reference, rate_limited_reference
from .faults import Fault, fire_due_faults, parse_fault
from .listen_node import ListenNode
from .modbus_devices import DiscDrive, TmTable
from .motion_queue import MotionQueue
from .node_flow import NodeFlow
from .quirks import Quirks

ARM_MODES = ("ideal", "servo")
ARM_SETTLE_RAD = 1e-7  # below float32 deg resolution on Modbus (1e-7 relative at ~100 deg)
DISC_SETTLE_COUNTS = 0.01


class EmulatedController(NodeFlow):
    """The emulated TM5-700 controller and disc drives: motion queue, joint dynamics, listen-node state,
    faults and the state tables; no sockets (`server.Emulator` serves it on the three protocols).

    Args:
        robot: a loaded Robot, or a bundled robot name / robot YAML path.
        speed: emulated seconds per wall-clock second (the timeouts on link silence stay in wall-clock time).
        faults: Fault(kind, at_s[, joint]) or "kind@seconds" / "stick:J@seconds", timed from the first motion.
        arm: "servo" (joints and discs through their position loops) or "ideal" (exactly as commanded).
        listen_data_timeout_s: the listen node's data timeout [s of wall-clock silence], 0 = off; None: the
            robot file's `tm.listen_data_timeout_s` (the `data-timeout:S` quirk overrides both).
        quirks: the controller's answers to what the documentation leaves open (default: none).
    """

    def __init__(
        self,
        robot: Any,
        speed: float = 1.0,
        faults: tuple[Fault | str, ...] | list[Fault | str] = (),
        arm: str = "servo",
        listen_data_timeout_s: float | None = None,
        quirks: Quirks | None = None,
    ) -> None:
        from ..hardware.servo import CountScale, Coupling
        from ..model.kinematics import Kinematics
        from ..model.robot import load_robot

        self.robot = load_robot(str(robot)) if isinstance(robot, (str, Path)) else robot
        cfg = self.robot.config
        if cfg.servo is None or cfg.coupling is None:
            raise TaskError(f"{self.robot.yaml_path}: the emulator needs the robot file's servo and coupling sections")
        if not speed > 0.0:
            raise TaskError(f"--speed: {speed} must be > 0")
        if arm not in ARM_MODES:
            raise TaskError(f"--arm: {arm!r} must be one of {', '.join(ARM_MODES)}")
        timeout = cfg.tm.listen_data_timeout_s if listen_data_timeout_s is None else float(listen_data_timeout_s)
        quirks = quirks if quirks is not None else Quirks()
        timeout = timeout if quirks.data_timeout_s is None else quirks.data_timeout_s
        if not (math.isfinite(timeout) and timeout >= 0.0):
            raise TaskError(f"listen_data_timeout_s: {timeout} must be >= 0 s (0 = off)")
        self.speed = float(speed)
        self.arm_mode = arm
        self.data_timeout_s = timeout
        self.quirks = quirks
        self.faults = [parse_fault(f) if isinstance(f, str) else f for f in faults]
        self.servo_cfg, self.coupling, self.scale = cfg.servo, Coupling(cfg.coupling), CountScale.of(cfg.servo)
        self.cycle_s = float(cfg.response.cycle_s)
        lim = self.robot.limits
        servo_arm = arm == "servo"
        arm_resp, disc_resp = cfg.response.arm, cfg.response.discs
        self.motion = MotionQueue(
            np.zeros(6), lim.lower[:6].copy(), lim.upper[:6].copy(), lim.velocity[:6].copy(),
            stop_decel=np.array(arm_resp.stop_decel_rad_s2) if servo_arm else None, join_points=quirks.packet_join_points,
        )
        self.arm = ServoLoop(np.zeros(6), arm_resp.bandwidth_hz, arm_resp.damping_ratio,
                             np.array(arm_resp.accel_limit_rad_s2), lim.velocity[:6], ARM_SETTLE_RAD)
        cpr = float(cfg.servo.counts_per_rad)
        self._disc_vmax = cfg.servo.max_speed_rad_s * cpr  # [counts/s]
        self._disc_amax = disc_resp.accel_limit_rad_s2 * cpr  # [counts/s^2]
        self.discs = ServoLoop(np.zeros(4), disc_resp.bandwidth_hz, disc_resp.damping_ratio, self._disc_amax,
                               self._disc_vmax, DISC_SETTLE_COUNTS)
        self._disc_ref, self._disc_ref_v = np.zeros(4), np.zeros(4)
        # The drives power up with their watchdog off (register 0); `suture run` writes servo.watchdog_s.
        # A drive with a profile-speed register powers up with it at the drive's speed limit.
        regs, top = cfg.servo.registers, int(self._disc_vmax)
        self.drives = [DiscDrive(holding={regs.watchdog: 0, **({} if regs.speed is None else {regs.speed: top})},
                                 speed_counts_s=float(top)) for _ in range(4)]
        self._wrist_stuck = np.full(4, np.nan)  # (roll, pitch, yaw, jaw) held by a stuck wrist joint
        self._kin = Kinematics(self.robot)
        self._lock = threading.RLock()
        self.listen_mode = True
        self.table = TmTable()
        self._frozen: TmTable | None = None
        self._frozen_counts: list[int] | None = None
        self.garble = False
        self.events: list[tuple[float, str]] = []  # (emulator time [s], what happened), for tests and logs
        self.queue_depths: list[tuple[float, float]] = []  # (time, PVT seconds queued) after each script
        self._fired: dict[int, float] = {}  # fault index -> emulator time it fired
        self._node = ListenNode(self)
        self._loop: asyncio.AbstractEventLoop | None = None  # the server's event loop, once serving
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._sim_t = 0.0  # emulator time the simulated state is at
        rest = (np.zeros(6), np.zeros(6))
        self._cmd = (rest, rest)  # commands (q, v) of the last two cycles: the joints act one cycle late
        self._last_packet_s: float | None = None  # arms the data timeout (None: no packet since entry)
        self._updated_at = 0.0  # emulator time of the last state update (to tell the emulator's own stalls)
        self._reenter = False  # the node was left and the project flow loops back into it
        self._posts: list[tuple[str, str]] = []
        self._pose_key = b""
        self.set_joints_rad(np.zeros(8))

    def now(self) -> float:
        """Emulator time [s] since start()."""
        return self.speed * (time.perf_counter() - self._t0) if self._t0 else 0.0

    def set_joints_rad(self, q: np.ndarray) -> None:
        """Free-drive the arm by hand: 6 arm joints, or 8 with the wrist (q7 pitch, q8 yaw) [rad]."""
        q = np.asarray(q, dtype=float).ravel()
        if q.shape not in ((6,), (8,)):
            raise TaskError(f"set_joints_rad: expected 6 or 8 joint values, got {q.size}")
        with self._lock:
            self.motion.set_joints(q[:6])
            self.arm.reset(q[:6])
            self._cmd = ((q[:6].copy(), np.zeros(6)),) * 2
            if q.size == 8:
                discs = self.coupling.wrist_to_discs(q[6], q[7], self.servo_cfg.grip_jaw_rad)[0]
                counts = self.scale.to_counts(discs).astype(float)
                self.discs.reset(counts)
                self._disc_ref, self._disc_ref_v = counts.copy(), np.zeros(4)
                for d, c in zip(self.drives, counts):
                    d.target_counts = int(c)
                self._wrist_stuck = np.where(np.isnan(self._wrist_stuck), np.nan, self._wrist_joints(raw=True))
            self._refresh_table()

    def joints_rad(self) -> np.ndarray:
        """Current q1..q8 [rad] the arm has reached: the arm joints, and the wrist from the discs."""
        with self._lock:
            return np.concatenate([self.arm.x, self._wrist_joints()[1:3]])

    def queued_ahead_s(self) -> float:
        """Seconds of PVT motion queued in the controller ahead of now (what a client keeps in flight)."""
        with self._lock:
            return self.motion.pvt_ahead_s(self._sim_t)

    def inject_error(self, code: int) -> None:
        """Put the controller in error with `code` (7201 set, 7320 = code, motion stopped), as a fault would."""
        with self._lock:
            self.motion.fault(int(code))
            self.events.append((self.now(), f"error 0x{int(code):X}"))

    # ----------------------------------------------------------------- simulation
    def _update(self) -> None:
        """Advance controller, arm and drives to now, fire due faults, push what the clients must hear."""
        with self._lock:
            t = self.now()
            self._forgive_stall(t)
            if self.arm_mode == "servo":
                n = int((t - self._sim_t) / self.cycle_s + 1e-9)
                for _ in range(n):
                    self._cycle(self._sim_t + self.cycle_s)
            else:
                self._ideal_to(t)
            if self.motion.events:
                self.events += self.motion.events
                self.motion.events.clear()
            for i, d in enumerate(self.drives):
                if d.disabled_at_s is not None:
                    self.events.append((d.disabled_at_s, f"servo hold: disc drive {i + 1} (enable := 0)"))
                    d.disabled_at_s = None
            fire_due_faults(self, self._sim_t)
        self._flush_posts()

    def _cycle(self, tk: float) -> None:
        """One control cycle ending at tk: the joints act on the previous cycle's command (one cycle late)."""
        dt = tk - self._sim_t
        self._deadlines(tk)
        # The state is at the previous cycle; the joints act on the command of the cycle before that.
        q_cmd, v_cmd = self._cmd[0]
        self.arm.step(q_cmd, v_cmd, dt)
        self._reached(self.motion.advance(tk))
        self._cmd = (self._cmd[1], (self.motion.q.copy(), self.motion.v.copy()))
        self._step_drives(dt)
        self._sim_t = tk
        self._flow(tk)

    def _step_drives(self, dt: float) -> None:
        """One cycle of the four drives: profile generator (or braking while held), then the position loop."""
        follow = np.array([d.following for d in self.drives])
        targets = np.array([d.target_counts for d in self.drives], dtype=float)
        ref, ref_v = self._disc_ref, self._disc_ref_v
        if ref_v.any() or not np.array_equal(ref[follow], targets[follow]):
            moved, moved_v = profile_reference(ref, ref_v, targets, self._disc_speeds(), self._disc_amax, dt)
            held, held_v = brake_reference(ref, ref_v, self._disc_amax, dt)
            self._disc_ref, self._disc_ref_v = np.where(follow, moved, held), np.where(follow, moved_v, held_v)
        self.discs.step(self._disc_ref, self._disc_ref_v, dt)

    def _disc_speeds(self) -> np.ndarray:
        """Each drive's profile speed [counts per emulator second]: the one written (`servo.registers.speed`), at
        most its limit. A client writes it against its own clock, as it times the watchdog: on an emulator at
        `speed` x that is 1/speed of it in emulator time, so the discs keep pace with the arm."""
        return np.minimum(np.array([d.speed_counts_s for d in self.drives]) / self.speed, self._disc_vmax)

    def _ideal_to(self, t: float) -> None:
        """The ideal arm: exactly the command; the discs at their speed limit; deadlines fired on time."""
        while True:
            due = min(t, self._next_deadline())
            dt = max(due - self._sim_t, 0.0)
            self._reached(self.motion.advance(due))
            self.arm.x, self.arm.xd = self._stuck_arm(self.motion.q.copy()), self.motion.v.copy()
            speeds = self._disc_speeds()
            for i, d in enumerate(self.drives):
                if d.following:
                    self.discs.x[i] = rate_limited_reference(self.discs.x[i], d.target_counts, speeds[i], dt)[0]
            self._disc_ref = self.discs.x.copy()
            self._sim_t = max(due, self._sim_t)
            self._deadlines(due)
            self._flow(due)
            if due >= t:
                return

    def _stuck_arm(self, q: np.ndarray) -> np.ndarray:
        stuck = self.arm.stuck_at
        return np.where(np.isnan(stuck), q, stuck)

    def _next_deadline(self) -> float:
        return min([self._data_deadline()] + [d.watchdog_due_s(self.speed) for d in self.drives])

    def _deadlines(self, t: float) -> None:
        """Fire the data timeout and the drives' watchdogs that are due by t."""
        if t >= self._data_deadline() - 1e-12:
            self._reached(self.motion.advance(t))  # tags passed before the timeout are still reported
            if not self.quirks.exit_keeps_motion:
                self.motion.stop(t)
            self._leave_node(f"data timeout, no packet for {self.data_timeout_s:g} s (fail path)")
        for i, d in enumerate(self.drives):
            if t >= d.watchdog_due_s(self.speed) - 1e-12:
                d.trip_watchdog(self.servo_cfg.registers.enable)
                self.events.append((t, f"servo watchdog: disc drive {i + 1} holds, no command for {d.watchdog_s:g} s"))

    # ----------------------------------------------------------------- state shown to clients
    def _wrist_joints(self, raw: bool = False) -> np.ndarray:
        """(roll, pitch, yaw, jaw) [rad] of the discs; a stuck wrist joint keeps its value (unless raw)."""
        discs = self.scale.to_rad(np.rint(self.discs.x).astype(np.int64))
        joints = self.coupling.discs_to_joints(discs)[0]
        return joints if raw else np.where(np.isnan(self._wrist_stuck), joints, self._wrist_stuck)

    def _disc_counts(self) -> np.ndarray:
        """Counts (4,) the drives report: where the discs are, or where a stuck wrist joint holds them."""
        if np.all(np.isnan(self._wrist_stuck)):
            return np.rint(self.discs.x).astype(np.int64)
        return self.scale.to_counts(self.coupling.M @ self._wrist_joints())

    def _refresh_table(self) -> None:
        t = self.table
        t.joints_rad = self.arm.x.copy()
        t.speeds_rad_s = self.arm.xd.copy()
        key = t.joints_rad.tobytes()
        if key != self._pose_key:  # forward kinematics only when the arm moved: the tick runs at 500 Hz
            self._kin.pose(np.concatenate([t.joints_rad, np.zeros(2)]))
            oMf = self._kin.data.oMf[self.robot.frame_ids["flange"]]
            t.flange_pose = np.concatenate([oMf.translation, pin.rpy.matrixToRpy(oMf.rotation)])  # Rz Ry Rx, as TM
            self._pose_key = key
        t.error = bool(self.motion.error_code) or t.estop
        t.last_error_code = self.motion.error_code

    def _shown_table(self) -> TmTable:
        self._update()
        with self._lock:
            self._refresh_table()
        return self._frozen if self._frozen is not None else self.table

    def _shown_counts(self, i: int) -> int:
        with self._lock:
            return int(self._disc_counts()[i]) if self._frozen_counts is None else self._frozen_counts[i]

    def _on_coil(self, address: int, value: bool) -> None:
        with self._lock:
            if address == COIL_STOP and value:
                self.motion.stop(self._sim_t)
                self.table.project_running = False
                self.listen_mode = self._reenter = False
                self.events.append((self.now(), "stop coil"))
            elif address == COIL_PLAY_PAUSE and value and not self.table.project_running and not self.table.estop:
                self.table.project_running = True
                self.motion.error_code = 0
                self.set_listen(True)

    def _stop_motion(self, why: str, option: str = "") -> None:
        """A StopAndClearBuffer: option "" (plain), "0", "1" or "2"; with the stop0-current-packet quirk
        options 0 and 1 clear only the packet being executed."""
        with self._lock:
            self.motion.stop(self._sim_t, current_only=self.quirks.stop0_current_packet and option in ("0", "1"))
            self.events.append((self.now(), why))

    def _after_script(self) -> None:
        """Log how much PVT motion is queued once a script has been taken (the client's look-ahead)."""
        with self._lock:
            self.queue_depths.append((self._sim_t, self.motion.pvt_ahead_s(self._sim_t)))

    def _drop_all(self) -> None:
        """Drop every client connection (the `drop` fault): the server does it."""
        self._node.close_all()
