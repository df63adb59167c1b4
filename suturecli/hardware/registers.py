"""Modbus register encoding: float32 and int32 as two 16-bit registers, high word first (big-endian).

pymodbus moves the registers; this module only turns numbers into register values and back, so the
emulator (server side) and the clients agree on one definition.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from ..errors import HardwareError


def float32_to_registers(value: float) -> list[int]:
    """Two registers [high, low] of an IEEE-754 float32."""
    hi, lo = struct.unpack(">HH", struct.pack(">f", value))
    return [hi, lo]


def registers_to_float32(regs: Sequence[int]) -> float:
    """The float32 held in two registers [high, low]."""
    return struct.unpack(">f", struct.pack(">HH", regs[0], regs[1]))[0]


def int32_to_registers(value: int) -> list[int]:
    """Two registers [high, low] of a signed 32-bit integer."""
    if not -(1 << 31) <= value < (1 << 31):
        raise HardwareError(f"value {value} does not fit a signed 32-bit register pair")
    hi, lo = struct.unpack(">HH", struct.pack(">i", value))
    return [hi, lo]


def registers_to_int32(regs: Sequence[int]) -> int:
    """The signed 32-bit integer held in two registers [high, low]."""
    return struct.unpack(">i", struct.pack(">HH", regs[0], regs[1]))[0]


def floats_to_registers(values: Sequence[float]) -> list[int]:
    """Consecutive float32 values, two registers each."""
    out: list[int] = []
    for v in values:
        out.extend(float32_to_registers(float(v)))
    return out


def registers_to_floats(regs: Sequence[int], count: int, where: str) -> list[float]:
    """`count` float32 values from consecutive register pairs; `where` names the block in errors."""
    if len(regs) < 2 * count:
        raise HardwareError(f"{where}: got {len(regs)} registers, expected {2 * count}")
    return [registers_to_float32(regs[2 * i : 2 * i + 2]) for i in range(count)]
