"""Modbus register encoding: float32 and int32 as two 16-bit registers, high word first (big-endian).

The TM5's Modbus server documents its float32 and int32 items (joint angles, flange pose, last error code)
as two registers, high word first, big-endian bytes; the servo map of robots/README.md uses the same order.
pymodbus moves the registers and converts them (`convert_to_registers` / `convert_from_registers`, with
word_order="big" spelled out); this module names the two types the project uses and checks sizes, so the
emulator (server side) and the clients agree on one definition.
"""

from __future__ import annotations

from collections.abc import Sequence

from pymodbus.client.mixin import ModbusClientMixin

from ..errors import HardwareError

_FLOAT32, _INT32 = ModbusClientMixin.DATATYPE.FLOAT32, ModbusClientMixin.DATATYPE.INT32
_to_registers, _from_registers = ModbusClientMixin.convert_to_registers, ModbusClientMixin.convert_from_registers


def float32_to_registers(value: float) -> list[int]:
    """Two registers [high, low] of an IEEE-754 float32."""
    return _to_registers(float(value), _FLOAT32, word_order="big")


def registers_to_float32(regs: Sequence[int]) -> float:
    """The float32 held in two registers [high, low]."""
    return float(_from_registers(list(regs[:2]), _FLOAT32, word_order="big"))


def int32_to_registers(value: int) -> list[int]:
    """Two registers [high, low] of a signed 32-bit integer."""
    if not -(1 << 31) <= value < (1 << 31):
        raise HardwareError(f"value {value} does not fit a signed 32-bit register pair")
    return _to_registers(int(value), _INT32, word_order="big")


def registers_to_int32(regs: Sequence[int]) -> int:
    """The signed 32-bit integer held in two registers [high, low]."""
    return int(_from_registers(list(regs[:2]), _INT32, word_order="big"))


def floats_to_registers(values: Sequence[float]) -> list[int]:
    """Consecutive float32 values, two registers each."""
    return _to_registers([float(v) for v in values], _FLOAT32, word_order="big") if len(values) else []


def registers_to_floats(regs: Sequence[int], count: int, where: str) -> list[float]:
    """`count` float32 values from consecutive register pairs; `where` names the block in errors."""
    if len(regs) < 2 * count:
        raise HardwareError(f"{where}: got {len(regs)} registers, expected {2 * count}")
    if count <= 0:
        return []
    values = _from_registers(list(regs[: 2 * count]), _FLOAT32, word_order="big")
    return [float(v) for v in values] if isinstance(values, list) else [float(values)]
