"""The three connections of a run (listen node, TM Modbus, servos) and where they point."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import HardwareError
from .servo import ServoClient
from .tm_listen import TmListenClient
from .tm_state import TmStateClient


@dataclass
class Endpoints:
    """Where the robot and the servos are."""

    host: str
    tm_port: int
    modbus_port: int
    servo: str  # HOST:PORT or a serial device


@dataclass
class Links:
    """Open connections of one run; connect() opens all three or raises HardwareError naming the one."""

    ep: Endpoints
    servo_cfg: Any
    tm_unit: int
    read_timeout_s: float = 0.5  # a state read slower than the feedback bound is itself a breach
    status_block_read: bool = False  # commissioning found one FC02 block over 7201..7208 accepted
    listen: TmListenClient | None = None
    state: TmStateClient | None = None
    servo: ServoClient | None = None

    def connect(self) -> None:
        """Open all three (the listen node first: `connect_listen`, then `connect_state_and_servo`)."""
        self.connect_listen()
        self.connect_state_and_servo()

    def connect_listen(self) -> None:
        """The listen node, checked with TMSTA 00 and with the keep-alive script (refused: nothing moves)."""
        from .tm_script import KEEPALIVE

        self.listen = TmListenClient(self.ep.host, self.ep.tm_port, timeout_s=1.0)
        self.listen.connect()
        try:
            self.listen.send_script([KEEPALIVE])
        except HardwareError as exc:
            raise HardwareError(f"{exc}: the listen node does not take the keep-alive script (docs/hardware.md "
                                f"\"Keeping the node fed\"); nothing was moved") from None

    def connect_state_and_servo(self) -> None:
        self.state = TmStateClient(self.ep.host, self.ep.modbus_port, unit=self.tm_unit,
                                   timeout_s=self.read_timeout_s, status_block_read=self.status_block_read)
        self.state.connect()
        self.servo = ServoClient.open(self.ep.servo, self.servo_cfg)

    def close(self) -> None:
        for link in (self.listen, self.state, self.servo):
            if link is not None:
                link.close()
