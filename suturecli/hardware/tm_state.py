"""TM5-700 robot state over its Modbus TCP server (docs/hardware.md "Modbus", 0-based addresses).

Joint angles and poses are float32 in deg and mm, high word first; this client returns SI (rad, m) so
nothing past the protocol edge sees degrees. The discrete inputs are read one address at a time unless
commissioning found a block read accepted: one FC02 block over 7201..7208 spans 7206, a coil in the
vendor's map. One lock serialises the calls: a keep-alive thread may read the status while the run waits.
"""

from __future__ import annotations

import math
import threading
from typing import NamedTuple

import numpy as np

from .modbus_link import ModbusLink
from .registers import registers_to_floats, registers_to_int32

# Input registers (function 04): 6 float32 each, 2 registers apiece.
REG_BASE_POSE = 7001  # X, Y, Z [mm], Rx, Ry, Rz [deg]: the flange in the *current* base, no tool
REG_FLANGE_POSE = 7037  # the flange in the robot base [mm, deg]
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

    def __init__(self, host: str, port: int = 502, unit: int = 1, timeout_s: float = 1.0,
                 status_block_read: bool = False) -> None:
        self.host = host
        self.port = port
        self.unit = unit
        self.status_block_read = status_block_read
        self._link = ModbusLink.tcp(host, port, timeout_s, "TM Modbus")
        self._lock = threading.Lock()

    @property
    def endpoint(self) -> str:
        return f"{self.host}:{self.port}"

    def connect(self) -> None:
        """Open the connection and read the joints once (a wrong protocol on the port fails here)."""
        with self._lock:
            self._link.connect()
        self.read_joints_rad()

    def read_joints_rad(self) -> np.ndarray:
        """Joint angles q1..q6 [rad]."""
        regs = self.read_joint_registers()
        deg = registers_to_floats(regs, 6, f"TM Modbus {self.endpoint} register {REG_JOINT_ANGLES}")
        return np.radians(np.array(deg, dtype=float))

    def read_joint_registers(self) -> list[int]:
        """The 12 raw joint-angle registers (to tell fresh feedback from a frozen table)."""
        with self._lock:
            return self._link.read_input(REG_JOINT_ANGLES, 12, self.unit)

    def _read_pose(self, address: int) -> np.ndarray:
        with self._lock:
            regs = self._link.read_input(address, 12, self.unit)
        v = registers_to_floats(regs, 6, f"TM Modbus {self.endpoint} register {address}")
        return np.array([v[0] / 1e3, v[1] / 1e3, v[2] / 1e3] + [math.radians(a) for a in v[3:]], dtype=float)

    def read_flange_pose(self) -> np.ndarray:
        """Flange pose in the robot base frame (7037): x, y, z [m], Rx, Ry, Rz [rad]."""
        return self._read_pose(REG_FLANGE_POSE)

    def read_base_pose(self) -> np.ndarray:
        """Flange pose in the current base, no tool (7001): x, y, z [m], Rx, Ry, Rz [rad]."""
        return self._read_pose(REG_BASE_POSE)

    def read_status(self) -> TmStatus:
        """Error, project-running and E-stop flags and the last error code."""
        with self._lock:
            if self.status_block_read:
                bits = self._link.read_discrete(DI_ERROR, DI_ESTOP - DI_ERROR + 1, self.unit)
                error, running, estop = bits[0], bits[DI_PROJECT_RUNNING - DI_ERROR], bits[DI_ESTOP - DI_ERROR]
            else:
                error, running, estop = (self._link.read_discrete(a, 1, self.unit)[0]
                                         for a in (DI_ERROR, DI_PROJECT_RUNNING, DI_ESTOP))
            # the error code matters only with the error flag set: one read fewer per sample otherwise
            code = registers_to_int32(self._link.read_input(REG_LAST_ERROR, 2, self.unit)) if error else 0
        return TmStatus(error=error, project_running=running, estop=estop, last_error_code=code)

    def stop_project(self) -> None:
        """Write the stop coil (7105): the last-resort stop when the listen node cannot be reached."""
        with self._lock:
            self._link.write_coil(COIL_STOP, True, self.unit)

    def close(self) -> None:
        """Close the connection."""
        self._link.close()
