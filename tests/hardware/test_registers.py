"""hardware.registers on pymodbus's converters: the registers of the struct packing it replaced, high word first."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from suturecli.errors import HardwareError
from suturecli.hardware.registers import (
    float32_to_registers,
    floats_to_registers,
    int32_to_registers,
    registers_to_float32,
    registers_to_floats,
    registers_to_int32,
)


def _old_float_regs(value: float) -> list[int]:  # hardware.registers before issue 18 part 4
    return list(struct.unpack(">HH", struct.pack(">f", value)))


def _old_int_regs(value: int) -> list[int]:
    return list(struct.unpack(">HH", struct.pack(">i", value)))


def test_float32_registers_equal_the_struct_packing() -> None:
    rng = np.random.default_rng(9)
    values = [*rng.normal(scale=10.0 ** rng.integers(-6, 6, 2000)), 0.0, -0.0, math.inf, -math.inf,
              3.4028234663852886e38, 1e-45, 180.0, -90.0]
    for v in values:
        regs = float32_to_registers(float(v))
        assert regs == _old_float_regs(float(v))
        assert registers_to_float32(regs) == struct.unpack(">f", struct.pack(">HH", *regs))[0]
    assert math.isnan(registers_to_float32(float32_to_registers(math.nan)))
    with pytest.raises(OverflowError):  # as struct.pack(">f") did: not silently clipped
        float32_to_registers(1e39)


def test_int32_registers_equal_the_struct_packing() -> None:
    rng = np.random.default_rng(10)
    for v in [*rng.integers(-(1 << 31), 1 << 31, 2000).tolist(), 0, -1, 1, (1 << 31) - 1, -(1 << 31)]:
        regs = int32_to_registers(v)
        assert regs == _old_int_regs(v)
        assert registers_to_int32(regs) == v
    for bad in (1 << 31, -(1 << 31) - 1):
        with pytest.raises(HardwareError, match=str(bad)):
            int32_to_registers(bad)


def test_high_word_comes_first() -> None:
    """TM's documented order: the register at the lower address holds the high 16 bits."""
    assert float32_to_registers(1.0) == [0x3F80, 0x0000]
    assert float32_to_registers(-2.5) == [0xC020, 0x0000]
    assert int32_to_registers(0x12345678) == [0x1234, 0x5678]
    assert int32_to_registers(-2) == [0xFFFF, 0xFFFE]
    assert registers_to_int32([0x0001, 0x0000]) == 65536
    assert registers_to_float32([0x3F80, 0x0000, 0x4000]) == 1.0  # a longer block: its first pair


def test_blocks_of_floats_round_trip_and_name_a_short_block() -> None:
    values = [0.5, -123.25, 1e-3, 7.0]
    regs = floats_to_registers(values)
    assert regs == [r for v in values for r in _old_float_regs(v)]
    back = registers_to_floats(regs, 4, "joints")
    assert back == [struct.unpack(">f", struct.pack(">f", v))[0] for v in values]
    assert registers_to_floats(regs, 1, "joints") == [0.5]  # one value is still a list
    assert registers_to_floats([], 0, "joints") == [] and floats_to_registers([]) == []
    with pytest.raises(HardwareError, match="joints: got 7 registers, expected 8"):
        registers_to_floats(regs[:7], 4, "joints")
