"""Register maps of the emulator's two Modbus servers (TM state table and the disc drives), as pymodbus devices.

pymodbus does the Modbus framing and addressing; an `action` hook fills the registers from the
emulator's state on every read and takes the writes (stop coil, servo enable and targets).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..hardware import tm_state as tm
from ..hardware.registers import floats_to_registers, int32_to_registers, registers_to_int32
from ..model.robot import ServoRegisters, ServoSection

FC_READ_COILS, FC_READ_DI, FC_READ_HR, FC_READ_IR = 1, 2, 3, 4
FC_WRITES = (5, 6, 15, 16)


@dataclass
class TmTable:
    """What the TM's Modbus table shows: SI values, converted to deg/mm here at the protocol edge."""

    joints_rad: np.ndarray = field(default_factory=lambda: np.zeros(6))
    speeds_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(6))
    flange_pose: np.ndarray = field(default_factory=lambda: np.zeros(6))  # x, y, z [m], Rx, Ry, Rz [rad]
    error: bool = False
    project_running: bool = True
    estop: bool = False
    last_error_code: int = 0

    _registers: tuple[bytes, dict[int, int]] | None = field(default=None, repr=False, compare=False)

    def input_registers(self) -> dict[int, int]:
        """Address -> value of every input register the table defines (converted again only when a value
        changed: 30 floats through pymodbus's converter take ~0.2 ms, on every read of a client's loop)."""
        key = b"".join((self.joints_rad.tobytes(), self.speeds_rad_s.tobytes(), self.flange_pose.tobytes(),
                        int(self.last_error_code).to_bytes(8, "little", signed=True)))
        if self._registers is None or self._registers[0] != key:
            self._registers = (key, self._convert())
        return self._registers[1]

    def _convert(self) -> dict[int, int]:
        pose = np.concatenate([self.flange_pose[:3] * 1e3, np.degrees(self.flange_pose[3:])])
        out: dict[int, int] = {}
        for base, values in (
            (tm.REG_BASE_POSE, pose),  # the emulated project keeps the robot base and no tool
            (tm.REG_FLANGE_POSE, pose),
            (tm.REG_JOINT_ANGLES, np.degrees(self.joints_rad)),
            (tm.REG_TCP_POSE, pose),
            (tm.REG_JOINT_SPEEDS, np.degrees(self.speeds_rad_s)),
        ):
            for i, r in enumerate(floats_to_registers(values)):
                out[base + i] = r
        for i, r in enumerate(int32_to_registers(int(self.last_error_code))):
            out[tm.REG_LAST_ERROR + i] = r
        return out

    def discrete_inputs(self) -> dict[int, bool]:
        return {
            tm.DI_ERROR: self.error,
            tm.DI_PROJECT_RUNNING: self.project_running,
            tm.DI_PROJECT_PAUSED: False,
            tm.DI_ESTOP: self.estop,
        }


def _fill_words(regs: list[int], start: int, values: dict[int, int]) -> None:
    for addr, v in values.items():
        i = addr - start
        if 0 <= i < len(regs):
            regs[i] = v


def _fill_bits(regs: list[int], start_word: int, bits: dict[int, bool]) -> None:
    # Bit blocks hold 16 bits per register, bit 0 first; start_word is the block's first register.
    for addr, on in bits.items():
        i = addr // 16 - start_word
        if 0 <= i < len(regs):
            mask = 1 << (addr % 16)
            regs[i] = (regs[i] | mask) if on else (regs[i] & ~mask)


def tm_device(unit: int, table: Callable[[], TmTable], on_coil: Callable[[int, bool], None]) -> Any:
    """A pymodbus device with the TM's state table; `table()` gives the current (or frozen) values."""
    from pymodbus.simulator import DataType, SimData, SimDevice

    async def action(fc: int, start: int, address: int, count: int, regs: list[int], values: Any) -> None:
        if fc in FC_WRITES and values is not None:
            for i, v in enumerate(values):
                on_coil(address + i, bool(v))
        elif fc == FC_READ_IR:
            _fill_words(regs, start, table().input_registers())
        elif fc == FC_READ_DI:
            _fill_bits(regs, start, table().discrete_inputs())

    bits = DataType.BITS
    words = DataType.REGISTERS
    return SimDevice(
        unit,
        simdata=(
            [SimData(tm.COIL_PLAY_PAUSE, count=2, values=False, datatype=bits)],
            [SimData(7200, count=16, values=False, datatype=bits)],
            [SimData(9000, count=1000, values=0, datatype=words)],
            [
                SimData(tm.REG_BASE_POSE, count=tm.REG_FLANGE_POSE + 12 - tm.REG_BASE_POSE, values=0, datatype=words),
                SimData(tm.REG_LAST_ERROR, count=2, values=0, datatype=words),
                SimData(tm.REG_JOINT_SPEEDS, count=12, values=0, datatype=words),
            ],
        ),
        action=action,
    )


def refuse_block_reads(sending: bool, pdu: Any) -> Any:
    """pymodbus `trace_pdu` hook of the status-block-refused quirk: a request for more than one discrete input
    is answered with exception 2 (illegal data address), as a controller that maps 7206 as a coil may."""
    if not sending and pdu.function_code == FC_READ_DI and pdu.count > 1:
        from pymodbus.constants import ExcCodes
        from pymodbus.pdu import ExceptionResponse

        async def refused(context: Any, device_id: int) -> Any:
            return ExceptionResponse(FC_READ_DI, ExcCodes.ILLEGAL_ADDRESS)

        pdu.datastore_update = refused  # this one request only
    return pdu


@dataclass
class DiscDrive:
    """One emulated disc drive's registers: enable, target, profile speed, fault, command watchdog (positions:
    the emulator).

    The watchdog restarts on every target write and on enabling; when it runs out the drive holds
    (as enable := 0) and sets its status bit until it is enabled again.
    """

    enabled: bool = False
    target_counts: int = 0
    fault: bool = False
    watchdog_s: float = 0.0  # 0 = off
    last_command_s: float = 0.0  # emulator time of the last target write or enable
    watchdog_tripped: bool = False
    disabled_at_s: float | None = None  # emulator time a client last wrote enable := 0 (for the event log)
    speed_counts_s: float = float("inf")  # profile speed to the target [counts/s] (the speed register, if any)
    holding: dict[int, int] = field(default_factory=dict)

    @property
    def following(self) -> bool:
        """Whether the drive moves toward its target (enabled, no fault)."""
        return self.enabled and not self.fault

    def watchdog_due_s(self, speed: float = 1.0) -> float:
        """Emulator time at which the watchdog runs out (inf when off or not enabled).

        The watchdog counts wall-clock silence: on an emulator running `speed` x, that is speed x watchdog_s
        of emulator time.
        """
        if not self.enabled or self.watchdog_s <= 0.0:
            return float("inf")
        return self.last_command_s + self.watchdog_s * speed

    def trip_watchdog(self, enable_register: int) -> None:
        """No command within the watchdog time: hold, as enable := 0 does, and say so in the status."""
        self.enabled = False
        self.holding[enable_register] = 0
        self.watchdog_tripped = True

    def write(self, regs: ServoRegisters, address: int, values: list[int], now_s: float) -> None:
        """Take a register write from a client at emulator time now_s."""
        written = range(address, address + len(values))
        for k, v in enumerate(values):
            self.holding[address + k] = int(v)
        if regs.target in written or regs.target + 1 in written:
            self.target_counts = registers_to_int32([self.holding.get(regs.target, 0),
                                                     self.holding.get(regs.target + 1, 0)])
            self.last_command_s = now_s
        if regs.watchdog in written:
            self.watchdog_s = self.holding[regs.watchdog] / 1000.0
        if regs.speed is not None and regs.speed in written:
            self.speed_counts_s = float(self.holding[regs.speed])
        if regs.enable in written:
            enabled = bool(self.holding[regs.enable])
            if enabled:
                self.watchdog_tripped = False
                self.last_command_s = now_s
            elif self.enabled:
                self.disabled_at_s = now_s
            self.enabled = enabled

    def status(self, regs: ServoRegisters) -> int:
        """The status register: fault and watchdog bits."""
        return (regs.fault_mask if self.fault else 0) | (regs.watchdog_mask if self.watchdog_tripped else 0)


def servo_devices(
    cfg: ServoSection, drives: list[DiscDrive], shown_counts: Callable[[int], int], clock: Callable[[], float]
) -> list[Any]:
    """Four pymodbus devices (unit ids from the robot file) with the servo register map.

    `shown_counts(i)` gives the position drive i reports; `clock()` the emulator time of a write.
    """
    from pymodbus.simulator import DataType, SimData, SimDevice

    r = cfg.registers
    n_hold = max(r.enable, r.target + 1, r.watchdog, r.speed or 0) + 1
    n_in = max(r.actual + 1, r.status) + 1

    async def action(i: int, fc: int, start: int, address: int, count: int, regs: list[int], values: Any) -> None:
        d = drives[i]
        if fc in FC_WRITES and values is not None:
            d.write(r, address, [int(v) for v in values], clock())
        elif fc == FC_READ_IR:
            words = dict(enumerate(int32_to_registers(shown_counts(i)), start=r.actual))
            words[r.status] = d.status(r)
            _fill_words(regs, start, words)
        elif fc == FC_READ_HR:
            _fill_words(regs, start, d.holding)

    devices = []
    for i, unit in enumerate(cfg.units):
        devices.append(
            SimDevice(
                unit,
                simdata=(
                    [SimData(0, count=16, values=False, datatype=DataType.BITS)],
                    [SimData(0, count=16, values=False, datatype=DataType.BITS)],
                    [SimData(0, count=n_hold, values=0, datatype=DataType.REGISTERS)],
                    [SimData(0, count=n_in, values=0, datatype=DataType.REGISTERS)],
                ),
                action=functools.partial(action, i),
            )
        )
    return devices
