"""A loopback TM5-700 + EndoWrist servo emulator speaking the robot's three protocols.

- TMflow listen node (TCP): TMSCT scripts (PVT, PTP, QueueTag, StopAndClearBuffer, ScriptExit),
  TMSTA 00/01 and CPERR answers, the node's entry message, queue-tag pushes.
- TM Modbus TCP state table (joint angles, flange pose, status flags, last error, stop coil).
- Four disc drives over Modbus TCP (one unit id each, register map from the robot file).

Motion runs on an emulator clock `speed` times faster than the wall clock; joint limits come from
the robot's URDF (`load_robot(...).limits`), so there is one description of the arm.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import HardwareError, TaskError
from .emulator_listen import NODE_MESSAGE, ListenNode
from .emulator_modbus import DiscDrive, TmTable, servo_devices, tm_device
from .modbus_link import quiet_pymodbus
from .tm_motion import ERR_ESTOP, MotionQueue
from .tm_state import COIL_PLAY_PAUSE, COIL_STOP

if TYPE_CHECKING:
    from typing_extensions import Self

FAULT_KINDS = ("estop", "drop", "stall", "servo", "garble")
TICK_S = 0.002  # wall-clock period of the state update and the record


class Fault(NamedTuple):
    """A fault to inject `at_s` emulator seconds after the first motion starts."""

    kind: str
    at_s: float


def parse_fault(text: str) -> Fault:
    """Parse `KIND@SECONDS`, e.g. `estop@2.5`."""
    kind, sep, at = text.partition("@")
    if kind not in FAULT_KINDS or not sep:
        raise TaskError(f"--fault: {text!r} must be KIND@SECONDS with KIND one of {', '.join(FAULT_KINDS)}")
    try:
        at_s = float(at)
    except ValueError:
        raise TaskError(f"--fault: {at!r} in {text!r} is not a number of seconds") from None
    if not at_s >= 0.0:
        raise TaskError(f"--fault: time {at!r} must be >= 0 s")
    return Fault(kind, at_s)


class Emulator:
    """Loopback TM5-700 (listen node + Modbus state) and disc servos; `start()` serves in a thread.

    Args:
        robot: a loaded Robot, or a bundled robot name / robot YAML path.
        host: address to listen on (tests: always 127.0.0.1).
        tm_port, modbus_port, servo_port: ports; 0 picks a free one (read the attribute after start()).
        speed: emulated seconds per wall-clock second.
        record: CSV file of what was executed, t_s,q1..q8 [s, rad].
        faults: Fault(kind, at_s) or "kind@seconds", timed from the first motion.
    """

    def __init__(
        self,
        robot: Any,
        host: str = "127.0.0.1",
        tm_port: int = 0,
        modbus_port: int = 0,
        servo_port: int = 0,
        speed: float = 1.0,
        record: Path | str | None = None,
        faults: tuple[Fault | str, ...] | list[Fault | str] = (),
    ) -> None:
        from ..kinematics import Kinematics
        from ..robot import load_robot
        from .servo import CountScale, Coupling

        self.robot = load_robot(str(robot)) if isinstance(robot, (str, Path)) else robot
        cfg = self.robot.config
        if cfg.servo is None or cfg.coupling is None:
            raise TaskError(f"{self.robot.yaml_path}: the emulator needs the robot file's servo and coupling sections")
        if not speed > 0.0:
            raise TaskError(f"--speed: {speed} must be > 0")
        self.host, self.tm_port, self.modbus_port, self.servo_port = host, tm_port, modbus_port, servo_port
        self.speed = float(speed)
        self.record_path = Path(record) if record is not None else None
        self.faults = [parse_fault(f) if isinstance(f, str) else f for f in faults]
        self.servo_cfg, self.coupling, self.scale = cfg.servo, Coupling(cfg.coupling), CountScale.of(cfg.servo)
        lim = self.robot.limits
        self.motion = MotionQueue(np.zeros(6), lim.lower[:6].copy(), lim.upper[:6].copy(), lim.velocity[:6].copy())
        self.drives = [DiscDrive() for _ in range(4)]
        self._kin = Kinematics(self.robot)
        self._lock = threading.RLock()
        self.listen_mode = True
        self.table = TmTable()
        self._frozen: TmTable | None = None
        self._frozen_counts: list[int] | None = None
        self.garble = False
        self.events: list[tuple[float, str]] = []  # (emulator time [s], what happened), for tests and logs
        self._fired: set[int] = set()
        self._node = ListenNode(self)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._start_error: str | None = None
        self._t0 = 0.0
        self._servers: list[Any] = []
        self._record_fh: Any = None
        self._pose_key = b""
        self._tick_task: asyncio.Future | None = None
        self.set_joints_rad(np.zeros(8))

    # ----------------------------------------------------------------- public API
    def start(self) -> None:
        """Open the three servers (port 0 = a free port; the real ports land in the attributes)."""
        quiet_pymodbus()  # its own logs would flood a terminal
        if self.record_path is not None:
            from ..outputs import RowWriter

            try:
                self._record_fh = RowWriter(self.record_path, ["t_s", *[f"q{i}" for i in range(1, 9)]])
            except OSError as exc:
                raise TaskError(f"--record: cannot write {self.record_path} ({exc.strerror})") from None
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._run_loop, name="suture-emulator", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._start_error is not None or not self._ready.is_set():
            self.stop()
            raise HardwareError(self._start_error or f"emulator on {self.host}: servers did not start")

    def stop(self) -> None:
        """Close every server and connection, end the thread and close the record."""
        loop = self._loop
        if loop is not None and loop.is_running():
            fut = asyncio.run_coroutine_threadsafe(self._shutdown(), loop)
            # Shutting down: a half-closed socket must not keep the rest open.
            with contextlib.suppress(Exception):
                fut.result(5.0)
            loop.call_soon_threadsafe(loop.stop)
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        if self._record_fh is not None:
            self._record_fh.close()
            self._record_fh = None

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def now(self) -> float:
        """Emulator time [s] since start()."""
        return self.speed * (time.perf_counter() - self._t0)

    def set_joints_rad(self, q: np.ndarray) -> None:
        """Free-drive the arm by hand: 6 arm joints, or 8 with the wrist (q7 pitch, q8 yaw) [rad]."""
        q = np.asarray(q, dtype=float).ravel()
        if q.shape not in ((6,), (8,)):
            raise TaskError(f"set_joints_rad: expected 6 or 8 joint values, got {q.size}")
        with self._lock:
            self.motion.set_joints(q[:6])
            if q.size == 8:
                discs = self.coupling.wrist_to_discs(q[6], q[7], self.servo_cfg.grip_jaw_rad)[0]
                counts = self.scale.to_counts(discs)
                for d, c in zip(self.drives, counts):
                    d.actual_counts = float(c)
                    d.target_counts = int(c)
            self._refresh_table()

    def joints_rad(self) -> np.ndarray:
        """Current q1..q8 [rad]: the arm, and the wrist from the disc drives through the coupling."""
        with self._lock:
            return np.concatenate([self.motion.q, self._wrist_rad()])

    def set_listen(self, listening: bool) -> None:
        """Put the robot's project in (True) or out of (False) its listen node."""
        with self._lock:
            self.listen_mode = listening
        if listening and self._loop is not None:
            self._loop.call_soon_threadsafe(self._node.broadcast, "TMSCT", f"0,{NODE_MESSAGE}")

    def inject_error(self, code: int) -> None:
        """Put the controller in error with `code` (7201 set, 7320 = code, motion stopped), as a fault would."""
        with self._lock:
            self.motion.fault(int(code))
            self.events.append((self.now(), f"error 0x{int(code):X}"))

    # ----------------------------------------------------------------- state
    def _wrist_rad(self) -> np.ndarray:
        discs = self.scale.to_rad(np.array([round(d.actual_counts) for d in self.drives]))
        return self.coupling.discs_to_joints(discs)[0, 1:3]

    def _refresh_table(self) -> None:
        t = self.table
        t.joints_rad = self.motion.q.copy()
        t.speeds_rad_s = self.motion.velocity(self.now()) if self._t0 else np.zeros(6)
        key = t.joints_rad.tobytes()
        if key != self._pose_key:  # forward kinematics only when the arm moved: the tick runs at 1 kHz
            self._kin.pose(np.concatenate([self.motion.q, np.zeros(2)]))
            oMf = self._kin.data.oMf[self.robot.frame_ids["flange"]]
            t.flange_pose = np.concatenate([oMf.translation, Rotation.from_matrix(oMf.rotation).as_euler("xyz")])
            self._pose_key = key
        t.error = bool(self.motion.error_code) or t.estop
        t.last_error_code = self.motion.error_code

    def _update(self) -> None:
        """Advance motion and drives to now, fire due faults, push the queue tags reached."""
        with self._lock:
            t = self.now()
            dt = getattr(self, "_last_t", t)
            reached = self.motion.advance(t)
            step = max(t - dt, 0.0)
            self._last_t = t
            for d in self.drives:
                d.step(step, self.servo_cfg.max_speed_rad_s * self.servo_cfg.counts_per_rad)
            if self.motion.exit_requested:
                self.motion.exit_requested = False
                self.listen_mode = False
            self._fire_faults(t)
        for n in reached:
            self._node.broadcast("TMSTA", f"01,{n:02d},true")

    def _fire_faults(self, t: float) -> None:
        start = self.motion.moving_since
        if start is None:
            return
        for i, f in enumerate(self.faults):
            if i in self._fired or t < start + f.at_s:
                continue
            self._fired.add(i)
            self.events.append((t, f"fault {f.kind}"))
            if f.kind == "estop":
                self.table.estop = True
                self.table.project_running = False
                self.listen_mode = False
                self.motion.fault(ERR_ESTOP)
                self._refresh_table()
            elif f.kind == "drop":
                self._drop_all()
            elif f.kind == "stall":
                self._refresh_table()
                self._frozen = TmTable(**{k: (v.copy() if isinstance(v, np.ndarray) else v)
                                          for k, v in vars(self.table).items()})
                self._frozen_counts = [round(d.actual_counts) for d in self.drives]
            elif f.kind == "servo":
                for d in self.drives:
                    d.fault = True
            elif f.kind == "garble":
                self.garble = True

    def _shown_table(self) -> TmTable:
        self._update()
        with self._lock:
            self._refresh_table()
        return self._frozen if self._frozen is not None else self.table

    def _shown_counts(self, i: int) -> int | None:
        return None if self._frozen_counts is None else self._frozen_counts[i]

    def _on_coil(self, address: int, value: bool) -> None:
        with self._lock:
            if address == COIL_STOP and value:
                self.motion.stop(self.now())
                self.table.project_running = False
                self.listen_mode = False
                self.events.append((self.now(), "stop coil"))
            elif address == COIL_PLAY_PAUSE and value and not self.table.project_running and not self.table.estop:
                self.table.project_running = True
                self.motion.error_code = 0
                self.set_listen(True)

    def _stop_motion(self, why: str) -> None:
        with self._lock:
            self.motion.stop(self.now())
            self.events.append((self.now(), why))

    # ----------------------------------------------------------------- asyncio side
    def _run_loop(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        asyncio.set_event_loop(loop)
        try:
            loop.run_until_complete(self._open())
        except (HardwareError, OSError, RuntimeError) as exc:  # reported to start() as one line
            self._start_error = str(exc) if isinstance(exc, HardwareError) else f"emulator on {self.host}: {exc}"
            loop.run_until_complete(self._shutdown())  # close the servers that did open
            loop.close()
            self._loop = None
            self._ready.set()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            loop.close()

    async def _open(self) -> None:
        from pymodbus.server import ModbusTcpServer

        try:
            srv = await asyncio.start_server(self._node.serve, self.host, self.tm_port)
        except OSError as exc:
            raise HardwareError(f"listen node {self.host}:{self.tm_port}: {exc.strerror}") from None
        self._servers.append(srv)
        self.tm_port = srv.sockets[0].getsockname()[1]
        for attr, device in (
            ("modbus_port", tm_device(self.robot.config.tm.modbus_unit, self._shown_table, self._on_coil)),
            ("servo_port", servo_devices(self.servo_cfg, self.drives, self._shown_counts)),
        ):
            port = getattr(self, attr)
            mb = ModbusTcpServer(device, address=(self.host, port))
            try:
                await mb.serve_forever(background=True)  # pymodbus raises RuntimeError when it cannot listen
            except RuntimeError:
                mb.transport = None
            if mb.transport is None:
                raise HardwareError(f"Modbus {self.host}:{port}: cannot listen (port in use?)")
            self._servers.append(mb)
            setattr(self, attr, mb.transport.sockets[0].getsockname()[1])
        self._tick_task = asyncio.ensure_future(self._tick())

    async def _shutdown(self) -> None:
        if self._tick_task is not None:
            self._tick_task.cancel()
        self._node.close_all()
        for srv in self._servers:
            if hasattr(srv, "shutdown"):
                await srv.shutdown()
            else:
                srv.close()
                await srv.wait_closed()

    async def _tick(self) -> None:
        while True:
            self._update()
            if self._record_fh is not None:
                with self._lock:
                    self._record_fh.write([self.now(), *self.motion.q, *self._wrist_rad()])
            await asyncio.sleep(TICK_S)

    def _drop_all(self) -> None:
        self._node.close_all()
        for srv in self._servers[1:]:
            for conn in list(getattr(srv, "active_connections", {}).values()):
                conn.close()
