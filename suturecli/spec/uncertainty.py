"""The task's `uncertainty` section: how far the truth may differ from what the plan believes (`suture robust`).

Every key is a 1-sigma (or a bound) in the unit its name ends with; 0, the default, means that part of the
set-up is known exactly. docs/method.md "Robustness" says how each drawn value enters a trial.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, field_validator

from .validation import Real

JOINTS = 8  # q1..q8
WRIST_JOINTS = (7, 8)  # the servo-driven wrist joints whose zeros `servo_zero_sigma_rad` blurs (q7 pitch, q8 yaw)


class Uncertainty(BaseModel):
    """1-sigma uncertainties of the set-up (all 0: the truth is the task as written)."""

    model_config = ConfigDict(extra="forbid")

    trocar_sigma_m: Real | list[Real] = Field(
        default=0.0, description="trocar position 1-sigma, one number or [x, y, z] in the base frame [m]")
    tip_offset_sigma_m: Real = Field(default=0.0, ge=0.0, le=0.01,
                                     description="jaw tip offset 1-sigma per axis of the jaw frame [m]")
    servo_zero_sigma_rad: Real = Field(default=0.0, ge=0.0, le=0.2,
                                       description="wrist servo zero 1-sigma (q7, q8): real = commanded + error [rad]")
    mass_scale_sigma: Real = Field(default=0.0, ge=0.0, le=0.5,
                                   description="1-sigma of the plant's mass scale about 1 (`suture robust --command sim`)")
    joint_damping_max: Real = Field(default=0.0, ge=0.0, le=100.0,
                                    description="each joint's damping drawn uniformly in [0, max] [N m s/rad]")
    needle_radius_scale_sigma: Real = Field(default=0.0, ge=0.0, le=0.2,
                                            description="1-sigma of the real needle radius / needle.radius about 1")
    sensor_noise_rad: Real = Field(default=0.0, ge=0.0, le=0.1, description="joint angle noise SD of the plant [rad]")

    @field_validator("trocar_sigma_m")
    @classmethod
    def _trocar(cls, v: float | list[float]) -> float | list[float]:
        values = v if isinstance(v, list) else [v]
        if isinstance(v, list) and len(v) != 3:
            raise ValueError(f"expected one number or [x, y, z], got {len(v)} numbers")
        for x in values:
            if not 0.0 <= x <= 0.05:
                raise ValueError(f"must be between 0 and 0.05 m, got {x:g}")
        return v

    def trocar_sigma_xyz(self) -> tuple[float, float, float]:
        """The trocar's 1-sigma per base axis [m]."""
        v = self.trocar_sigma_m
        x, y, z = v if isinstance(v, list) else (v, v, v)
        return float(x), float(y), float(z)


def drawn_keys() -> list[str]:
    """Names of the values one trial draws, in robust.csv's column order (units in the names)."""
    return (["trocar_dx_m", "trocar_dy_m", "trocar_dz_m", "tip_dx_m", "tip_dy_m", "tip_dz_m"]
            + [f"servo_zero_q{j}_rad" for j in WRIST_JOINTS]
            + ["mass_scale"] + [f"joint_damping_q{j}" for j in range(1, JOINTS + 1)]
            + ["needle_radius_scale", "sensor_noise_rad"])
