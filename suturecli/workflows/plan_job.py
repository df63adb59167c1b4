"""Plan a task file into its folder: plan.csv, summary.json (acceptance against the task's limits), figures,
view.html."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .output_folder import output_dir


def plan_limits(loaded: Any) -> dict[str, float]:
    """Acceptance limits of a plan, from the task's `acceptance` section."""
    a = loaded.task.acceptance
    return {
        "tip_error_m": a.tip_error_m,
        "rcm_error_m": a.rcm_error_m,
        "entry_exit_error_m": a.entry_exit_error_m,
        "bite_depth_error_m": a.bite_depth_error_m,
        "starts_outside_body": True,
        "ends_outside_body": True,
    }


def plan_summary(plan: Any, kin: Any) -> Any:
    """A plan's summary.json (metrics, acceptance against the task's limits, `ok`) and its evaluation.

    Returns the `evaluate.Evaluation` with its summary replaced by the full one; `suture plan` exits 0
    exactly when `summary["ok"]`.
    """
    from ..analysis.evaluation import check_acceptance, evaluate_motion
    from ..planning.collision import clearance_summary

    evaluation = evaluate_motion(plan, kin, plan.t, plan.q, plan.tip_d)
    limits = plan_limits(plan.loaded)
    failures = check_acceptance(evaluation.summary, limits)
    summary = {
        "task": plan.loaded.name,
        "command": "plan",
        **evaluation.summary,
        **clearance_summary(plan.clearance, plan.t),
        "ok": not failures,
        "failures": failures,
        "limits": limits,
        "pipeline_time_s": plan.pipeline_time_s,
        "waypoints": plan.waypoint_count,
    }
    return evaluation._replace(summary=summary)


def execute_plan(task_path: Path, out: Path | None = None, figures: bool = True,
                 check_remedies: bool = True) -> dict[str, Any]:
    """Plan a task file and write plan.csv, summary.json, the figures and view.html; returns the summary.

    Raises TaskError for a malformed task (nothing is written) and InfeasibleError for one that cannot be
    planned (after writing summary.json with `ok: false` and infeasible.png into the folder), its remedy
    checked by re-planning (planning.remedies; `check_remedies` False: an unchecked remedy is dropped).
    """
    from ..errors import InfeasibleError
    from ..planning.remedies import plan_checked
    from ..spec.task_file import load_task
    from .provenance import loaded_robot, provenance_fields, utc_now

    started = utc_now()
    loaded = load_task(task_path)
    try:
        plan = plan_checked(loaded, search=check_remedies)
    except InfeasibleError as exc:
        from ..reports.infeasible import write_infeasible

        write_infeasible(output_dir(out, loaded.name, "plan"), loaded, exc, "plan", figures,
                         extra=provenance_fields(task_path, loaded_robot(loaded), started))
        raise
    folder = output_dir(out, loaded.name, "plan")
    summary = _write_plan_files(plan, folder, figures, provenance_fields(task_path, plan.robot, started))
    if figures:  # view.html beside the figures (the 3-D replay, `suture view`), once the traces are let go
        from ..replay.view import write_view

        write_view(folder, plan=plan)
    summary["out_dir"] = str(folder)
    return summary


def _write_plan_files(plan: Any, folder: Path, figures: bool, provenance: dict[str, Any]) -> dict[str, Any]:
    """plan.csv, summary.json and (figures) the PNGs of a plan; returns the summary.

    The traces of the motion live only in here (the figure child forks with them): view.html reads plan.csv
    back into the memory they held.
    """
    from ..errors import OutputError
    from ..files.writers import plan_csv_header, write_csv, write_summary
    from ..model.kinematics import Kinematics
    from ..planning.segment import phase_names

    summary, trace, tip_err, in_body = plan_summary(plan, Kinematics(plan.robot))
    trace = trace.shaft()  # what plan.csv and the figures show: the wrist and jaw frames are let go
    summary.update(provenance)
    drawing = None
    if figures:  # drawn alongside the files (figure_pool: a second process where it pays)
        from ..figures.plan_figures import plan_figure_jobs
        from ..figures.pool import start_figures

        drawing = start_figures(plan_figure_jobs(plan, trace, tip_err, in_body, folder))
    try:
        write_csv(folder / "plan.csv", plan_csv_header(), [plan.t, plan.q, trace.tip, tip_err, trace.rcm_error,
                                                           in_body], [phase_names(plan.phase)])
        write_summary(folder / "summary.json", summary)
    except OutputError:  # a full disk: stop at the first file that failed, keep the ones written
        if drawing is not None:
            drawing.abandon()
        raise
    if drawing is not None:
        drawing.finish()
    return summary
