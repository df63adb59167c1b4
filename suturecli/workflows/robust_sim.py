"""`suture robust --command sim`: one trial's plan executed by `suture sim`'s plant with the drawn truth.

The plant gets the drawn mass scale, joint damping, sensor noise (seeded by the trial) and needle radius; the
controller keeps the nominal model and the believed trocar. The result is measured against the truth: the real
wrist angles are the plant's plus the servo zero errors (eq. R3), the needle tip sits at the true jaw-tip
offset (eq. R2) and the RCM error is taken at the true trocar (eq. R1).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..spec.uncertainty import JOINTS


def plant_overrides(plant: Any, truth: dict[str, float]) -> dict[str, Any]:
    """The `sim.plant` settings (`sim.config.apply_overrides` keys) of the truth on top of the task's own plant:
    masses and needle radius scaled, damping added, independent noises added in quadrature (eq. R4). The
    trial's seed drives the noise only when the truth adds some, so a zero uncertainty is the task's own sim."""
    base = np.broadcast_to(np.asarray(plant.joint_damping, dtype=float), (JOINTS,))
    drawn = np.array([truth[f"joint_damping_q{j}"] for j in range(1, JOINTS + 1)])
    noise = truth["sensor_noise_rad"]
    return {"mass_scale": plant.mass_scale * truth["mass_scale"],
            "joint_damping": [float(v) for v in base + drawn],
            "sensor_noise": float(np.hypot(plant.sensor_noise, noise)),
            "needle_radius_scale": plant.needle_radius_scale * truth["needle_radius_scale"],
            "seed": int(truth.get("seed", plant.seed)) if noise > 0.0 else plant.seed}


def simulate_truth(plan: Any, truth_plan: Any, kin: Any, truth: dict[str, float]) -> dict[str, Any]:
    """The simulated trial's summary (the `suture sim` keys) measured against the truth; `diverged` when it blew up."""
    from ..sim.config import apply_overrides, resolve_settings
    from ..sim.results import evaluate_sim
    from ..sim.runner import run_sim
    from .robust_truth import servo_zero
    from .sim_job import sim_limits

    loaded = apply_overrides(plan.loaded, plant_overrides(plan.loaded.task.sim.plant, truth))
    settings = resolve_settings(loaded, plan)
    result = run_sim(replace(plan, loaded=loaded), settings)
    real = replace(result, log=replace(result.log, q=result.log.q + servo_zero(truth)))
    summary = evaluate_sim(truth_plan, settings, real, sim_limits(plan.loaded)).summary
    keep = ("tip_error_max_m", "tip_error_rms_m", "rcm_error_max_m", "rcm_error_rms_m", "entry_error_m",
            "exit_error_m", "bite_depth_m", "bite_depth_planned_m", "needle_force_max_n", "tissue_swept_area_m2",
            "starts_outside_body", "ends_outside_body", "wrist_in_cannula_max_rad", "diverged", "completed")
    return {k: summary[k] for k in keep if k in summary}
