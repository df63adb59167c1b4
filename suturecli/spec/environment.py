"""The task's `environment` section: the table, the patient and the obstacles the arm must stay clear of.

Shapes are in the robot's base frame [m]. Every link stays `clearance_m` away from each of them and out of
itself; the instrument may enter the patient only through the trocar (the body rule, docs/method.md "3. The
surgical sequence and the body wall"), so it is checked against the table and the obstacles only.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .validation import Real, Vec3

PATIENT_MARGIN_M = 0.03  # the default patient box: the body cylinder and this much around it


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class BoxShape(_Section):
    """An axis-aligned box."""

    center_m: Vec3 = Field(description="centre in the robot base frame [m]")
    size_m: Vec3 = Field(description="edge lengths along x, y, z [m]")

    @model_validator(mode="after")
    def _positive(self) -> BoxShape:
        if min(self.size_m) <= 0.0:
            raise ValueError(f"size_m: every edge must be > 0, got {list(self.size_m)}")
        return self


class CylinderShape(_Section):
    """A cylinder about `axis` through `center_m`."""

    center_m: Vec3 = Field(description="centre in the robot base frame [m]")
    axis: Vec3 = Field(default=(0.0, 0.0, 1.0), description="direction of the cylinder's axis (any length)")
    radius_m: Real = Field(gt=0.0, le=5.0, description="radius [m]")
    length_m: Real = Field(gt=0.0, le=10.0, description="length along the axis [m]")

    @model_validator(mode="after")
    def _axis(self) -> CylinderShape:
        if sum(a * a for a in self.axis) < 1e-18:
            raise ValueError("axis: must be a non-zero vector")
        return self


class Patient(_Section):
    box: BoxShape = Field(description="the patient's outline (the body is inside it)")


class Obstacle(_Section):
    """One obstacle: a box or a cylinder (a light, a monitor arm, a second instrument ...)."""

    name: str | None = Field(default=None, pattern=r"^[A-Za-z0-9][A-Za-z0-9 ._-]{0,63}$",
                             description="named in messages (default: obstacle N)")
    box: BoxShape | None = None
    cylinder: CylinderShape | None = None

    @model_validator(mode="after")
    def _one_shape(self) -> Obstacle:
        if (self.box is None) == (self.cylinder is None):
            raise ValueError("give exactly one shape: box: {center_m, size_m} or "
                             "cylinder: {center_m, axis, radius_m, length_m}")
        return self


class Environment(_Section):
    """What is around the robot: checked against every link of every motion (plan, approach, ports, sim)."""

    table_z_m: Real = Field(default=0.0, ge=-3.0, le=3.0,
                            description="height of the table top [m]: nothing but the robot's base below it")
    patient: Patient | None = Field(default=None, description="default: a box around the body cylinder "
                                    f"(body.radius_m + {PATIENT_MARGIN_M:g} m) from the table to the wall")
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=100)
    instrument_enters_patient: bool = Field(
        default=True, description="the instrument enters the patient through the trocar (the body rule); false: it "
                                  "keeps out of the patient by clearance_m too (what an air run plans)")
    clearance_m: Real = Field(default=0.02, ge=0.0, le=0.5,
                              description="every link at least this far from the table, the patient and the "
                                          "obstacles [m]")


def obstacle_name(obstacle: Obstacle, index: int) -> str:
    """How messages name an obstacle: its `name`, or `obstacle N` (1-based)."""
    return obstacle.name or f"obstacle {index + 1}"
