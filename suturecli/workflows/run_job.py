"""Execute a task on the robot into its folder: plan, refuse or confirm, stream under the supervisor, record.

Also the recovery after a stop (`--recover`): the plan back out from the measured pose.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any


def run_summary(plan: Any, outcome: Any, ep: Any) -> dict[str, Any]:
    """A run's summary.json: the measured motion against the plan, acceptance, how it stopped, and whether the
    robot was commissioned (`commissioned`, and `commissioned_date` when it was)."""
    from ..analysis.evaluation import check_acceptance, evaluate_motion
    from ..hardware.commissioning import commissioned_settings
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
    failures = [f + outcome.stall_note() for f in failures]  # an accuracy miss on a PC that stalled: say so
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
        "listen_packets": outcome.listen_packets,
        "listen_longest_gap_s": outcome.listen_longest_gap_s,
        "loop_longest_gap_s": outcome.loop_longest_gap_s,
        "pvt_packets": len(outcome.packet_points),
        "pvt_points_per_packet": _spread(outcome.packet_points),
        "robot": f"{ep.host}:{ep.tm_port}",
        "robot_modbus": f"{ep.host}:{ep.modbus_port}",
        "servo": ep.servo,
        **commissioned_settings(plan.robot.config.tm).summary(),
    })
    return summary


def _spread(values: Any) -> dict[str, float] | None:
    """min, median and max of a few counts (None when there are none)."""
    if not len(values):
        return None
    import numpy as np

    v = np.asarray(values, dtype=float)
    return {"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max())}


def recovery_from_pose(plan: Any, ep: Any) -> tuple[Any, Any, Any] | None:
    """The recovery plan, program and where on the plan it starts (planning.recovery.Located) from the
    robot's measured pose; None if the instrument is already out.

    Raises HardwareError (exit 3, nothing moved) when the pose is not on the plan within 1 mm.
    """
    from ..errors import HardwareError, InfeasibleError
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
    try:
        rec = recovery_plan(plan, kin, q_now, where.index)
        return rec, build_program(rec), where
    except InfeasibleError as exc:  # no way back along the plan within the robot's limits
        raise HardwareError(f"manual retraction needed: the way back out along the plan cannot be executed "
                            f"({exc}); nothing was moved") from None


def enforced_text(plan: Any, recovery: Any | None = None) -> str:
    """The limits the supervisor enforces, the robot file and the calibration in use (shown before moving)."""
    from ..hardware.supervisor import RECOVERY_MARGIN_M
    from .provenance import calibration_applied

    lim = plan.loaded.task.run.limits
    lines = [(
        f"limits enforced (run.limits): RCM {lim.rcm_error_m * 1e3:g} mm, tip {lim.tip_error_m * 1e3:g} mm, tracking "
        f"{lim.tracking_error_rad * 1e3:g} mrad, feedback age {lim.feedback_age_s * 1e3:g} ms; a joint not following "
        f"its command stops the run; acceptance RCM {lim.accept_rcm_error_m * 1e3:g} mm, tip "
        f"{lim.accept_tip_error_m * 1e3:g} mm"
    )]
    if recovery is not None:
        lines.append(
            f"recovery: starts in the body where the robot stands ({recovery.rcm_error_m * 1e3:.3f} mm from the "
            f"trocar, {recovery.tip_error_m * 1e3:.3f} mm from the plan); its errors may grow at most "
            f"{RECOVERY_MARGIN_M * 1e3:g} mm past the smallest so far, tightening to run.limits")
    cal = calibration_applied(plan.robot)
    values = ", ".join(f"{k} {cal[k]}" for k in ("adapter_length_m", "jaw_tip_offset_m", "servo_zero_counts")
                       if cal[k] is not None)
    lines.append(f"robot file {cal['file']}; calibration {cal['date_utc'] or 'never written by suture calibrate'}"
                 + (f" ({values})" if values else ""))
    return "\n".join(lines)


def write_refused(folder: Path, loaded: Any, exc: Any, recover: bool, prov: dict[str, Any]) -> None:
    """summary.json and infeasible.png of a run that could not start (nothing moved; run.csv untouched).

    A refused recovery keeps the stopped run's summary and adds its own under `recover`."""
    from ..files.writers import write_summary
    from ..reports.infeasible import infeasible_summary, write_infeasible
    from .run_record import make_folder, with_recovery

    make_folder(folder)
    if not recover:
        write_infeasible(folder, loaded, exc, "run", extra=prov)
        return
    summary = infeasible_summary(loaded, exc, "run", prov)
    write_summary(folder / "summary.json", with_recovery(folder, loaded.name, summary))


def execute_run(task_path: Path, robot: str, tm_port: int | None, modbus_port: int | None, servo: str | None,
                out: Path | None, recover: bool, confirm: Callable[[str], bool],
                say: Callable[[str], None], air: tuple[float, float] | None = None) -> dict[str, Any] | None:
    """Plan, connect, confirm and execute a task on the robot; writes run.csv, summary.json, the figures and
    view.html.

    air: (offset_m, speed_scale) for an air run (planning/air_run.py), into the folder `air-run/`.

    Returns the summary (`ok` false: completed outside the acceptance limits), or None when `recover` finds
    nothing to recover (nothing moved, no file changed); raises InfeasibleError (nothing moved), TaskError
    or HardwareError (a safety stop, after the files are written, or a file that could not be written: exit 3
    for every failure of a run).
    """
    from ..errors import HardwareError, OutputError

    try:
        return _execute_run(task_path, robot, tm_port, modbus_port, servo, out, recover, confirm, say, air)
    except OutputError as exc:
        raise HardwareError(str(exc)) from None


def _execute_run(task_path: Path, robot: str, tm_port: int | None, modbus_port: int | None, servo: str | None,
                 out: Path | None, recover: bool, confirm: Callable[[str], bool],
                 say: Callable[[str], None], air: tuple[float, float] | None = None) -> dict[str, Any] | None:
    from ..errors import HardwareError, InfeasibleError, LogWriteError, OutputError, TaskError
    from ..files.writers import RowWriter, write_summary
    from ..hardware.commissioning import commissioned_settings, not_commissioned_note
    from ..hardware.executor import LOG_HEADER, Endpoints, execute
    from ..hardware.program import build_program
    from ..hardware.servo import check_servo_spec
    from ..hardware.supervisor import JointFollow, RecoverySupervisor
    from ..planning.remedies import plan_checked
    from ..spec.task_file import load_task
    from .provenance import loaded_robot, provenance_fields, utc_now
    from .run_record import ContinuedLog, check_recoverable, make_folder, run_folder, with_recovery

    started = utc_now()
    loaded = load_task(task_path)
    kind = "run" if air is None else "air-run"
    folder = run_folder(out, loaded.name, recover, kind)
    try:
        if air is None:
            plan = plan_checked(loaded)
        else:
            from ..planning.air_run import plan_air_run

            plan = plan_air_run(loaded, *air)
        program = build_program(plan)  # TM and servo limits: refused before any connection
    except InfeasibleError as exc:
        write_refused(folder, loaded, exc, recover, provenance_fields(task_path, loaded_robot(loaded), started))
        raise
    prov = provenance_fields(task_path, plan.robot, started)
    if air is not None:  # the confirmation says so before anything moves
        ask = confirm

        def confirm(text: str) -> bool:
            return ask(f"AIR RUN: the sequence {air[0]:g} m out along the body's normal at {air[1]:g} x speed, "
                       f"the instrument kept out of the patient\n{text}")
    tm = plan.robot.config.tm
    ep = Endpoints(robot, tm_port or tm.listen_port, modbus_port or tm.modbus_port,
                   servo or f"{robot}:{plan.robot.config.servo.port}")
    check_servo_spec(ep.servo)
    supervisor = None
    where = None
    settings = commissioned_settings(tm)
    if not settings.commissioned:
        say(not_commissioned_note())
    elif not settings.ok:  # commissioning measured that the dead man cannot stop this arm: never move it
        raise HardwareError(
            f"robot file {plan.robot.yaml_path}: tm.commissioned ({settings.date}) found no dead-man stop on this "
            f"controller (leaving the listen node does not stop queued motion, or it has no data timeout); "
            f"nothing was moved: set the Listen node's data timeout and fail path, then `suture commission` again")
    if recover:
        recovered = recovery_from_pose(plan, ep)
        if recovered is None:
            say("the instrument is outside the body: nothing to recover; nothing was moved and no file was changed")
            return None
        check_recoverable(folder)
        original, (plan, program, where) = plan, recovered
        supervisor = RecoverySupervisor(plan.loaded.task.run.limits, where.rcm_error_m, where.tip_error_m,
                                        JointFollow(plan.t, plan.q))
    make_folder(folder)
    try:
        log = ContinuedLog(folder / "run.csv", LOG_HEADER) if recover else RowWriter(folder / "run.csv", LOG_HEADER)
    except OSError as exc:
        raise TaskError(f"--out: cannot write {folder / 'run.csv'} ({exc.strerror})") from None
    except ValueError as exc:  # an older run.csv with other columns: start a new one beside it
        raise TaskError(f"--out: {exc}; use another --out folder") from None
    text = enforced_text(plan, where)
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    log_error: LogWriteError | None = None
    outcome = None
    try:
        with log:
            outcome = execute(plan, program, ep, log, lambda desc: confirm(f"{desc}\n{text}"), recovering=recover,
                              supervisor=supervisor)
    except InfeasibleError as exc:  # no safe approach to the dock pose: nothing moved
        write_refused(folder, loaded, exc, recover, prov)
        raise
    except LogWriteError as exc:  # the last rows could not be written when the log closed (the run had ended)
        log_error = exc
    finally:
        signal.signal(signal.SIGTERM, previous)
    if outcome is None:  # the log failed outside the supervised loop (which stops on it as cause `log`)
        raise log_error  # type: ignore[misc]
    stop = None
    if outcome.breach is not None:
        head = "manual retraction needed: the recovery stopped" if recover else "safety stop"
        stop = f"{head} at t = {outcome.stop_t_s:.3f} s (plan t = {outcome.stop_plan_t_s:.3f} s): " \
               f"{outcome.breach.detail}"
    summary = {**run_summary(plan, outcome, ep), **prov}
    if air is not None:
        summary["air_run"] = {"offset_m": air[0], "speed_scale": air[1]}
    try:
        if recover:
            summary["recover_start_t_s"] = log.first_t_s
            record = with_recovery(folder, loaded.name, summary)
            write_summary(folder / "summary.json", record)
            _redraw(folder, original, record)
        else:
            write_summary(folder / "summary.json", summary)
            if len(outcome.path_t) >= 2:
                from ..figures.run_figures import run_figures

                run_figures(plan, outcome.path_t, outcome.path_q, outcome.tip_error, outcome.rcm_error,
                            outcome.in_body, folder)
                _write_view(folder, plan, say)
    except OutputError as exc:  # a full disk after the robot stopped: exit 3 like the run's other failures
        raise HardwareError(f"{stop}; {exc}" if stop else str(exc)) from None
    summary["out_dir"] = str(folder)
    if stop is not None:
        raise HardwareError(stop)
    if log_error is not None:
        raise log_error
    return summary


def _write_view(folder: Path, plan: Any, say: Callable[[str], None]) -> None:
    """view.html beside the figures (`suture view`); a page that cannot be written never hides the outcome."""
    from ..errors import TaskError
    from ..replay.view import write_view

    try:
        write_view(folder, plan=plan)
    except (TaskError, OSError) as exc:
        say(f"view.html not written: {exc}")


def _redraw(folder: Path, plan: Any, record: dict[str, Any]) -> None:
    """The run's figures over the whole record, the stop and every recovery marked."""
    from .run_record import redraw_record

    marks: list[tuple[float, str]] = []
    if record.get("stop_time_s") is not None:
        marks.append((float(record["stop_time_s"]), f"stop: {record.get('stop_cause')}"))
    for k, rec in enumerate([*record.get("earlier_recoveries", []), record["recover"]]):
        if rec.get("recover_start_t_s") is not None:
            marks.append((float(rec["recover_start_t_s"]), f"recovery {k + 1}"))
    redraw_record(folder, plan.loaded, plan.robot, marks)


def _sigterm_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # the run loop turns it into a stop of the robot
