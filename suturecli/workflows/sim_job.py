"""Simulate a task file into its folder: the plan under robot dynamics, sim.csv, summary.json, figures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .output_folder import output_dir


def sim_limits(loaded: Any) -> dict[str, float]:
    """Acceptance limits of a simulated run, from the task's `sim.acceptance` section."""
    a = loaded.task.sim.acceptance
    return {"tip_error_m": a.tip_error_m, "rcm_error_m": a.rcm_error_m, "starts_outside_body": True,
            "ends_outside_body": True}


def _option_named(problem: str, given: dict[str, str]) -> str:
    """The problem with each `sim.` / `sim.plant.` key that came from a CLI option replaced by the option."""
    for key, flag in given.items():
        problem = problem.replace(f"sim.plant.{key}", flag).replace(f"sim.{key}", flag)
    return problem


def _snapshot_time(plan: Any) -> float:
    """When the needle tip is deepest in the tissue (the moment the snapshot shows)."""
    from ..planning.planner import surface_height

    return float(plan.t[int(surface_height(plan.loaded, plan.tip_d).argmin())])


def execute_sim(task_path: Path, out: Path | None = None, **overrides: Any) -> dict[str, Any]:
    """Simulate a task file; writes sim.csv, summary.json, the figures and view.html; returns the summary (with `ok`).

    overrides: any `sim` setting (control, rate_hz, kp, kd, observer_rad_s, lead_in_s, settle_s) or `sim.plant`
    setting (mass_scale, joint_damping, sensor_noise, seed, payload_kg, friction_nm, start_offset_rad,
    needle_radius_scale); None
    keeps the task's value. Also gui (bool), figures (bool, default True), progress (callable(k, n)),
    option_names ({setting: CLI option}: errors in an overridden value name its option).
    Raises TaskError (bad input, nothing written), InfeasibleError (the plan cannot be made: summary.json
    with `ok: false` and infeasible.png written) or DivergenceError (sim.csv and summary.json hold the run
    up to the divergence; the exception's `summary` attribute is the summary).
    """
    from ..errors import DivergenceError, InfeasibleError, TaskError
    from ..planning.remedies import plan_checked
    from ..sim.config import apply_overrides, resolve_settings
    from ..spec.task_file import load_task
    from .provenance import loaded_robot, provenance_fields, utc_now

    task_path, out = Path(task_path), (Path(out) if out is not None else None)
    gui = bool(overrides.pop("gui", False))
    figures = bool(overrides.pop("figures", True))
    progress = overrides.pop("progress", None)
    check_remedies = bool(overrides.pop("check_remedies", True))
    names = overrides.pop("option_names", None) or {}
    given = {k: v for k, v in names.items() if overrides.get(k) is not None}
    started = utc_now()
    loaded = apply_overrides(load_task(task_path), overrides, given)
    try:
        plan = plan_checked(loaded, search=check_remedies)
    except InfeasibleError as exc:
        from ..reports.infeasible import write_infeasible

        write_infeasible(output_dir(out, loaded.name, "sim"), loaded, exc, "sim", figures,
                         extra=provenance_fields(task_path, loaded_robot(loaded), started))
        raise
    try:
        settings = resolve_settings(loaded, plan, gui)
    except TaskError as exc:  # the loop checks name the task key; a value from the command line names its option
        raise TaskError(problems=[_option_named(p, given) for p in exc.problems]) from None
    folder = output_dir(out, loaded.name, "sim")
    summary, gui, diverged = _simulate_into(folder, plan, settings, progress, figures,
                                            provenance_fields(task_path, plan.robot, started))
    if figures:  # view.html beside the figures (the 3-D replay, `suture view`), once the run's log is let go
        from ..replay.view import write_view

        write_view(folder, plan=plan)
    summary["out_dir"] = str(folder)
    summary["gui_shown"] = gui
    if diverged:
        exc = DivergenceError(f"{diverged}; {folder / 'sim.csv'} keeps the run up to then")
        exc.summary = summary  # type: ignore[attr-defined]
        raise exc
    return summary


def _simulate_into(folder: Path, plan: Any, settings: Any, progress: Any, figures: bool,
                   provenance: dict[str, Any]) -> tuple[dict[str, Any], bool, str | None]:
    """Run the simulation and write sim.csv, summary.json and (figures) the PNGs; (summary, GUI shown, why the
    run diverged or None).

    The run's log and traces live only in here: view.html reads sim.csv back into the memory they held.
    """
    from ..errors import OutputError
    from ..files.writers import json_ready, write_csv, write_summary
    from ..sim.results import evaluate_sim, sim_csv_columns, sim_csv_header
    from ..sim.runner import run_sim

    snapshot_s = _snapshot_time(plan) if figures else None
    result = run_sim(plan, settings, progress, snapshot_time_s=snapshot_s)
    limits = sim_limits(plan.loaded)
    ev = evaluate_sim(plan, settings, result, limits)
    ev.summary["limits"] = limits
    summary = json_ready({**ev.summary, **provenance}, null_non_finite=True)  # a diverged run's NaN figures as null
    drawing = None
    if figures:  # drawn alongside the files (figure_pool: a second process where it pays)
        from ..figures.pool import start_figures
        from ..figures.sim_figures import sim_figure_jobs

        drawing = start_figures(sim_figure_jobs(result, ev, limits, plan, folder, snapshot_s))
    try:
        write_csv(folder / "sim.csv", sim_csv_header(), *sim_csv_columns(result, ev))
        write_summary(folder / "summary.json", summary)
    except OutputError:  # a full disk: stop at the first file that failed, keep the ones written
        if drawing is not None:
            drawing.abandon()
        raise
    if drawing is not None:
        drawing.finish()
    return summary, result.gui, result.diverged
