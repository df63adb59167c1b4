"""Expand a task with a `sweep` section into variant task mappings (grid or seeded random)."""

from __future__ import annotations

import copy
import itertools
import math
from typing import Any, NamedTuple

import numpy as np

from ..spec.sweep_model import Sweep, SweepRange
from ..spec.task import Task, surface_point, unit_normal

PLANT_KEYS = {
    "plant_mass_scale": "mass_scale",
    "plant_joint_damping": "joint_damping",
    "plant_friction_nm": "friction_nm",
    "plant_sensor_noise": "sensor_noise",
    "plant_payload_kg": "payload_kg",
}
GEOMETRY_KEYS = ("tissue_tilt_x_deg", "tissue_tilt_y_deg", "stitch_rotation_deg", "stitch_dx_m", "stitch_dy_m")


class Variant(NamedTuple):
    """One expanded task: its index in the sweep, the swept values and the task mapping to validate."""

    index: int
    values: dict[str, float]
    data: dict[str, Any]


def sweep_values(sweep: Sweep) -> list[dict[str, float]]:
    """Every variant's values: the grid's combinations (first parameter slowest) or `samples` draws.

    Random draws come from numpy's PCG64 seeded with `sweep.seed`, one parameter after another in the
    documented order, so the same section always gives the same variants.
    """
    axes = sweep.axes()
    if sweep.mode == "grid":
        grids = [_grid(axis) for axis in axes.values()]
        return [dict(zip(axes, combo)) for combo in itertools.product(*grids)]
    rng = np.random.default_rng(sweep.seed)
    out = []
    for _ in range(sweep.samples or 0):
        out.append({name: _draw(axis, rng) for name, axis in axes.items()})
    return out


def _grid(axis: list[float] | SweepRange) -> list[float]:
    if isinstance(axis, SweepRange):
        return [float(v) for v in np.linspace(axis.min, axis.max, axis.num or 2)]
    return [float(v) for v in axis]


def _draw(axis: list[float] | SweepRange, rng: np.random.Generator) -> float:
    if isinstance(axis, SweepRange):
        return float(rng.uniform(axis.min, axis.max))
    return float(axis[int(rng.integers(len(axis)))])


def _vec(v: np.ndarray) -> list[float]:
    return [float(x) for x in v]


def _move_tissue(data: dict[str, Any], task: Task, values: dict[str, float]) -> None:
    """Tilt the tissue, then rotate and shift the stitches on it (the trocar stays in the base frame)."""
    n = unit_normal(task)
    pivot = surface_point(task)
    f = np.array([s.entry for s in task.stitches], dtype=float)
    g = np.array([s.exit for s in task.stitches], dtype=float)
    import pinocchio as pin  # here: only a sweep that moves the tissue needs it in the batch client

    # R = Ry(tilt_y) Rx(tilt_x): roll about x, then pitch about y (rpy with zero yaw)
    R = pin.rpy.rpyToMatrix(math.radians(values.get("tissue_tilt_x_deg", 0.0)),
                            math.radians(values.get("tissue_tilt_y_deg", 0.0)), 0.0)
    n = R @ n
    f, g = pivot + (f - pivot) @ R.T, pivot + (g - pivot) @ R.T
    if "stitch_rotation_deg" in values:
        centre = ((f + g) / 2.0).mean(axis=0)
        Rn = pin.exp3(math.radians(values["stitch_rotation_deg"]) * n)  # about the tilted normal (Rodrigues)
        f, g = centre + (f - centre) @ Rn.T, centre + (g - centre) @ Rn.T
    shift = np.array([values.get("stitch_dx_m", 0.0), values.get("stitch_dy_m", 0.0), 0.0])
    shift -= (shift @ n) * n  # stay on the (possibly tilted) tissue plane
    f, g = f + shift, g + shift
    tissue = data.setdefault("tissue", {})
    tissue["normal"] = _vec(n)
    tissue["point"] = _vec(pivot)
    for i, stitch in enumerate(data["stitches"]):
        stitch["entry"], stitch["exit"] = _vec(f[i]), _vec(g[i])


def apply_values(data: dict[str, Any], task: Task, values: dict[str, float]) -> dict[str, Any]:
    """A copy of the task mapping `data` (validated as `task`) with the swept values applied."""
    out = copy.deepcopy(data)
    out.pop("sweep", None)
    if any(key in values for key in GEOMETRY_KEYS):
        _move_tissue(out, task, values)
    offset = np.array([values.get(f"trocar_d{axis}_m", 0.0) for axis in "xyz"])
    if offset.any():
        out["trocar"] = _vec(np.asarray(task.trocar, dtype=float) + offset)
    if "needle_radius_m" in values:
        out["needle"]["radius"] = values["needle_radius_m"]
    for key, field in PLANT_KEYS.items():
        if key in values:
            out.setdefault("sim", {}).setdefault("plant", {})[field] = values[key]
    return out


def expand_sweep(data: dict[str, Any], task: Task, sweep: Sweep) -> list[Variant]:
    """All variants of a task mapping with a sweep section (each still to be validated)."""
    return [Variant(i, values, apply_values(data, task, values)) for i, values in enumerate(sweep_values(sweep))]
