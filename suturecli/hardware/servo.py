"""EndoWrist disc servos: the joint-to-disc coupling, counts, and a Modbus client for the four drives.

Discs a4..a7 drive roll, pitch and the two blades (docs/hardware.md "2. The EndoWrist"). Joint 6 of the arm rolls
the whole instrument, so the roll disc is held at zero; q7 = wrist pitch, q8 = wrist yaw, and the jaw
is held at the robot file's grip angle.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Callable
from typing import NamedTuple, TypeVar

import numpy as np

from ..errors import HardwareError, InfeasibleError, TaskError, Where
from ..model.robot import CouplingSection, ServoSection
from .modbus_link import ModbusLink
from .registers import int32_to_registers, registers_to_int32

DISC_NAMES = ("roll disc a4", "pitch disc a5", "blade disc a6", "blade disc a7")

F = TypeVar("F", bound=Callable)


def _locked(method: F) -> F:
    """The method runs holding the client's lock (`ServoClient.exclusive`)."""
    @functools.wraps(method)
    def run(self, *args, **kwargs):
        with self.exclusive:
            return method(self, *args, **kwargs)
    return run  # type: ignore[return-value]


class Coupling:
    """a = M (roll, pitch, yaw, jaw) and its exact inverse (so a round trip returns the joints)."""

    def __init__(self, section: CouplingSection) -> None:
        self.M = np.array(section.joint_to_disc, dtype=float)
        self.M_inv = np.linalg.inv(self.M)

    def wrist_to_discs(self, pitch: np.ndarray, yaw: np.ndarray, jaw: float) -> np.ndarray:
        """Disc angles (N, 4) [rad] for wrist angles q7, q8 (N,) [rad], roll 0, jaw held."""
        pitch = np.atleast_1d(np.asarray(pitch, dtype=float))
        yaw = np.atleast_1d(np.asarray(yaw, dtype=float))
        q = np.stack([np.zeros_like(pitch), pitch, yaw, np.full_like(pitch, jaw)], axis=1)
        return q @ self.M.T

    def discs_to_joints(self, discs: np.ndarray) -> np.ndarray:
        """(roll, pitch, yaw, jaw) (N, 4) [rad] of disc angles (N, 4) [rad]."""
        return np.atleast_2d(np.asarray(discs, dtype=float)) @ self.M_inv.T


class CountScale(NamedTuple):
    """Encoder scale of the drives: counts = zero + round(angle * counts_per_rad)."""

    counts_per_rad: float
    zero: np.ndarray  # (4,) counts at disc angle 0

    @classmethod
    def of(cls, servo: ServoSection) -> CountScale:
        return cls(float(servo.counts_per_rad), np.array(servo.zero_counts, dtype=np.int64))

    def to_counts(self, discs_rad: np.ndarray) -> np.ndarray:
        """Integer counts (4,) of disc angles (4,) [rad]."""
        return self.zero + np.rint(np.asarray(discs_rad, dtype=float) * self.counts_per_rad).astype(np.int64)

    def to_rad(self, counts: np.ndarray) -> np.ndarray:
        """Disc angles (4,) [rad] of counts (4,)."""
        return (np.asarray(counts, dtype=np.int64) - self.zero) / self.counts_per_rad


def check_disc_path(discs: np.ndarray, t: np.ndarray, servo: ServoSection) -> None:
    """Raise InfeasibleError naming the disc, time and value if a disc path leaves travel or speed limits."""
    lim = servo.disc_limit_rad
    k, j = np.unravel_index(int(np.argmax(np.abs(discs))), discs.shape)
    if abs(discs[k, j]) > lim:
        raise InfeasibleError(
            f"servo: {DISC_NAMES[j]} needs {math.degrees(discs[k, j]):.1f} deg at t = {t[k]:.3f} s, beyond "
            f"servo.disc_limit_rad +-{math.degrees(lim):.1f} deg", "wrist_limit", Where(time_s=float(t[k])))
    if len(t) > 1:
        speed = np.abs(np.diff(discs, axis=0)) / np.diff(t)[:, None]
        k, j = np.unravel_index(int(np.argmax(speed)), speed.shape)
        if speed[k, j] > servo.max_speed_rad_s:
            raise InfeasibleError(
                f"servo: {DISC_NAMES[j]} needs {speed[k, j]:.2f} rad/s at t = {t[k]:.3f} s, above "
                f"servo.max_speed_rad_s {servo.max_speed_rad_s:g} rad/s", "speed", Where(time_s=float(t[k])))


class ServoState(NamedTuple):
    """Measured disc angles [rad], which drives report a fault, and which the command watchdog holds."""

    discs_rad: np.ndarray
    faults: tuple[bool, bool, bool, bool]
    watchdog_held: tuple[bool, bool, bool, bool] = (False, False, False, False)


class ServoClient:
    """The four disc drives over Modbus: enable, target, actual position, fault status.

    One bus, two threads (the loop reads, the wrist feed writes): every method holds the client's lock, so
    their Modbus transactions never interleave on the link; `with client.exclusive:` holds it across several calls.
    """

    def __init__(self, link: ModbusLink, servo: ServoSection) -> None:
        self._link = link
        self.cfg = servo
        self.scale = CountScale.of(servo)
        self.exclusive = threading.RLock()
        self._watchdog_ms: int | None = None  # what this client wrote to the watchdog registers

    @classmethod
    def open(cls, spec: str, servo: ServoSection) -> ServoClient:
        """Connect to `HOST:PORT` (Modbus TCP) or a serial device path such as /dev/ttyUSB0 (RTU)."""
        if is_serial_device(spec):
            link = ModbusLink.rtu(spec, servo.baudrate, servo.timeout_s, "servo")
        else:
            host, port = parse_host_port(spec, servo.port, "--servo")
            link = ModbusLink.tcp(host, port, servo.timeout_s, "servo")
        link.connect()
        client = cls(link, servo)
        client.read_state()  # a wrong protocol or a missing drive fails here, before any motion
        return client

    @property
    def endpoint(self) -> str:
        return self._link.endpoint

    @_locked
    def enable(self, on: bool = True) -> None:
        """Let every drive follow its target (on) or stop and hold where it is (off)."""
        for unit in self.cfg.units:
            self._link.write_registers(self.cfg.registers.enable, [1 if on else 0], unit)

    @property
    def has_profile_speed(self) -> bool:
        """Whether the drives take a profile speed with each target (`servo.registers.speed`)."""
        return self.cfg.registers.speed is not None

    @_locked
    def write_targets(self, discs_rad: np.ndarray, speed_rad_s: np.ndarray | None = None) -> None:
        """Command disc angles (4,) [rad], each reached at `speed_rad_s` (4,) [rad/s] where the drives take a
        profile speed (None: at `servo.max_speed_rad_s`, what a drive without one does).

        Target and speed go in one write per drive when the map puts them next to each other (a watchdog
        register between them is written with the value this client set), so a drive never moves to a new
        target at the previous target's speed; otherwise the speed is written first.
        """
        counts = self.scale.to_counts(discs_rad)
        speeds = self.speed_counts(speed_rad_s)
        for k, (unit, c) in enumerate(zip(self.cfg.units, counts)):
            for address, values in self._target_writes(int(c), None if speeds is None else int(speeds[k])):
                self._link.write_registers(address, values, unit)

    def speed_counts(self, speed_rad_s: np.ndarray | None) -> np.ndarray | None:
        """Profile speeds [counts/s] (uint16, at least 1) for the speed register, None without one."""
        if not self.has_profile_speed:
            return None
        top = float(self.cfg.max_speed_rad_s)
        v = np.full(4, top) if speed_rad_s is None else np.minimum(np.abs(np.asarray(speed_rad_s, float)), top)
        return np.clip(np.ceil(v * float(self.cfg.counts_per_rad)), 1, 0xFFFF).astype(np.int64)

    def _target_writes(self, counts: int, speed: int | None) -> list[tuple[int, list[int]]]:
        """(address, values) of the writes that set one drive's target (and speed)."""
        regs = self.cfg.registers
        words = dict(enumerate(int32_to_registers(counts), start=regs.target))
        if speed is None or regs.speed is None:
            return [(regs.target, [words[regs.target], words[regs.target + 1]])]
        words[regs.speed] = speed
        if self._watchdog_ms is not None:
            words.setdefault(regs.watchdog, self._watchdog_ms)
        lo, hi = min(regs.target, regs.speed), max(regs.target + 1, regs.speed)
        if all(a in words for a in range(lo, hi + 1)):
            return [(lo, [words[a] for a in range(lo, hi + 1)])]
        return [(regs.speed, [speed]), (regs.target, [words[regs.target], words[regs.target + 1]])]

    @_locked
    def read_state(self) -> ServoState:
        """Actual disc angles and fault flags of the four drives."""
        regs = self.cfg.registers
        lo = min(regs.actual, regs.status)
        n = max(regs.actual + 2, regs.status + 1) - lo
        counts, faults, held = [], [], []
        for unit in self.cfg.units:
            block = self._link.read_input(lo, n, unit)
            counts.append(registers_to_int32(block[regs.actual - lo : regs.actual - lo + 2]))
            faults.append(bool(block[regs.status - lo] & regs.fault_mask))
            held.append(bool(block[regs.status - lo] & regs.watchdog_mask))
        return ServoState(self.scale.to_rad(np.array(counts)), tuple(faults), tuple(held))  # type: ignore[arg-type]

    @_locked
    def read_watchdog_s(self) -> tuple[float, float, float, float]:
        """Each drive's command watchdog [s] (0 = off), read from its watchdog register (ms)."""
        reg = self.cfg.registers.watchdog
        return tuple(self._link.read_holding(reg, 1, unit)[0] / 1000.0 for unit in self.cfg.units)  # type: ignore[return-value]

    @_locked
    def write_watchdog_s(self, watchdog_s: float) -> None:
        """Set every drive's command watchdog [s] (whole ms, 0 = off) and check it reads back.

        Raises HardwareError naming the drive and register if a drive keeps another value.
        """
        ms = round(watchdog_s * 1000.0)
        if not 0 <= ms <= 0xFFFF or abs(ms - watchdog_s * 1000.0) > 1e-6:
            raise TaskError(f"servo watchdog {watchdog_s:g} s is not a whole number of ms in 0..65.535 s")
        reg = self.cfg.registers.watchdog
        for unit in self.cfg.units:
            self._link.write_registers(reg, [ms], unit)
        self._watchdog_ms = ms
        for i, got in enumerate(self.read_watchdog_s()):
            if round(got * 1000.0) != ms:
                raise HardwareError(
                    f"servo {self.endpoint}: {DISC_NAMES[i]} (unit {self.cfg.units[i]}) keeps watchdog "
                    f"{got * 1e3:.0f} ms in register {reg} after {ms} ms was written"
                )

    def hold(self) -> None:
        """Stop every disc where it is now (enable := 0).

        Not `target := actual`: with stale feedback that would drive the discs back to an old position.
        """
        self.enable(False)

    @_locked
    def close(self) -> None:
        """Close the link."""
        self._link.close()


def is_serial_device(spec: str) -> bool:
    """Whether a --servo value names a serial device (RTU) rather than HOST[:PORT] (TCP)."""
    return spec.startswith("/") or spec.upper().startswith("COM")


def check_servo_spec(spec: str) -> None:
    """Raise TaskError naming --servo if the value is neither a device path nor HOST[:PORT]."""
    if not is_serial_device(spec):
        parse_host_port(spec, 502, "--servo")


def parse_host_port(spec: str, default_port: int, option: str) -> tuple[str, int]:
    """Split `HOST[:PORT]`; a malformed spec is a TaskError (bad usage) naming the option."""
    host, sep, port_text = spec.rpartition(":")
    if not sep:
        return spec, default_port
    try:
        port = int(port_text)
    except ValueError:
        raise TaskError(f"{option}: port {port_text!r} in {spec!r} is not a number") from None
    if not 1 <= port <= 65535 or not host:
        raise TaskError(f"{option}: {spec!r} is not HOST:PORT with a port 1..65535")
    return host, port

