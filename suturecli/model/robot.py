"""Robot files: the robot YAML (calibration and hardware settings) and the URDF it points to.

The URDF is the one kinematic and dynamic description (docs/method.md "1. The instrument and its points"); the YAML's `tool`
section only patches the two calibrated fixed joints before Pinocchio or PyBullet reads it.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import TaskError
from ..files.yaml_reader import load_mapping
from ..spec.resources import resolve_robot_file
from ..spec.validation import Real, Vec3, format_validation_error

ARM_JOINTS = ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6")
WRIST_JOINTS = ("wrist_pitch", "wrist_yaw")
JOINT_NAMES = ARM_JOINTS + WRIST_JOINTS
FRAME_NAMES = ("flange", "instrument_base", "shaft_end", "jaw_tip")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ToolSection(_Section):
    adapter_length_m: Real | None = Field(default=None, gt=0.0, lt=0.5)
    jaw_tip_offset_m: Vec3 | None = None


class CommissionedSection(_Section):
    """What `suture commission` measured on this controller (its commission.json keys) and when.

    null: not measurable there (e.g. no data timeout within 3 s). See docs/hardware.md.
    """

    date: str = Field(pattern=r"^\d{4}-\d{2}-\d{2}", description="when it was measured (ISO 8601, UTC)")
    tmsta_keeps_node_alive: bool | None = Field(description="TMSTA packets count as data for the data timeout")
    data_timeout_s: Real | None = Field(ge=0.0, description="measured Listen-node data timeout [s]")
    node_exit_stops_motion: bool | None = Field(description="leaving the listen node stops queued motion")
    node_exit_stop_s: Real | None = Field(ge=0.0, description="last packet to the arm at rest when silent [s]")
    stop_clear_all_option: int | None = Field(ge=0, le=2, description="StopAndClearBuffer option clearing all")
    stop_reply_s: Real | None = Field(ge=0.0, description="reply time of a stop [s]")
    tag_push: bool = Field(description="reached queue tags are pushed unasked")
    stale_tags_after_stop: bool = Field(description="a stopped motion's tags are reported done later")
    min_points_per_packet: int | None = Field(ge=1, description="fewest PVT points per packet joined without rest")
    status_block_read: bool = Field(description="one Modbus read of discrete inputs 7201..7208 is accepted")
    ok: bool = Field(description="the dead-man stop works on this controller")


class TmSection(_Section):
    """The TM5-700's TMflow listen node and Modbus state server (docs/hardware.md)."""

    listen_port: int = Field(default=5890, ge=1, le=65535, description="listen-node TCP port")
    modbus_port: int = Field(default=502, ge=1, le=65535, description="Modbus TCP state server port")
    modbus_unit: int = Field(default=1, ge=0, le=255, description="Modbus unit id of the state table")
    pvt_dt_unit: str = Field(default="s", pattern="^(s|ms)$", description="PVTPoint segment-time unit: s or ms")
    min_segment_s: Real = Field(default=0.025, gt=0.0, le=1.0, description="shortest PVT segment sent [s]")
    approach_speed_fraction: Real = Field(default=0.1, gt=0.0, le=1.0, description="PTP speed to the start pose")
    listen_data_timeout_s: Real = Field(
        default=0.1,
        ge=0.0,
        le=60.0,
        description="data timeout set in the TMflow Listen node [s]: that long without a packet, the node leaves "
        "by its fail path and queued motion stops; 0 = off (then a dead control PC does not stop the arm)",
    )
    stop_reply_timeout_s: Real = Field(
        default=0.3,
        gt=0.0,
        le=5.0,
        description="after a stop is sent, the arm must be at rest (Modbus joints) within this [s]; only if it still "
        "moves is the TMflow project stopped (coil 7105), which `--recover` cannot undo",
    )
    commissioned: CommissionedSection | None = Field(
        default=None, description="written by `suture commission --write`; null: not commissioned")


class ServoRegisters(_Section):
    """Per-drive Modbus register map (0-based): the same on each of the four disc drives (assumed generic map)."""

    enable: int = Field(default=0, ge=0, le=65535, description="holding register, 1 = follow target, 0 = hold")
    target: int = Field(default=1, ge=0, le=65534, description="holding registers, int32 counts, high word first")
    watchdog: int = Field(
        default=3, ge=0, le=65535, description="holding register, command watchdog [ms] (uint16), 0 = off"
    )
    speed: int | None = Field(
        default=None,
        ge=0,
        le=65535,
        description="holding register, profile speed [counts/s] (uint16) the drive moves to its target at; "
        "null: the drives have none and reach each target at their own speed limit",
    )
    actual: int = Field(default=0, ge=0, le=65534, description="input registers, int32 counts, high word first")
    status: int = Field(default=2, ge=0, le=65535, description="input register, bit field")
    fault_mask: int = Field(default=1, ge=1, le=0xFFFF, description="status bits that mean a fault")
    watchdog_mask: int = Field(
        default=2, ge=1, le=0xFFFF, description="status bits that mean: held by the command watchdog"
    )

    @model_validator(mode="after")
    def _distinct(self) -> ServoRegisters:
        holding = {"enable": self.enable, "target": self.target, "target + 1": self.target + 1,
                   "watchdog": self.watchdog}
        if self.speed is not None:
            holding["speed"] = self.speed
        if len(set(holding.values())) != len(holding):
            raise ValueError(f"enable, target (two registers), watchdog and speed must not overlap, got {holding}")
        if self.status in (self.actual, self.actual + 1):
            raise ValueError(f"status {self.status} overlaps actual (input registers {self.actual}, {self.actual + 1})")
        if self.fault_mask & self.watchdog_mask:
            raise ValueError(f"fault_mask {self.fault_mask} and watchdog_mask {self.watchdog_mask} share a bit")
        return self


class ServoSection(_Section):
    """The four EndoWrist disc servos (discs a4..a7 = roll, pitch, blade 1, blade 2), see robots/README.md."""

    units: tuple[int, int, int, int] = Field(default=(1, 2, 3, 4), description="Modbus unit id per disc")
    port: int = Field(default=502, ge=1, le=65535, description="Modbus TCP port when --servo HOST has none")
    baudrate: int = Field(default=115200, gt=0, description="Modbus RTU serial speed [bit/s]")
    timeout_s: Real = Field(default=0.2, gt=0.0, le=5.0)
    counts_per_rad: Real = Field(gt=0.0, description="encoder counts per disc radian")
    zero_counts: tuple[int, int, int, int] = Field(default=(0, 0, 0, 0), description="counts at disc angle 0")
    disc_limit_rad: Real = Field(gt=0.0, le=3.2, description="disc travel +- [rad]")
    max_speed_rad_s: Real = Field(gt=0.0, le=100.0, description="disc speed limit [rad/s]")
    grip_jaw_rad: Real = Field(ge=-0.7, le=1.4, description="jaw angle held while suturing [rad]")
    watchdog_s: Real = Field(
        default=0.1,
        ge=0.0,
        le=65.535,
        description="drive command watchdog [s], whole ms: no target within it, the drive holds; 0 = off",
    )
    registers: ServoRegisters = ServoRegisters()

    @model_validator(mode="after")
    def _distinct_units(self) -> ServoSection:
        if len(set(self.units)) != 4:
            raise ValueError(f"units: the four discs need four distinct unit ids, got {list(self.units)}")
        if abs(self.watchdog_s * 1e3 - round(self.watchdog_s * 1e3)) > 1e-6:
            raise ValueError(f"watchdog_s: {self.watchdog_s:g} s is not a whole number of ms (the drive register)")
        return self


class CouplingSection(_Section):
    """EndoWrist joint-to-disc coupling a = M q, q = (roll, pitch, yaw, jaw), a = (a4, a5, a6, a7)."""

    joint_to_disc: list[list[Real]] = Field(description="4x4, rows a4..a7, columns roll, pitch, yaw, jaw")
    disc_to_joint: list[list[Real]] | None = Field(default=None, description="4x4 inverse, checked if given")
    inverse_tolerance: Real = Field(default=2e-3, gt=0.0, le=0.1, description="max |D M - I| entry")

    @model_validator(mode="after")
    def _check_matrices(self) -> CouplingSection:
        M = self._square("joint_to_disc", self.joint_to_disc)
        if abs(np.linalg.det(M)) < 1e-9:
            raise ValueError("joint_to_disc: matrix is singular")
        if self.disc_to_joint is not None:
            D = self._square("disc_to_joint", self.disc_to_joint)
            err = float(np.abs(D @ M - np.eye(4)).max())
            if err > self.inverse_tolerance:
                raise ValueError(
                    f"disc_to_joint: not the inverse of joint_to_disc (largest |D M - I| entry {err:.3g} > "
                    f"inverse_tolerance {self.inverse_tolerance:g})"
                )
        return self

    @staticmethod
    def _square(name: str, rows: list[list[float]]) -> np.ndarray:
        if len(rows) != 4 or any(len(r) != 4 for r in rows):
            raise ValueError(f"{name}: must be 4 rows of 4 numbers")
        return np.array(rows, dtype=float)


Joint6 = tuple[Real, Real, Real, Real, Real, Real]


class ArmResponse(_Section):
    """How each TM joint follows the controller's interpolated command (`suture emulate --arm servo`)."""

    bandwidth_hz: Real = Field(default=10.0, gt=0.0, le=100.0, description="position-loop natural frequency [Hz]")
    damping_ratio: Real = Field(default=1.0, gt=0.0, le=5.0, description="position-loop damping ratio [-]")
    accel_limit_rad_s2: Joint6 = Field(
        default=(15.7, 15.7, 15.7, 19.6, 19.6, 19.6), description="joint acceleration limits J1..J6 [rad/s^2]"
    )
    stop_decel_rad_s2: Joint6 = Field(
        default=(10.5, 10.5, 10.5, 13.1, 13.1, 13.1),
        description="controller's stop deceleration J1..J6 [rad/s^2] (stop, data timeout, queue run dry)",
    )

    @model_validator(mode="after")
    def _stop_within_reach(self) -> ArmResponse:
        for j, (a, d) in enumerate(zip(self.accel_limit_rad_s2, self.stop_decel_rad_s2)):
            if not 0.0 < d <= a:
                raise ValueError(f"joint {j + 1}: stop_decel_rad_s2 {d:g} must be > 0 and <= accel_limit_rad_s2 {a:g}")
        return self


class DiscResponse(_Section):
    """How each disc drive follows its target (`suture emulate --arm servo`)."""

    bandwidth_hz: Real = Field(default=20.0, gt=0.0, le=200.0, description="position-loop natural frequency [Hz]")
    damping_ratio: Real = Field(default=1.0, gt=0.0, le=5.0, description="position-loop damping ratio [-]")
    accel_limit_rad_s2: Real = Field(default=100.0, gt=0.0, le=1e4, description="disc acceleration limit [rad/s^2]")


class ResponseSection(_Section):
    """Joint and disc dynamics of the real hardware, as the emulator models them; see robots/README.md."""

    cycle_s: Real = Field(default=0.001, gt=0.0, le=0.01, description="control cycle [s]; commands act one cycle late")
    arm: ArmResponse = ArmResponse()
    discs: DiscResponse = DiscResponse()

    @model_validator(mode="after")
    def _discrete_loops_stable(self) -> ResponseSection:
        for name, f in (("arm", self.arm.bandwidth_hz), ("discs", self.discs.bandwidth_hz)):
            if 2.0 * np.pi * f * self.cycle_s > 0.5:
                raise ValueError(f"{name}.bandwidth_hz {f:g} is too high for cycle_s {self.cycle_s:g} "
                                 f"(2 pi f cycle_s must be <= 0.5)")
        return self


class RobotConfig(_Section):
    """Validated robot YAML."""

    name: str
    urdf: str
    tool: ToolSection = ToolSection()
    tm: TmSection = TmSection()
    servo: ServoSection | None = None
    coupling: CouplingSection | None = None
    response: ResponseSection = ResponseSection()
    calibrated_utc: str | None = Field(default=None, description="when `suture calibrate` last wrote this file (UTC)")


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits ordered q1..q8: position [rad], speed [rad/s], effort [N m]."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class Robot:
    """A loaded robot: its config, the patched URDF text and the Pinocchio model built from it."""

    config: RobotConfig
    yaml_path: Path
    urdf_text: str
    model: Any  # pinocchio.Model
    limits: JointLimits
    frame_ids: dict[str, int]
    adapter_length_m: float
    shaft_length_m: float

    @property
    def name(self) -> str:
        return self.config.name


def _set_origin_xyz(root: ET.Element, joint: str, xyz: tuple[float, float, float]) -> None:
    node = root.find(f"./joint[@name='{joint}']/origin")
    if node is None:
        raise TaskError(f"URDF: fixed joint '{joint}' with an <origin> is required")
    node.set("xyz", " ".join(repr(float(v)) for v in xyz))


def render_urdf(urdf_path: Path, tool: ToolSection) -> str:
    """URDF text with the robot YAML's calibration overrides applied (adapter length, jaw tip)."""
    try:
        root = ET.fromstring(urdf_path.read_text(encoding="utf-8"))
    except (OSError, ET.ParseError) as exc:
        raise TaskError(f"{urdf_path}: cannot read URDF ({exc})") from None
    if tool.adapter_length_m is not None:
        _set_origin_xyz(root, "adapter_joint", (0.0, 0.0, tool.adapter_length_m))
    if tool.jaw_tip_offset_m is not None:
        _set_origin_xyz(root, "jaw_tip_joint", tool.jaw_tip_offset_m)
    return ET.tostring(root, encoding="unicode")


def load_robot_config(path: Path) -> RobotConfig:
    """Read and validate a robot YAML."""
    data = load_mapping(path, "robot")
    try:
        return RobotConfig.model_validate(data)
    except ValidationError as exc:
        raise TaskError(f"{path}: {format_validation_error(exc)}") from None


def _limits(model: Any) -> JointLimits:
    return JointLimits(
        lower=np.array(model.lowerPositionLimit, dtype=float),
        upper=np.array(model.upperPositionLimit, dtype=float),
        velocity=np.array(model.velocityLimit, dtype=float),
        effort=np.array(model.effortLimit, dtype=float),
    )


def _check_structure(model: Any, path: Path) -> dict[str, int]:
    names = tuple(model.names[1:])
    if names != JOINT_NAMES or model.nq != 8:
        raise TaskError(f"{path}: URDF joints must be {', '.join(JOINT_NAMES)}; found {', '.join(names)}")
    ids = {}
    for frame in FRAME_NAMES:
        if not model.existFrame(frame):
            raise TaskError(f"{path}: URDF has no frame '{frame}'")
        ids[frame] = model.getFrameId(frame)
    return ids


@functools.lru_cache(maxsize=8)
def _load_cached(path: Path, mtime_ns: int) -> Robot:
    import pinocchio as pin

    config = load_robot_config(path)
    urdf_path = (path.parent / config.urdf).resolve()
    text = render_urdf(urdf_path, config.tool)
    try:
        model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError, OSError) as exc:  # what Pinocchio's URDF parser raises
        raise TaskError(f"{urdf_path}: Pinocchio cannot build the model ({exc})") from None
    frame_ids = _check_structure(model, urdf_path)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    p = {f: data.oMf[i].translation.copy() for f, i in frame_ids.items()}
    return Robot(
        config=config,
        yaml_path=path,
        urdf_text=text,
        model=model,
        limits=_limits(model),
        frame_ids=frame_ids,
        adapter_length_m=float(np.linalg.norm(p["instrument_base"] - p["flange"])),
        shaft_length_m=float(np.linalg.norm(p["shaft_end"] - p["instrument_base"])),
    )


def load_robot(ref: str, relative_to: Path | None = None) -> Robot:
    """Load a robot by bundled name or YAML path (cached while the file is unchanged)."""
    path = resolve_robot_file(ref, relative_to).resolve()
    return _load_cached(path, path.stat().st_mtime_ns)
