"""TM5-700 robot state over its Modbus TCP server (REFERENCE.md section 3, 0-based addresses).

Joint angles and the flange pose are float32 in deg and mm, high word first; this client returns SI
(rad, m) so nothing past the protocol edge sees degrees.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .modbus_link import ModbusLink
from .registers import registers_to_floats, registers_to_int32

# Input registers (function 04): 6 float32 each, 2 registers apiece.
REG_FLANGE_POSE = 7001  # X, Y, Z [mm], Rx, Ry, Rz [deg] in the base frame
REG_JOINT_ANGLES = 7013  # J1..J6 [deg]
REG_TCP_POSE = 7025
REG_JOINT_SPEEDS = 7913  # J1..J6 [deg/s]
REG_LAST_ERROR = 7320  # int32, high word first
# Discrete inputs (function 02).
DI_ERROR = 7201
DI_PROJECT_RUNNING = 7202
DI_PROJECT_PAUSED = 7204
DI_ESTOP = 7208
# Coils (function 05).
COIL_PLAY_PAUSE = 7104
COIL_STOP = 7105


class TmStatus(NamedTuple):
    """Robot status flags and the last error code."""

    error: bool
    project_running: bool
    estop: bool
    last_error_code: int


class TmStateClient:
    """Reads the TM's Modbus TCP state table (joint angles, flange pose, status)."""

    def __init__(self, host: str, port: int = 502, unit: int = 1, timeout_s: float = 1.0) -> None:
        self.host = host
        self.port = port
        self.unit = unit
        self._link = ModbusLink.tcp(host, port, timeout_s, "TM Modbus")

    @property
    def endpoint(self) -> str:
        return f"{self.host}:{self.port}"

    def connect(self) -> None:
        """Open the connection and read the joints once (a wrong protocol on the port fails here)."""
        self._link.connect()
        self.read_joints_rad()

    def read_joints_rad(self) -> np.ndarray:
        """Joint angles q1..q6 [rad]."""
        regs = self._link.read_input(REG_JOINT_ANGLES, 12, self.unit)
        deg = registers_to_floats(regs, 6, f"TM Modbus {self.endpoint} register {REG_JOINT_ANGLES}")
        return np.radians(np.array(deg, dtype=float))

    def read_joint_registers(self) -> list[int]:
        """The 12 raw joint-angle registers (to tell fresh feedback from a frozen table)."""
        return self._link.read_input(REG_JOINT_ANGLES, 12, self.unit)

    def read_flange_pose(self) -> np.ndarray:
        """Flange pose in the base frame: x, y, z [m], Rx, Ry, Rz [rad]."""
        regs = self._link.read_input(REG_FLANGE_POSE, 12, self.unit)
        v = registers_to_floats(regs, 6, f"TM Modbus {self.endpoint} register {REG_FLANGE_POSE}")
        return np.array([v[0] / 1e3, v[1] / 1e3, v[2] / 1e3] + [math.radians(a) for a in v[3:]], dtype=float)

    def read_status(self) -> TmStatus:
        """Error, project-running and E-stop flags and the last error code."""
        bits = self._link.read_discrete(DI_ERROR, DI_ESTOP - DI_ERROR + 1, self.unit)
        code = registers_to_int32(self._link.read_input(REG_LAST_ERROR, 2, self.unit))
        return TmStatus(
            error=bits[0],
            project_running=bits[DI_PROJECT_RUNNING - DI_ERROR],
            estop=bits[DI_ESTOP - DI_ERROR],
            last_error_code=code,
        )

    def stop_project(self) -> None:
        """Write the stop coil (7105): the last-resort stop when the listen node cannot be reached."""
        self._link.write_coil(COIL_STOP, True, self.unit)

    def close(self) -> None:
        """Close the connection."""
        self._link.close()
