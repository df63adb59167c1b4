"""The task file's pydantic schema (`extra="forbid"`) and the geometry every stage reads from it.

Fixed key paths (users' scripts rely on them): `trocar`, `tissue.normal`, `needle.radius`,
`stitches[].entry/exit`, `gains.k1/k2`, `damping.sigma0/p_s`, `robot`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from .environment import PATIENT_MARGIN_M, BoxShape, Environment
from .limit_ranges import described, range_checker
from .resources import DEFAULT_ROBOT
from .sweep_model import Sweep
from .tissue_params import TissueModel
from .uncertainty import Uncertainty
from .validation import Real, Vec3


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Tissue(_Section):
    """Tissue surface: a plane through `point` (default: the first entry) with unit `normal`; below it a slab
    whose needle forces `suture sim` models (`model`)."""

    normal: Vec3 = (0.0, 0.0, 1.0)
    point: Vec3 | None = None
    model: TissueModel = Field(default_factory=TissueModel,
                               description="needle-tissue forces in `suture sim` (kind none: no forces)")


class Needle(_Section):
    """Circular needle held at the jaw tip (docs/method.md "1. The instrument and its points")."""

    radius: Real = Field(gt=0.0, le=0.1, description="needle radius [m]")
    arc_deg: Real = Field(default=180.0, gt=0.0, le=360.0, description="needle arc length [deg]")
    grasp_deg: Real = Field(default=140.0, gt=0.0, le=360.0, description="grasp angle behind the tip [deg]")
    overshoot_deg: Real = Field(default=15.0, ge=0.0, le=90.0, description="tip travel past the exit [deg]")


class Stitch(_Section):
    """One throw: the needle enters the tissue surface at `entry` and leaves it at `exit`."""

    entry: Vec3 = Field(description="entry point f on the tissue surface, robot base frame [m]")
    exit: Vec3 = Field(description="exit point g on the tissue surface, robot base frame [m]")


class Gains(_Section):
    """RCM controller gains of eq. 7 [1/s]."""

    k1: Real = Field(gt=0.0, le=1.0e4, description="gain on the tool position error [1/s]")
    k2: Real = Field(gt=0.0, le=1.0e4, description="gain on the RCM error [1/s]")


class Damping(_Section):
    """Variable damping of eq. 21-23: sigma = sigma0 (1 - p/p_s) when p < p_s."""

    sigma0: Real = Field(ge=0.0, description="damping at a singular pose (eq. 23) [m^2]")
    p_s: Real = Field(gt=0.0, description="threshold on p = |det J| below which damping acts (eq. 22)")


class Motion(_Section):
    waypoints: int = Field(default=400, ge=10, le=100_000, description="s of eq. 29, per throw")
    stitch_duration_s: Real = Field(default=6.0, gt=0.0, le=600.0, description="time of one throw [s]")
    transfer_duration_s: Real = Field(default=4.0, gt=0.0, le=600.0,
                                      description="time of a transfer between throws, and of the back-out [s]")
    transfer_waypoints: int = Field(default=200, ge=10, le=100_000, description="waypoints per transfer")
    rate_hz: Real = Field(default=1000.0, ge=10.0, le=20_000.0, description="control rate of the trajectory [Hz]")
    clearance_m: Real = Field(default=0.015, ge=0.0, le=0.2, description="lift above the tissue between throws [m]")


class Compensation(_Section):
    """Tip compensation of eq. 37-38."""

    tol_m: Real = Field(default=1e-8, gt=0.0, le=1e-3, description="stop when |e_k| < tol [m]")
    max_iterations: int = Field(default=20, ge=1, le=200, description="iterations of eq. 38 before giving up")


class Acceptance(_Section):
    """Limits a plan must meet for exit 0 (docs/method.md "5. Metrics")."""

    tip_error_m: Real = Field(default=1e-6, gt=0.0,
        description=described("acceptance.tip_error_m", "largest needle-tip error of the plan [m]"))
    rcm_error_m: Real = Field(default=1e-6, gt=0.0,
        description=described("acceptance.rcm_error_m", "largest RCM error with the instrument in the body [m]"))
    entry_exit_error_m: Real = Field(default=1e-5, gt=0.0,
        description=described("acceptance.entry_exit_error_m", "tip crossing the surface off f or g [m]"))
    bite_depth_error_m: Real = Field(default=2e-5, gt=0.0,
        description=described("acceptance.bite_depth_error_m", "deepest tip point off d = r - h [m]"))
    min_insertion_m: Real = Field(default=0.03, ge=0.0,
        description=described("acceptance.min_insertion_m", "wrist-pitch axis past the trocar [m]"))
    min_chord_m: Real = Field(default=0.002, ge=0.0, le=0.1,
                              description=described("acceptance.min_chord_m",
                                                    "shortest throw: |entry - exit| below this is refused [m]"))

    min_success: Real = Field(default=0.95, ge=0.0, le=1.0,
                              description=described("acceptance.min_success",
                                                    "`suture robust` exits 0 when the success interval's lower "
                                                    "bound is at least this"))

    _plausible = field_validator("*")(range_checker("acceptance"))


JOINT_COUNT = 8


def _per_joint(value: float | list[float], positive: bool) -> float | list[float]:
    """A scalar for every joint or one value per joint q1..q8 (sim gains and offsets)."""
    values = value if isinstance(value, list) else [value]
    if isinstance(value, list) and len(value) != JOINT_COUNT:
        raise ValueError(f"expected one number or {JOINT_COUNT} (q1..q8), got {len(value)}")
    for i, v in enumerate(values):
        if positive and not v > 0.0:
            where = f"element {i}: " if isinstance(value, list) else ""
            raise ValueError(f"{where}must be > 0 for a stable closed loop, got {v:g}")
    return value


class Plant(_Section):
    """Deliberate plant/model mismatch for `suture sim` (the controller keeps the nominal model)."""

    mass_scale: Real = Field(default=1.0, gt=0.0, le=10.0, description="simulated masses and inertias x this")
    joint_damping: Real | list[Real] = Field(
        default=0.0, description="viscous damping [N m s/rad], every joint or 8 values (q1..q8)"
    )
    sensor_noise: Real = Field(default=0.0, ge=0.0, le=0.1, description="joint angle noise SD [rad]")
    seed: int = Field(default=0, ge=0, le=2**32 - 1, description="seed of the sensor noise")
    payload_kg: Real = Field(default=0.0, ge=0.0, le=6.0, description="extra point mass at the jaw tip [kg]")
    friction_nm: Real = Field(default=0.0, ge=0.0, le=10.0, description="Coulomb friction per joint [N m]")
    start_offset_rad: Real | list[Real] = Field(
        default=0.0, description="plant start minus the plan's start [rad], scalar or 8"
    )
    needle_radius_scale: Real = Field(
        default=1.0, ge=0.5, le=2.0,
        description="real needle radius / needle.radius: the plan follows the nominal arc, the tissue feels this one",
    )

    @field_validator("start_offset_rad")
    @classmethod
    def _offset(cls, v: float | list[float]) -> float | list[float]:
        return _per_joint(v, positive=False)

    @field_validator("joint_damping")
    @classmethod
    def _damping(cls, v: float | list[float]) -> float | list[float]:
        for x in v if isinstance(v, list) else [v]:
            if not 0.0 <= x <= 100.0:
                raise ValueError(f"must be between 0 and 100 N m s/rad, got {x:g}")
        return _per_joint(v, positive=False)


class SimAcceptance(_Section):
    """Limits a simulated run must meet for exit 0 (over the motion and settle, after the lead-in)."""

    tip_error_m: Real = Field(default=5e-5, gt=0.0,
        description=described("sim.acceptance.tip_error_m", "largest simulated needle-tip error [m]"))
    rcm_error_m: Real = Field(default=5e-5, gt=0.0,
        description=described("sim.acceptance.rcm_error_m", "largest simulated RCM error in the body [m]"))

    _plausible = field_validator("*")(range_checker("sim.acceptance"))


class Sim(_Section):
    """`suture sim`: PyBullet plant, computed torque (eq. 12-18) and the outer loop (docs/method.md "4. Dynamics and control")."""

    rate_hz: Real = Field(default=1000.0, ge=100.0, le=20_000.0, description="control and physics rate [Hz]")
    control: Literal["task", "joint"] = Field(
        default="task", description="outer loop: task (online RCM controller) or joint (planned joints)")
    # Defaults: critically damped, wn = 150 rad/s on the arm (q1..q5) and wn = 200 rad/s on q6..q8, the light
    # joints that turn the instrument. The arm's stiffness Kp M is what holds the jaw when the needle's load
    # changes at once (the tip pushing out through the surface drops ~1 N within a period): at wn = 30 the
    # tip moved 1.6 mm there. Unmodelled damping (0.5 N m s/rad against 0.2 N m of wrist torque) would
    # otherwise roll and tilt the needle by ~1 mm.
    kp: Real | list[Real] = Field(default=[2.25e4] * 5 + [4.0e4] * 3,
                                  description="computed-torque Kp [1/s^2], scalar or 8")
    kd: Real | list[Real] = Field(default=[300.0] * 5 + [400.0] * 3, description="computed-torque Kd [1/s], scalar or 8")
    # Default: 1000 rad/s on the arm cancels a load step within a few periods; 500 rad/s on q6..q8 keeps the
    # sampled loop stable with 0.5 N m s/rad of unmodelled damping on every joint for mass_scale 1..5 (without
    # damping: 0.5..5). `observer.check_observer` refuses, before running, what a plant does not allow.
    observer_rad_s: Real | list[Real] = Field(
        default=[1000.0] * 5 + [500.0] * 3,
        description="bandwidth of the joint-space disturbance observer [rad/s], scalar or 8 (q1..q8); 0: off",
    )
    lead_in_s: Real = Field(default=0.5, ge=0.0, le=60.0, description="hold at the start pose before t = 0")
    settle_s: Real = Field(default=0.5, ge=0.0, le=60.0, description="hold time after the motion")
    plant: Plant = Plant()
    acceptance: SimAcceptance = SimAcceptance()

    @field_validator("kp", "kd")
    @classmethod
    def _gains(cls, v: float | list[float]) -> float | list[float]:
        return _per_joint(v, positive=True)

    @field_validator("observer_rad_s")
    @classmethod
    def _observer(cls, v: float | list[float]) -> float | list[float]:
        for x in v if isinstance(v, list) else [v]:
            if not 0.0 <= x <= 1.0e5:
                raise ValueError(f"must be between 0 and 1e5 rad/s, got {x:g}")
        return _per_joint(v, positive=False)


class RunLimits(_Section):
    """Supervisor stop limits and acceptance for `suture run`."""

    # 0.5 mm: a joint that stops following (emulator fault stick:2) is caught before the shaft is 1 mm off
    # the trocar, while a healthy run stays within microns of it.
    rcm_error_m: Real = Field(default=5e-4, gt=0.0,
        description=described("run.limits.rcm_error_m", "stop when the RCM error exceeds this [m]"))
    tip_error_m: Real = Field(default=2e-3, gt=0.0,
        description=described("run.limits.tip_error_m", "stop when the tip error exceeds this [m]"))
    tracking_error_rad: Real = Field(default=2e-3, gt=0.0,
                                     description=described("run.limits.tracking_error_rad", "stop when an arm joint is this far off the planned path [rad]"))
    feedback_age_s: Real = Field(default=0.1, gt=0.0, le=5.0,
        description=described("run.limits.feedback_age_s", "stop when feedback is older [s]"))
    accept_rcm_error_m: Real = Field(default=5e-4, gt=0.0,
        description=described("run.limits.accept_rcm_error_m", "acceptance: largest measured RCM error [m]"))
    accept_tip_error_m: Real = Field(default=5e-4, gt=0.0,
        description=described("run.limits.accept_tip_error_m", "acceptance: largest measured tip error [m]"))

    _plausible = field_validator("*")(range_checker("run.limits"))


class Body(_Section):
    """The patient's body (docs/method.md "3. The surgical sequence"): below the wall plane through the trocar,
    on the tissue's side, within `radius_m` of the trocar measured along the wall (a cylinder about the
    wall normal through the trocar)."""

    normal: Vec3 | None = Field(default=None, description="outward wall normal (default: tissue.normal)")
    radius_m: Real = Field(default=0.15, gt=0.0, le=2.0,
                           description="extent of the body around the trocar, along the wall [m]")


class Docking(_Section):
    """Dock on the port, insert along its axis, and retract the same way (docs/method.md "3. The surgical sequence")."""

    standoff_m: Real = Field(default=0.02, ge=0.0, le=0.5,
                             description="jaw tip and needle at least this far outside the wall at the dock pose [m]")
    speed_m_s: Real = Field(default=0.005, gt=0.0, le=0.25, description="insertion and retraction speed [m/s]")
    cannula_m: Real = Field(default=0.03, ge=0.0, le=0.3,
                            description="the wrist stays straight until it is this far past the trocar [m]")


class Run(_Section):
    limits: RunLimits = RunLimits()
    speed_fraction_approach: Real = Field(default=0.1, gt=0.0, le=1.0,
                                          description="speed of the PTP moves to the dock pose, fraction of the maximum")
    # 0.4 s: packets of 4 points of 25 ms let the queue fall by 0.1 s between top-ups, and 0.3 s must stay queued
    # for the stream to ride out a 0.25 s stall of the control PC (tests/hardware/test_failsafe.py).
    lookahead_s: Real = Field(default=0.4, ge=0.1, le=2.0,
                              description="most arm motion queued ahead of the measured progress [s]")
    min_points_per_packet: int = Field(default=4, ge=1, le=100,
                                       description="fewest PVT points in a streamed packet (the last may hold fewer); "
                                                   "each packet holds as many as fit run.lookahead_s")
    realtime_priority: int = Field(default=80, ge=0, le=99,
                                   description="SCHED_FIFO priority of the control loop while it drives the robot "
                                               "(0 = normal priority)")


class Task(_Section):
    """A suturing task file."""

    name: str | None = Field(default=None, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$",
                             description="names the output folder (default: the file name)")
    description: str | None = Field(default=None, description="one line shown by `suture tasks`")
    robot: str = Field(default=DEFAULT_ROBOT, description="a bundled robot name or the path of a robot YAML")
    trocar: Vec3 = Field(description="trocar (incision) point in the robot base frame [m]")
    tissue: Tissue = Tissue()
    needle: Needle
    stitches: list[Stitch] = Field(min_length=1, max_length=100, description="the throws, in order")
    gains: Gains
    damping: Damping
    motion: Motion = Motion()
    compensation: Compensation = Compensation()
    acceptance: Acceptance = Acceptance()
    body: Body = Body()
    docking: Docking = Docking()
    sim: Sim = Sim()
    run: Run = Run()
    environment: Environment = Field(default_factory=Environment,
                                     description="the table, the patient and the obstacles (collision checks)")
    uncertainty: Uncertainty = Field(default_factory=Uncertainty,
                                     description="what the truth may differ by (`suture robust`)")
    sweep: Sweep | None = Field(default=None, description="variants for `suture batch` (others ignore it)")


class LoadedTask(BaseModel):
    """A validated task with its resolved name and where it came from."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    task: Task
    name: str
    source: Path | None


def unit_normal(task: Task) -> np.ndarray:
    """The tissue normal t as a unit vector."""
    n = np.asarray(task.tissue.normal, dtype=float)
    return n / np.linalg.norm(n)


def body_normal(task: Task) -> np.ndarray:
    """The body wall's outward unit normal (body.normal, default the tissue normal)."""
    n = np.asarray(task.body.normal if task.body.normal is not None else task.tissue.normal, dtype=float)
    return n / np.linalg.norm(n)


def patient_box(task: Task) -> BoxShape:
    """The patient's box: `environment.patient.box`, or by default the axis-aligned box around the body
    cylinder (body.radius_m + PATIENT_MARGIN_M about the trocar along the wall) from the table up to the
    highest point of the wall within that radius."""
    env = task.environment
    if env.patient is not None:
        return env.patient.box
    n = body_normal(task)
    trocar = np.asarray(task.trocar, dtype=float)
    r = float(task.body.radius_m) + PATIENT_MARGIN_M
    # extent of the wall disc (radius r, normal n) along each base axis: r sqrt(1 - n_i^2)
    half = r * np.sqrt(np.clip(1.0 - n * n, 0.0, 1.0))
    top = float(trocar[2] + half[2])
    bottom = float(env.table_z_m)
    return BoxShape(center_m=(float(trocar[0]), float(trocar[1]), 0.5 * (top + bottom)),
                    size_m=(float(2.0 * half[0]), float(2.0 * half[1]), max(top - bottom, 1e-3)))


def surface_point(task: Task) -> np.ndarray:
    """A point of the tissue surface plane."""
    point = task.tissue.point if task.tissue.point is not None else task.stitches[0].entry
    return np.asarray(point, dtype=float)


def task_schema() -> dict[str, Any]:
    """JSON schema of task files (for editor completion)."""
    schema = Task.model_json_schema()
    schema["title"] = "suturecli task"
    return schema
