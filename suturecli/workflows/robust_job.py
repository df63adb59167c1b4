"""One `suture robust` trial on a worker: the plan made from the task as written, measured against a drawn truth.

The truth (a dict of `spec.uncertainty.drawn_keys` values) moves the trocar, the needle tip in the jaw frame and
the wrist servo zeros (docs/method.md "Robustness", eq. R1-R4); `robust-sim` also runs `suture sim`'s plant
with the drawn mass scale, damping, sensor noise and needle radius against that truth.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from ..spec.task import LoadedTask
from .robust_truth import servo_zero, true_plan

PLAN_COMMAND, SIM_COMMAND = "robust-plan", "robust-sim"  # batch job commands (batch.jobs._execute)
PLAN_REFUSED = "plan_acceptance"  # category of a trial whose plan misses the task's own `acceptance`
# The worker's plan of the last task it saw: every trial plans the same task as written.
_PLANS: dict[str, Any] = {}


def run_limits(loaded: LoadedTask) -> dict[str, float | bool]:
    """What `suture run` accepts on the real robot (workflows.run_job.run_summary, a run that completed)."""
    lim = loaded.task.run.limits
    return {"tip_error_m": lim.accept_tip_error_m, "rcm_error_m": lim.accept_rcm_error_m,
            "starts_outside_body": True, "ends_outside_body": True}


def believed_plan(task_path: Path, command: str = PLAN_COMMAND) -> tuple[Any, Any, list[str]]:
    """(plan, kinematics, the plan's own acceptance failures) of the task file as `suture plan` makes it, or for
    SIM_COMMAND as `suture sim` does (sampled at sim.rate_hz); InfeasibleError as `plan_task`."""
    from ..planning.planner import plan_task
    from ..spec.task_file import load_task
    from .plan_job import plan_summary
    from .port_job import kinematics_for

    key = command + hashlib.sha256(Path(task_path).read_bytes()).hexdigest()
    if key not in _PLANS:
        _PLANS.clear()
        loaded = load_task(task_path)
        if command == SIM_COMMAND:
            from ..sim.config import apply_overrides

            loaded = apply_overrides(loaded, {})
        kin = kinematics_for(loaded)
        try:
            plan = plan_task(loaded, kin)
        except Exception as exc:  # an infeasible task is infeasible in every trial: remember why
            _PLANS[key] = exc
            raise
        _PLANS[key] = (plan, kin, plan_summary(plan, kin).summary["failures"])
    cached = _PLANS[key]
    if isinstance(cached, Exception):
        raise cached
    return cached


def _verdict(summary: dict[str, Any], loaded: LoadedTask, refused: list[str]) -> dict[str, Any]:
    from ..analysis.evaluation import check_acceptance

    limits = run_limits(loaded)
    diverged = summary.get("diverged")
    failures = ([diverged] if diverged else []) + (check_acceptance(summary, limits) if "tip_error_max_m" in summary
                                                   else ["the run stopped before the motion began"])
    category = PLAN_REFUSED if refused else ("diverged" if diverged else ("acceptance" if failures else ""))
    summary.update({"ok": not failures and not refused, "failures": refused + failures, "limits": limits,
                    "category": category})
    return summary


def execute_robust(task_path: Path, command: str, truth: dict[str, float]) -> dict[str, Any]:
    """One trial's errors against its truth, `ok` when within `run_limits`; writes nothing."""
    from ..analysis.evaluation import evaluate_motion

    plan, kin, refused = believed_plan(task_path, command)
    truth_plan = true_plan(plan, truth)
    if command == PLAN_COMMAND:  # kinematics only: the commanded joints reach the true wrist offset by zero error
        q = plan.q + servo_zero(truth)
        summary = evaluate_motion(truth_plan, kin, plan.t, q, plan.tip_d).summary
        summary.update({"needle_force_max_n": None, "tissue_swept_area_m2": None})
    else:
        from .robust_sim import simulate_truth

        summary = simulate_truth(plan, truth_plan, kin, truth)
    summary.pop("throws", None)
    summary.pop("phase_durations_s", None)
    return _verdict(summary, truth_plan.loaded, refused)
