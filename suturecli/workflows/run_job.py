"""Execute a task on the robot into its folder: plan, refuse or confirm, stream under the supervisor, record.

Also the recovery after a stop (`--recover`): the plan back out from the measured pose.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .output_folder import output_dir


def run_summary(plan: Any, outcome: Any, ep: Any) -> dict[str, Any]:
    """A run's summary.json: the measured motion against the plan, acceptance, and how it stopped."""
    from ..analysis.evaluation import check_acceptance, evaluate_motion
    from ..model.kinematics import Kinematics
    from ..planning.segment import RECOVER

    lim = plan.loaded.task.run.limits
    summary: dict[str, Any] = {"task": plan.loaded.name, "command": "run"}
    failures: list[str] = []
    if len(outcome.path_t) >= 2:
        metrics = evaluate_motion(plan, Kinematics(plan.robot), outcome.path_t, outcome.path_q).summary
        summary.update(metrics)
        recovering = bool(plan.phase.size) and int(plan.phase[0]) == RECOVER
        limits = {"tip_error_m": lim.accept_tip_error_m, "rcm_error_m": lim.accept_rcm_error_m,
                  "starts_outside_body": not recovering, "ends_outside_body": outcome.completed}
        failures = check_acceptance(metrics, limits)
        summary["limits"] = limits
    b = outcome.breach
    if b is not None:
        failures.append(f"stopped: {b.detail}")
    summary.update({
        "completed": outcome.completed,
        "ok": outcome.completed and not failures,
        "failures": failures,
        "stop_cause": b.cause if b else None,
        "stop_detail": b.detail if b else None,
        "stop_time_s": outcome.stop_t_s,
        "stop_plan_time_s": outcome.stop_plan_t_s,
        "stop_actions": outcome.stop_notes,
        "feedback_rate_hz": outcome.feedback_rate_hz,
        "robot": f"{ep.host}:{ep.tm_port}",
        "robot_modbus": f"{ep.host}:{ep.modbus_port}",
        "servo": ep.servo,
    })
    return summary


def recovery_from_pose(plan: Any, ep: Any) -> tuple[Any, Any] | None:
    """The recovery plan and program from the robot's measured pose, None if the instrument is already out.

    Raises HardwareError (exit 3, nothing moved) when the pose is not on the plan within 1 mm.
    """
    from ..errors import HardwareError
    from ..hardware.executor import measure_pose
    from ..hardware.program import build_program
    from ..model.kinematics import Kinematics
    from ..planning.approach import instrument_state
    from ..planning.recovery import MATCH_M, locate, recovery_plan

    kin = Kinematics(plan.robot)
    q_now = measure_pose(plan, ep)
    if not instrument_state(kin, plan.loaded, q_now).in_body:
        return None
    where = locate(plan, kin, q_now)
    if where.tip_error_m > MATCH_M or where.rcm_error_m > MATCH_M:
        raise HardwareError(
            f"manual retraction needed: the robot's pose is {where.tip_error_m * 1e3:.2f} mm (needle tip) and "
            f"{where.rcm_error_m * 1e3:.2f} mm (trocar) from the plan, more than {MATCH_M * 1e3:g} mm; nothing was moved"
        )
    rec = recovery_plan(plan, kin, q_now, where.index)
    return rec, build_program(rec)


def with_earlier_run(path: Path, recovery: dict[str, Any]) -> dict[str, Any]:
    """The earlier run's summary.json (kept as it was) with this recovery under the key `recover`."""
    import json

    try:
        earlier = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        earlier = {"task": recovery["task"], "command": "run"}
    return {**earlier, "recover": recovery}


def write_refused(folder: Path, loaded: Any, exc: Any, recover: bool) -> None:
    """summary.json and infeasible.png of a run that could not start (nothing moved; run.csv untouched).

    A refused recovery keeps the stopped run's summary and adds its own under `recover`."""
    from ..files.writers import write_summary
    from ..reports.infeasible import infeasible_summary, write_infeasible

    if not recover:
        write_infeasible(folder, loaded, exc, "run")
        return
    summary = infeasible_summary(loaded, exc, "run")
    write_summary(folder / "summary.json", with_earlier_run(folder / "summary.json", summary))


def execute_run(task_path: Path, robot: str, tm_port: int | None, modbus_port: int | None, servo: str | None,
                out: Path | None, recover: bool, confirm: Callable[[str], bool],
                say: Callable[[str], None]) -> dict[str, Any] | None:
    """Plan, connect, confirm and execute a task on the robot; writes run.csv, summary.json, the figures and view.html.

    Returns the summary (`ok` false: completed outside the acceptance limits), or None when `recover` finds
    nothing to recover; raises InfeasibleError (nothing moved), TaskError or HardwareError (a safety stop,
    after the files are written).
    """
    from ..errors import HardwareError, InfeasibleError, TaskError
    from ..files.writers import RowWriter, write_summary
    from ..hardware.executor import LOG_HEADER, Endpoints, execute
    from ..hardware.program import build_program
    from ..hardware.servo import check_servo_spec
    from ..planning.planner import plan_task
    from ..spec.task_file import load_task

    loaded = load_task(task_path)
    try:
        plan = plan_task(loaded)
        program = build_program(plan)  # TM and servo limits: refused before any connection
    except InfeasibleError as exc:
        write_refused(output_dir(out, loaded.name, "run"), loaded, exc, recover)
        raise
    tm = plan.robot.config.tm
    ep = Endpoints(robot, tm_port or tm.listen_port, modbus_port or tm.modbus_port,
                   servo or f"{robot}:{plan.robot.config.servo.port}")
    check_servo_spec(ep.servo)
    folder = output_dir(out, loaded.name, "run")
    if recover:
        recovered = recovery_from_pose(plan, ep)
        if recovered is None:
            say("the instrument is outside the body: nothing to recover")
            return None
        plan, program = recovered

    try:
        log = RowWriter(folder / "run.csv", LOG_HEADER, append=recover)
    except OSError as exc:
        raise TaskError(f"--out: cannot write {folder / 'run.csv'} ({exc.strerror})") from None
    except ValueError as exc:  # an older run.csv with other columns: start a new one beside it
        raise TaskError(f"--out: {exc}; use another --out folder") from None
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        with log:
            outcome = execute(plan, program, ep, log, confirm, recovering=recover)
    except InfeasibleError as exc:  # no safe approach to the dock pose: nothing moved
        write_refused(folder, loaded, exc, recover)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = run_summary(plan, outcome, ep)
    write_summary(folder / "summary.json", with_earlier_run(folder / "summary.json", summary) if recover else summary)
    if len(outcome.path_t) >= 2 and not recover:
        from ..figures.run_figures import run_figures

        run_figures(plan, outcome.path_t, outcome.path_q, outcome.tip_error, outcome.rcm_error, outcome.in_body,
                    folder)
        from ..replay.view import write_view

        try:  # view.html beside the figures (`suture view`); a page that cannot be written never hides the outcome
            write_view(folder, plan=plan)
        except (TaskError, OSError) as exc:
            say(f"view.html not written: {exc}")
    summary["out_dir"] = str(folder)
    if outcome.breach is not None:
        b = outcome.breach
        raise HardwareError(
            f"safety stop at t = {outcome.stop_t_s:.3f} s (plan t = {outcome.stop_plan_t_s:.3f} s): {b.detail}"
        )
    return summary


def _sigterm_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # the run loop turns it into a stop of the robot
