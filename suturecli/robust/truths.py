"""Draw one trial's truth from the task's `uncertainty` section, reproducibly from (seed, trial)."""

from __future__ import annotations

import numpy as np

from ..spec.uncertainty import JOINTS, WRIST_JOINTS, Uncertainty, drawn_keys


def trial_seed(seed: int, trial: int) -> int:
    """The trial's own 32-bit seed, derived from the run's seed and the trial number (independent streams)."""
    return int(np.random.SeedSequence([int(seed), int(trial)]).generate_state(1, dtype=np.uint32)[0])


def draw_truth(u: Uncertainty, seed: int) -> dict[str, float]:
    """The drawn values (`drawn_keys`, in that order). Every value is drawn whatever its sigma (a zero sigma
    scales it to nothing), so changing one sigma leaves every other draw of the same seed as it was."""
    rng = np.random.default_rng(seed)
    trocar = rng.standard_normal(3) * np.array(u.trocar_sigma_xyz())
    tip = rng.standard_normal(3) * u.tip_offset_sigma_m
    zero = rng.standard_normal(len(WRIST_JOINTS)) * u.servo_zero_sigma_rad
    mass = 1.0 + rng.standard_normal() * u.mass_scale_sigma
    damping = rng.uniform(0.0, 1.0, JOINTS) * u.joint_damping_max
    radius = 1.0 + rng.standard_normal() * u.needle_radius_scale_sigma
    values = [*trocar, *tip, *zero, max(mass, 0.05), *damping, float(np.clip(radius, 0.5, 2.0)), u.sensor_noise_rad]
    return dict(zip(drawn_keys(), (float(v) + 0.0 for v in values), strict=True))  # + 0.0: no -0.0 in the CSV
