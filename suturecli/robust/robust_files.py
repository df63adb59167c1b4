"""robust.csv (a row per trial) and summary.json (success interval, error quantiles, sensitivities)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from ..spec.uncertainty import drawn_keys
from .stats import quantiles, sensitivity, wilson_interval
from .trials import RobustResult, Trial

ERRORS = ("tip_error_max_m", "rcm_error_max_m", "entry_error_m", "exit_error_m", "bite_depth_m",
          "needle_force_max_n", "tissue_swept_area_m2")
SENSITIVITY_OF = ("tip_error_max_m", "rcm_error_max_m")  # what the Spearman sensitivities are against
# The exact value of each drawn quantity (0 for the others): an error grows with the size of a deviation in
# either direction, so the sensitivities rank |drawn - exact| (a signed offset would correlate ~0, eq. R6).
EXACT = {"mass_scale": 1.0, "needle_radius_scale": 1.0}


def csv_columns() -> list[str]:
    """robust.csv's header (no timing: the file is the same bytes for the same seed)."""
    return ["trial", "seed", *drawn_keys(), *ERRORS, "success", "category"]


def _value(trial: Trial, key: str) -> float:
    v = (trial.summary or {}).get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else float("nan")


def error_columns(result: RobustResult) -> dict[str, np.ndarray]:
    """Each error over the trials (NaN where a trial has none: infeasible, or a plan-only figure)."""
    return {key: np.array([_value(t, key) for t in result.trials]) for key in ERRORS}


def write_robust_csv(path: Path, result: RobustResult) -> None:
    """A row per trial, in trial order; floats as repr (round-trip), a missing error as an empty cell."""
    with path.open("w", encoding="utf-8", newline="") as fh:
        out = csv.writer(fh, lineterminator="\n")
        out.writerow(csv_columns())
        for t in result.trials:
            errors = ["" if np.isnan(v := _value(t, k)) else repr(v) for k in ERRORS]
            out.writerow([t.trial, t.seed, *(repr(t.truth[k]) for k in drawn_keys()), *errors, int(t.success),
                          t.category])


def robust_summary(result: RobustResult) -> dict[str, Any]:
    """summary.json's content; timing keys (`wall_s`, `trial_s_mean`) are the only ones that vary between runs."""
    trials = result.trials
    n, ok = len(trials), sum(t.success for t in trials)
    low, high = wilson_interval(ok, n)
    errors = error_columns(result)
    drawn = {k: np.abs(np.array([t.truth[k] for t in trials]) - EXACT.get(k, 0.0)) for k in drawn_keys()}
    categories: dict[str, int] = {}
    for t in trials:
        if not t.success:
            categories[t.category] = categories.get(t.category, 0) + 1
    task = result.loaded.task
    return {
        "task": result.loaded.name,
        "command": "robust",
        "trial_command": result.options.command,
        "seed": result.options.seed,
        "trials": n,
        "successes": ok,
        "failures": n - ok,
        "failure_categories": dict(sorted(categories.items())),
        "success_probability": ok / n,
        "success_ci95": [low, high],
        "min_success": task.acceptance.min_success,
        "ok": low >= task.acceptance.min_success,
        "limits": {"accept_tip_error_m": task.run.limits.accept_tip_error_m,
                   "accept_rcm_error_m": task.run.limits.accept_rcm_error_m},
        "uncertainty": result.uncertainty.model_dump(),
        "quantiles": {key: quantiles(v) for key, v in errors.items()},
        "sensitivity_of": "Spearman rho of |drawn value - exact value| with each error",
        "sensitivity": sensitivity(drawn, {key: errors[key] for key in SENSITIVITY_OF}),
        "wall_s": result.wall_s,
        "trial_s_mean": float(np.mean([t.wall_s for t in trials])),
    }
