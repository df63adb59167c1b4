"""The `sweep` section of a task file: which geometry and plant values `suture batch` varies, and how.

Only pydantic and the shared number types are imported here, because `suturecli.spec.task` imports this
module and every command loads tasks. The expansion itself lives in `suturecli.batch.sweep`.

Example (grid: every combination; 3 x 2 = 6 variants)::

    sweep:
      mode: grid
      parameters:
        trocar_dx_m: [-0.01, 0.0, 0.01]
        needle_radius_m: {min: 0.011, max: 0.0135, num: 2}

Example (seeded random: 20 draws, each value uniform in its range or picked from its list)::

    sweep:
      mode: random
      samples: 20
      seed: 7
      parameters:
        tissue_tilt_x_deg: {min: -20, max: 20}
        stitch_rotation_deg: [0, 45, 90]
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator, model_validator

from .limit_ranges import sweep_axis_problem
from .validation import Real

MAX_VARIANTS = 10_000


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SweepRange(_Section):
    """A closed interval: `num` evenly spaced values in grid mode, uniform draws in random mode."""

    min: Real
    max: Real
    num: int | None = Field(default=None, ge=2, le=MAX_VARIANTS, description="grid points (grid mode)")

    @model_validator(mode="after")
    def _ordered(self) -> SweepRange:
        if self.max < self.min:
            raise ValueError(f"max {self.max:g} is below min {self.min:g}")
        return self


def _axis_kind(value: Any) -> str | None:
    # Pick the branch from the YAML shape, so an error names one problem instead of both union branches.
    if isinstance(value, list):
        return "values"
    if isinstance(value, (dict, SweepRange)):
        return "range"
    return None


Axis = Annotated[
    Annotated[list[Real], Tag("values")] | Annotated[SweepRange, Tag("range")],
    Discriminator(_axis_kind, custom_error_type="sweep_axis",
                  custom_error_message="expected a list of values or a range {min, max, num}"),
]


class SweepParameters(_Section):
    """The values a sweep may vary (SI units; offsets add to the task's value, the rest replace it).

    Applied in this order: tissue tilt (about base x, then base y, through the tissue point), stitch
    rotation (about the tissue normal through the centroid of the stitch midpoints), stitch shift (base x/y
    offset projected onto the tissue plane), trocar offset (base frame), needle radius, plant values.
    """

    tissue_tilt_x_deg: Axis | None = None
    tissue_tilt_y_deg: Axis | None = None
    stitch_rotation_deg: Axis | None = None
    stitch_dx_m: Axis | None = None
    stitch_dy_m: Axis | None = None
    trocar_dx_m: Axis | None = None
    trocar_dy_m: Axis | None = None
    trocar_dz_m: Axis | None = None
    needle_radius_m: Axis | None = None
    plant_mass_scale: Axis | None = None
    plant_joint_damping: Axis | None = None
    plant_friction_nm: Axis | None = None
    plant_sensor_noise: Axis | None = None
    plant_payload_kg: Axis | None = None

    @field_validator("*")
    @classmethod
    def _plausible(cls, axis: Any, info: Any) -> Any:
        # The same ranges as the limit keys (spec/limit_ranges.py): needle_radius_m [6, 8, 10] is millimetres.
        problem = sweep_axis_problem(info.field_name, axis) if axis is not None else None
        if problem is not None:
            raise ValueError(problem)
        return axis


class Sweep(_Section):
    """Expand one task into variants for `suture batch` (the other commands run the base task)."""

    mode: Literal["grid", "random"] = "grid"
    samples: int | None = Field(default=None, ge=1, le=MAX_VARIANTS, description="draws (random mode)")
    seed: int = Field(default=0, ge=0, description="random-mode seed; same seed, same variants")
    parameters: SweepParameters

    @model_validator(mode="after")
    def _consistent(self) -> Sweep:
        axes = self.axes()
        if not axes:
            raise ValueError("parameters: give at least one parameter to vary")
        for name, axis in axes.items():
            if isinstance(axis, list) and not axis:
                raise ValueError(f"parameters.{name}: empty list of values")
        if self.mode == "random":
            if self.samples is None:
                raise ValueError("samples: required in random mode")
            return self
        if self.samples is not None:
            raise ValueError("samples: only for random mode (a grid runs every combination)")
        count = 1
        for name, axis in axes.items():
            if isinstance(axis, SweepRange) and axis.num is None:
                raise ValueError(f"parameters.{name}: a grid range needs num (how many values)")
            count *= axis.num if isinstance(axis, SweepRange) else len(axis)  # type: ignore[operator]
        if count > MAX_VARIANTS:
            raise ValueError(f"parameters: the grid has {count} variants, more than {MAX_VARIANTS}")
        return self

    def axes(self) -> dict[str, list[float] | SweepRange]:
        """The parameters that are set, in the documented application order."""
        return {
            name: getattr(self.parameters, name)
            for name in SweepParameters.model_fields
            if getattr(self.parameters, name) is not None
        }
