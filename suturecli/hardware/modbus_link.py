"""A thin synchronous pymodbus client whose every failure is a HardwareError naming endpoint and register.

Modbus framing is pymodbus's job; this wrapper only adds one-line errors and the endpoint text.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Sequence
from typing import Any

from pymodbus.exceptions import ModbusException

from ..errors import HardwareError

# What pymodbus and pyserial raise on a dead link (pyserial's SerialException is an OSError).
LINK_ERRORS = (ModbusException, OSError, ValueError)


def quiet_pymodbus() -> None:
    """Keep pymodbus's own log lines off the terminal: its failures reach the user as HardwareError lines."""
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)


class ModbusLink:
    """One Modbus connection (TCP, or RTU on a serial device) with errors that name what failed."""

    def __init__(self, client: Any, endpoint: str, what: str) -> None:
        self._client = client
        self.endpoint = endpoint
        self.what = what

    @classmethod
    def tcp(cls, host: str, port: int, timeout_s: float, what: str) -> ModbusLink:
        """A Modbus TCP link to host:port (not yet connected)."""
        from pymodbus.client import ModbusTcpClient

        quiet_pymodbus()
        client = ModbusTcpClient(host, port=port, timeout=timeout_s, retries=0, reconnect_delay=0)
        return cls(client, f"{host}:{port}", what)

    @classmethod
    def rtu(cls, device: str, baudrate: int, timeout_s: float, what: str) -> ModbusLink:
        """A Modbus RTU link on a serial device such as /dev/ttyUSB0 (not yet connected)."""
        try:
            import serial  # noqa: F401  (pymodbus needs pyserial for RTU)
        except ImportError:
            raise HardwareError(f"{what} {device}: Modbus RTU needs pyserial (pip install pyserial)") from None
        from pymodbus.client import ModbusSerialClient

        quiet_pymodbus()
        client = ModbusSerialClient(device, baudrate=baudrate, timeout=timeout_s, retries=0, reconnect_delay=0)
        return cls(client, device, what)

    def connect(self) -> None:
        """Open the connection or raise HardwareError naming the endpoint."""
        try:
            ok = self._client.connect()
        except LINK_ERRORS as exc:
            raise HardwareError(f"{self.what} {self.endpoint}: cannot connect ({exc})") from None
        if not ok:
            raise HardwareError(f"{self.what} {self.endpoint}: cannot connect (refused or unreachable)")

    def close(self) -> None:
        """Close the connection (safe to call twice)."""
        # Closing a dead socket must never mask the error that killed it.
        with contextlib.suppress(*LINK_ERRORS):
            self._client.close()

    def _call(self, op: str, address: int, unit: int, func: Any, **kw: Any) -> Any:
        try:
            rr = func(address, device_id=unit, **kw)
        except LINK_ERRORS as exc:
            raise HardwareError(
                f"{self.what} {self.endpoint}: {op} at register {address} (unit {unit}) failed ({_brief(exc)})"
            ) from None
        if rr.isError():
            raise HardwareError(
                f"{self.what} {self.endpoint}: {op} at register {address} (unit {unit}) refused ({rr})"
            )
        return rr

    def read_input(self, address: int, count: int, unit: int) -> list[int]:
        """Function 04: `count` input registers from `address`."""
        rr = self._call("read input registers", address, unit, self._client.read_input_registers, count=count)
        return list(rr.registers[:count])

    def read_holding(self, address: int, count: int, unit: int) -> list[int]:
        """Function 03: `count` holding registers from `address`."""
        rr = self._call("read holding registers", address, unit, self._client.read_holding_registers, count=count)
        return list(rr.registers[:count])

    def read_discrete(self, address: int, count: int, unit: int) -> list[bool]:
        """Function 02: `count` discrete inputs from `address`."""
        rr = self._call("read discrete inputs", address, unit, self._client.read_discrete_inputs, count=count)
        return [bool(b) for b in rr.bits[:count]]

    def accepts_discrete_read(self, address: int, count: int, unit: int) -> bool:
        """Whether the device answers function 02 for `count` inputs from `address` (False: a Modbus exception
        reply, e.g. 2 for a block that spans an address it maps otherwise); a dead link raises HardwareError."""
        try:
            rr = self._client.read_discrete_inputs(address, device_id=unit, count=count)
        except LINK_ERRORS as exc:
            raise HardwareError(f"{self.what} {self.endpoint}: read discrete inputs at register {address} "
                                f"(unit {unit}) failed ({_brief(exc)})") from None
        return not rr.isError()

    def write_registers(self, address: int, values: Sequence[int], unit: int) -> None:
        """Function 16: write consecutive holding registers."""
        self._call("write registers", address, unit, self._client.write_registers, values=list(values))

    def write_coil(self, address: int, value: bool, unit: int) -> None:
        """Function 05: write one coil."""
        self._call("write coil", address, unit, self._client.write_coil, value=value)


def _brief(exc: Exception) -> str:
    """pymodbus messages run long; keep the part after its `[Connection]`-style tag, one short line."""
    text = " ".join(str(exc).split())
    if "] " in text:
        text = text.split("] ", 1)[1]
    text = text.split(": ", 1)[1] if text.startswith("ModbusTcpClient") and ": " in text else text
    return text[:90] + ("..." if len(text) > 90 else "")
