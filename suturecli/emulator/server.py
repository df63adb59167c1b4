"""A loopback TM5-700 + EndoWrist servo emulator speaking the robot's three protocols.

- TMflow listen node (TCP): TMSCT scripts (PVT in one piece or streamed, PTP, QueueTag,
  StopAndClearBuffer, ScriptExit), TMSTA 00/01 and CPERR answers, the node's entry message and its
  data timeout, queue-tag pushes.
- TM Modbus TCP state table (joint angles and speeds, flange pose, status flags, last error, stop coil).
- Four disc drives over Modbus TCP (one unit id each, register map from the robot file), with their
  command watchdog.

The controller itself (motion, joints, drives, faults, node state) is `controller.EmulatedController`;
this module serves it: a TCP server for the listen node and two pymodbus servers, on one asyncio thread.

The emulator stands in for a controller and drives that have their own CPUs, and its clock is the wall
clock: a serving thread kept waiting by other work on this PC would take packets late, fire the data
timeout and the drives' watchdog on packets already sent, and answer state reads late. So its thread asks
for SCHED_FIFO (`realtime_priority`, as `suture run`'s control loop does) and says in `scheduling` what it got.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import gc
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import HardwareError, SutureError, TaskError
from ..hardware.modbus_link import quiet_pymodbus
from ..hardware.realtime import realtime_priority
from .controller import ARM_MODES, EmulatedController
from .faults import FAULT_KINDS, Fault, parse_fault
from .modbus_devices import refuse_block_reads, servo_devices, tm_device
from .quirks import QUIRKS, Quirks, parse_quirks

if TYPE_CHECKING:
    from typing_extensions import Self

__all__ = ["ARM_MODES", "FAULT_KINDS", "QUIRKS", "Emulator", "Fault", "Quirks", "parse_fault", "parse_quirks"]

TICK_S = 0.002  # wall-clock period of the state update and the record
# SCHED_FIFO of the serving thread: above the control loop's (run.realtime_priority, 80), since the controller it
# stands in for never waits for the control PC's software
REALTIME_PRIORITY = 90


class Emulator(EmulatedController):
    """Loopback TM5-700 (listen node + Modbus state) and disc servos; `start()` serves in a thread.

    Args (robot, speed, faults, arm and listen_data_timeout_s as in `EmulatedController`):
        host: address to listen on (tests: always 127.0.0.1).
        tm_port, modbus_port, servo_port: ports; 0 picks a free one (read the attribute after start()).
        record: CSV file of the joints the arm reached, t_s,q1..q8 [s, rad].
        realtime_priority: SCHED_FIFO priority of the serving thread (0 = normal priority); what the OS
            granted is in `scheduling` once started.
        quirks: a Quirks, or `--quirk` texts such as ["no-tag-push", "slow-stop-reply:0.2"] (quirks.py).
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
        arm: str = "servo",
        listen_data_timeout_s: float | None = None,
        quirks: Quirks | list[str] | tuple[str, ...] = (),
        realtime_priority: int = REALTIME_PRIORITY,
    ) -> None:
        quirks = quirks if isinstance(quirks, Quirks) else parse_quirks(list(quirks))
        super().__init__(robot, speed, faults, arm, listen_data_timeout_s, quirks)
        self.host, self.tm_port, self.modbus_port, self.servo_port = host, tm_port, modbus_port, servo_port
        self.record_path = Path(record) if record is not None else None
        self._ready = threading.Event()
        self._start_error: SutureError | None = None
        self._servers: list[Any] = []
        self._record_fh: Any = None
        self._tick_task: asyncio.Future | None = None
        self.realtime_priority = int(realtime_priority)
        self.scheduling = ""  # what the serving thread got (realtime_priority's line), once started

    def start(self) -> None:
        """Open the three servers (port 0 = a free port; the real ports land in the attributes)."""
        quiet_pymodbus()  # its own logs would flood a terminal
        if self.record_path is not None:
            from ..files.writers import RowWriter

            try:
                self._record_fh = RowWriter(self.record_path, ["t_s", *[f"q{i}" for i in range(1, 9)]])
            except OSError as exc:
                raise TaskError(f"--record: cannot write {self.record_path} ({exc.strerror})") from None
        with self._lock:
            self._t0 = time.perf_counter()
            self._sim_t = self.motion.t = 0.0
            for d in self.drives:
                d.last_command_s = 0.0
        self._thread = threading.Thread(target=self._run_loop, name="suture-emulator", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._start_error is not None or not self._ready.is_set():
            self.stop()
            raise self._start_error or HardwareError(f"emulator on {self.host}: servers did not start")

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

    def _run_loop(self) -> None:
        with realtime_priority(self.realtime_priority, "emulator", "realtime_priority",
                               "stalls of this PC delay the emulated controller") as self.scheduling:
            self._serve()

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        asyncio.set_event_loop(loop)
        try:
            loop.run_until_complete(self._open())
        except (SutureError, OSError, RuntimeError) as exc:  # reported to start() as one line
            self._start_error = exc if isinstance(exc, SutureError) else HardwareError(f"emulator on {self.host}: {exc}")
            loop.run_until_complete(self._shutdown())  # close the servers that did open
            loop.close()
            self._loop = None
            self._ready.set()
            return
        # Everything so far (the robot model, the imports) out of later collections: a full one over that heap
        # pauses this thread for ~0.2 s (hardware/realtime.py), longer than the watchdog it emulates. (No
        # collection first: in a test's process that would walk the test's whole heap at every start.)
        gc.freeze()
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            loop.close()

    async def _open(self) -> None:
        from pymodbus.server import ModbusTcpServer

        try:
            srv = await asyncio.start_server(self._node.serve, self.host, self.tm_port)
        except OSError as exc:  # a port in use, or an address this machine does not have: the user's choice
            why = "in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise TaskError(f"--tm-port: cannot listen on {self.host}:{self.tm_port} ({why}); choose "
                            f"another port, or 0 for any free one") from None
        self._servers.append(srv)
        self.tm_port = srv.sockets[0].getsockname()[1]
        refuse = refuse_block_reads if self.quirks.status_block_refused else None
        for attr, option, device, trace in (
            ("modbus_port", "--modbus-port", tm_device(self.robot.config.tm.modbus_unit, self._shown_table,
                                                       self._on_coil), refuse),
            ("servo_port", "--servo-port", servo_devices(self.servo_cfg, self.drives, self._shown_counts,
                                                         self._drive_clock), None),
        ):
            port = getattr(self, attr)
            mb = ModbusTcpServer(device, address=(self.host, port), trace_pdu=trace)
            try:
                await mb.serve_forever(background=True)  # pymodbus raises RuntimeError when it cannot listen
            except RuntimeError:
                mb.transport = None
            if mb.transport is None:
                raise TaskError(f"{option}: cannot listen on {self.host}:{port} (in use?); choose another port, "
                                f"or 0 for any free one")
            self._servers.append(mb)
            setattr(self, attr, mb.transport.sockets[0].getsockname()[1])
        self._tick_task = asyncio.ensure_future(self._tick())

    def _drive_clock(self) -> float:
        """Emulator time of a drive register write, after bringing the drives up to it."""
        self._update()
        return self.now()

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
                    self._record_fh.write([self._sim_t, *self.arm.x, *self._wrist_joints()[1:3]])
            await asyncio.sleep(TICK_S)

    def _drop_all(self) -> None:
        self._node.close_all()
        for srv in self._servers[1:]:
            for conn in list(getattr(srv, "active_connections", {}).values()):
                conn.close()
