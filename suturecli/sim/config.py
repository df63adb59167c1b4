"""Resolve a run's settings from the task's `sim` section and the caller's overrides, and refuse
settings the discrete closed loop cannot hold before anything runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import ValidationError

from ..errors import TaskError
from ..planning.planner import Plan
from ..spec.task import LoadedTask, Sim
from ..spec.validation import location, validation_entries
from .computed_torque import check_gains, check_outer_gains, gain_vector
from .observer import check_observer
from .plant import PlantSpec
from .runner import SimSettings

SIM_KEYS = ("control", "rate_hz", "kp", "kd", "observer_rad_s", "lead_in_s", "settle_s")
PLANT_KEYS = ("mass_scale", "joint_damping", "sensor_noise", "seed", "payload_kg", "friction_nm", "start_offset_rad",
              "needle_radius_scale")
INERTIA_SAMPLES = 25  # configurations along the plan where the joint inertia is checked


def apply_overrides(loaded: LoadedTask, overrides: dict[str, Any], flags: dict[str, str] | None = None) -> LoadedTask:
    """The task with `sim` keys replaced by the overrides that are not None (validated like the file).

    The plan is sampled at the simulation rate, so motion.rate_hz follows sim.rate_hz. `flags` names the
    CLI option of each override key: a bad value is reported under its option.
    """
    unknown = sorted(set(overrides) - set(SIM_KEYS) - set(PLANT_KEYS))
    if unknown:
        raise TaskError(f"sim: unknown setting {', '.join(unknown)} (known: {', '.join(SIM_KEYS + PLANT_KEYS)})")
    task = loaded.task
    data = task.sim.model_dump()
    for key in SIM_KEYS:
        if overrides.get(key) is not None:
            data[key] = overrides[key]
    for key in PLANT_KEYS:
        if overrides.get(key) is not None:
            data["plant"][key] = overrides[key]
    try:
        sim = Sim.model_validate(data)
    except ValidationError as exc:
        raise TaskError(problems=_override_problems(exc, overrides, flags or {})) from None
    motion = task.motion.model_copy(update={"rate_hz": sim.rate_hz})
    return loaded.model_copy(update={"task": task.model_copy(update={"sim": sim, "motion": motion})})


def _override_problems(exc: ValidationError, overrides: dict[str, Any], flags: dict[str, str]) -> list[str]:
    """Each problem under the option that set the value, else under its `sim.` key."""
    out = []
    for loc, message in validation_entries(exc, Sim):
        key = next((str(x) for x in loc if str(x) in SIM_KEYS + PLANT_KEYS), None)
        if key is not None and overrides.get(key) is not None and key in flags:
            out.append(f"{flags[key]}: {message}")
        else:
            out.append(f"sim.{location(loc)}: {message}")
    return list(dict.fromkeys(out))


def plant_damping_rate(plan: Plan, joint_damping: np.ndarray, mass_scale: float) -> np.ndarray:
    """Joint damping over joint inertia [1/s] per joint, the worst over the plan: the extra Kd of eq. 18.

    Uses the largest diagonal entry of the plant's M(q)^-1 (nominal M times mass_scale) at a few
    configurations along the plan.
    """
    if not np.any(joint_damping):
        return np.zeros(8)
    import pinocchio as pin

    model = plan.robot.model
    data = model.createData()
    worst = np.zeros(8)
    for i in np.linspace(0, len(plan.q) - 1, INERTIA_SAMPLES).astype(int):
        Minv = pin.computeMinverse(model, data, plan.q[i])
        Minv = np.triu(Minv) + np.triu(Minv, 1).T  # Pinocchio fills the upper triangle only
        worst = np.maximum(worst, np.diag(Minv))
    return joint_damping * worst / mass_scale


def resolve_settings(loaded: LoadedTask, plan: Plan, gui: bool = False) -> SimSettings:
    """SimSettings of a validated task; raises TaskError for gains or a rate the loop cannot hold."""
    task = loaded.task
    sim, plant = task.sim, task.sim.plant
    kp, kd = gain_vector(sim.kp, "sim.kp"), gain_vector(sim.kd, "sim.kd")
    damping = np.broadcast_to(np.asarray(plant.joint_damping, dtype=float), (8,)).copy()
    extra = plant_damping_rate(plan, damping, plant.mass_scale)
    check_gains(kp, kd, sim.rate_hz, extra)
    observer = np.broadcast_to(np.asarray(sim.observer_rad_s, dtype=float), (8,)).copy()
    check_observer(kp, kd, observer, sim.rate_hz, plant.mass_scale, extra)
    if sim.control == "task":
        check_outer_gains(task.gains.k1, task.gains.k2, sim.rate_hz)
    offset = np.broadcast_to(np.asarray(plant.start_offset_rad, dtype=float), (8,)).copy()
    spec = PlantSpec(sim.rate_hz, plant.mass_scale, tuple(damping.tolist()), plant.friction_nm, plant.payload_kg, gui)
    return SimSettings(sim.control, sim.rate_hz, kp, kd, sim.lead_in_s, sim.settle_s, spec, plant.sensor_noise,
                       plant.seed, offset, observer, task.tissue.model, plant.needle_radius_scale)
