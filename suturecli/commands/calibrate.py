"""`suture calibrate trocar|tip|wrist`: set-up calibration from recorded poses or a live robot.

A thin shell over suturecli.calibration: pick the input (CSV file or robot), run the calibration, show
it (text or one JSON object), write it back only when it passes its sanity checks.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from .common import SutureCommand, SutureGroup, handle_errors

app = typer.Typer(
    help="Set-up calibration: trocar point, jaw-tip offset, wrist servo zeros.",
    no_args_is_help=True,
    cls=SutureGroup,
    rich_markup_mode=None,  # click's plain help: rendering it with rich costs 0.1 s, a whole start-up again
)

PosesOpt = Annotated[
    Path | None,
    typer.Option("--poses", help="CSV of recorded joints q1..q8 in rad (q1_deg.. in degrees; q7, q8 may be absent)."),
]
RobotHostOpt = Annotated[
    str | None, typer.Option("--robot", help="Record live from the TM robot at HOST (Modbus state, read only).")
]
ModbusPortOpt = Annotated[
    int | None, typer.Option("--modbus-port", help="TM Modbus TCP port (default: the robot file's tm.modbus_port).")
]
ModelOpt = Annotated[
    str | None,
    typer.Option("--model", help="Robot name or robot YAML for the kinematics (default: see the help text)."),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of text.")]


def _say(text: str) -> None:
    typer.echo(text, err=True)  # prompts and progress go to stderr: stdout holds only the result


def _ask(prompt: str) -> str | None:
    _say(prompt)
    line = sys.stdin.readline()
    return None if line == "" else line


def _one_source(file_opt: str, file: Path | None, live_opt: str, live: str | None) -> None:
    from ..errors import TaskError

    if (file is None) == (live is None):
        raise TaskError(f"give exactly one of {file_opt} FILE or {live_opt} HOST")


def _robot(model: str | None, fallback: Path | None = None) -> Any:
    from ..model.robot import load_robot
    from ..spec.resources import DEFAULT_ROBOT

    if model is not None:
        return load_robot(model, Path.cwd())
    return load_robot(str(fallback) if fallback is not None else DEFAULT_ROBOT)


def _show(summary: dict[str, Any], lines: list[str], as_json: bool, title: str) -> None:
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    typer.echo(title)
    for line in lines:
        typer.echo("  " + line)


def _values(v: Any) -> str:
    if v is None:
        return "(not set: the URDF's value)"
    return "[" + ", ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v) + "]"


def _finish(
    summary: dict[str, Any], lines: list[str], as_json: bool, title: str, target: Path | None,
    write: Callable[[], Any], key: str, new: Any,
) -> None:
    """Show the result; write it when asked and sane (printing `key: old -> new`), else exit 1 naming the
    failed checks."""
    from ..calibration.procedures import refuse_if_problems
    from ..errors import SutureError

    summary["written"] = None
    old = None
    if target is not None and not summary["problems"]:
        try:
            old = write()
        except SutureError:
            _show(summary, lines, as_json, title)  # the result stays visible when the write is refused
            raise
        summary["written"] = str(target)
        summary["previous"] = old
    _show(summary, lines, as_json, title)
    refuse_if_problems(summary, target)
    if target is not None and not as_json:
        typer.echo(f"  {key}: {_values(old)} -> {_values(new)}, written to {target}")


def _live_joints(
    host: str,
    port: int | None,
    robot: Any,
    estimate: Callable[[Any], str],
    extra: Callable[[], Any] | None = None,
) -> Any:
    """Joint sets (n, 8) recorded from the TM state table; `extra()` gives q7, q8 (else 0)."""
    import numpy as np

    from ..calibration.live import record_samples, running_estimate
    from ..calibration.sources import tm_joint_reader

    tm = robot.config.tm
    with tm_joint_reader(host, port or tm.modbus_port, tm.modbus_unit) as read_arm:

        def read() -> np.ndarray:
            wrist = extra() if extra is not None else np.zeros(2)
            return np.concatenate([read_arm(), wrist])

        _say(f"connected to {host}:{port or tm.modbus_port}")
        return record_samples(read, running_estimate(estimate), _ask, _say)


@app.command("trocar", cls=SutureCommand)
@handle_errors
def trocar(
    poses: PosesOpt = None,
    robot: RobotHostOpt = None,
    modbus_port: ModbusPortOpt = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
    write: Annotated[
        Path | None, typer.Option("--write", help="Update this task file's `trocar` (the rest is kept).")
    ] = None,
    max_rms_mm: Annotated[float, typer.Option("--max-rms-mm", help="Sanity bound on the RMS line distance.")] = 1.0,
    max_sigma_mm: Annotated[float, typer.Option("--max-sigma-mm", help="Sanity bound on the 1-sigma.")] = 0.5,
) -> None:
    """Locate the trocar from poses with the shaft through the incision (least-squares line point).

    The robot model is --model, else the --write task's robot, else the bundled robot. Poses that do not share
    one incision are told so; --write prints the old and the new trocar.

    Example: suture calibrate trocar --poses trocar-poses.csv --write my-task.yaml
    """
    from ..calibration.procedures import calibrate_trocar, write_trocar
    from ..calibration.summary import trocar_lines
    from ..model.kinematics import Kinematics

    _one_source("--poses", poses, "--robot", robot)
    rob = _robot(model, _task_robot(write))
    kin = Kinematics(rob)
    bounds = (max_rms_mm * 1e-3, max_sigma_mm * 1e-3)
    if poses is not None:
        from ..calibration.sources import joints_from_csv

        q = joints_from_csv(poses, rob)
    else:

        def estimate(samples: Any) -> str:
            s = calibrate_trocar(kin, samples, *bounds)
            x, y, z = (v * 1e3 for v in s["trocar_m"])
            return f"trocar ({x:.2f}, {y:.2f}, {z:.2f}) mm, RMS {s['rms_m'] * 1e3:.3f} mm"

        q = _live_joints(robot, modbus_port, rob, estimate)
    summary = calibrate_trocar(kin, q, *bounds)
    _finish(
        summary,
        trocar_lines(summary),
        as_json,
        "trocar calibration",
        write,
        lambda: write_trocar(write, summary["trocar_m"]),
        "trocar",
        summary["trocar_m"],
    )


def _task_robot(task: Path | None) -> Path | None:
    """The robot YAML a task file names (so the trocar is in that robot's base frame)."""
    if task is None:
        return None
    from ..spec.resources import resolve_robot_file
    from ..spec.task_file import load_task

    loaded = load_task(task)
    return resolve_robot_file(loaded.task.robot, task.parent)


@app.command("tip", cls=SutureCommand)
@handle_errors
def tip(
    poses: PosesOpt = None,
    robot: RobotHostOpt = None,
    modbus_port: ModbusPortOpt = None,
    servo: Annotated[
        str | None, typer.Option("--servo", help="With --robot: disc servos at HOST:PORT or /dev/ttyX (wrist angles).")
    ] = None,
    model: ModelOpt = None,
    as_json: JsonOpt = False,
    write_robot: Annotated[
        Path | None, typer.Option("--write-robot", help="Update this robot YAML's tool.jaw_tip_offset_m.")
    ] = None,
    max_rms_mm: Annotated[float, typer.Option("--max-rms-mm", help="Sanity bound on the RMS residual.")] = 0.5,
    max_sigma_mm: Annotated[float, typer.Option("--max-sigma-mm", help="Sanity bound on the offset 1-sigma.")] = 0.2,
) -> None:
    """Pivot-calibrate the jaw tip: hold it on one point while turning wrist and arm.

    The robot model is --model, else the --write-robot file, else the bundled robot (never written
    unless named).

    Example: suture calibrate tip --poses pivot.csv --write-robot my-robot.yaml
    """
    from ..calibration.procedures import calibrate_tip, write_robot_values
    from ..calibration.summary import pivot_lines
    from ..errors import TaskError
    from ..model.kinematics import Kinematics

    _one_source("--poses", poses, "--robot", robot)
    rob = _robot(model, write_robot)
    kin = Kinematics(rob)
    bounds = (max_rms_mm * 1e-3, max_sigma_mm * 1e-3)
    if poses is not None:
        from ..calibration.sources import joints_from_csv

        q = joints_from_csv(poses, rob)
    else:
        if servo is None:
            raise TaskError("--robot: the tip calibration also needs --servo HOST:PORT for the wrist angles")
        q = _live_tip(robot, modbus_port, servo, rob, kin, bounds)
    summary = calibrate_tip(kin, q, *bounds)

    def write() -> Any:
        return write_robot_values(write_robot, ("tool", "jaw_tip_offset_m"), summary["jaw_tip_offset_m"])

    _finish(summary, pivot_lines(summary), as_json, "jaw-tip pivot calibration", write_robot, write,
            "tool.jaw_tip_offset_m", summary["jaw_tip_offset_m"])


def _live_tip(host: str, port: int | None, spec: str, rob: Any, kin: Any, bounds: tuple[float, float]) -> Any:
    from ..calibration.procedures import calibrate_tip, servo_settings
    from ..calibration.sources import read_disc_state, servo_reader, wrist_joints

    _, M = servo_settings(rob)

    def estimate(samples: Any) -> str:
        s = calibrate_tip(kin, samples, *bounds)
        t = [round(v * 1e3, 3) for v in s["jaw_tip_offset_m"]]
        return f"tip offset {t} mm, RMS {s['rms_m'] * 1e3:.3f} mm"

    with servo_reader(spec, rob) as client:
        return _live_joints(host, port, rob, estimate, extra=lambda: wrist_joints(read_disc_state(client), M))


@app.command("wrist", cls=SutureCommand)
@handle_errors
def wrist(
    records: Annotated[
        Path | None,
        typer.Option("--records", help="CSV of disc a5..a7 readings, instrument straight: a5_counts.. or a5.. in rad."),
    ] = None,
    servo: Annotated[
        str | None, typer.Option("--servo", help="Record live from the disc servos at HOST:PORT or /dev/ttyX.")
    ] = None,
    model: ModelOpt = None,
    jaw_deg: Annotated[float, typer.Option("--jaw-deg", help="Jaw angle while recording (0 = closed).")] = 0.0,
    as_json: JsonOpt = False,
    write_robot: Annotated[
        Path | None, typer.Option("--write-robot", help="Update this robot YAML's servo.zero_counts.")
    ] = None,
    step_deg: Annotated[float, typer.Option("--step-deg", help="Live jog step of pitch/yaw/jaw.")] = 1.0,
    speed_fraction: Annotated[
        float, typer.Option("--speed-fraction", help="Live jog speed, fraction of servo.max_speed_rad_s.")
    ] = 0.1,
) -> None:
    """Zero the wrist disc servos from readings with the instrument straight (pitch = yaw = 0).

    Live, the discs are jogged at reduced speed inside their limits until the instrument is straight.

    Example: suture calibrate wrist --records straight.csv --write-robot my-robot.yaml
    """
    from ..calibration.procedures import calibrate_wrist, servo_settings, write_robot_values
    from ..calibration.summary import wrist_lines

    _one_source("--records", records, "--servo", servo)
    rob = _robot(model, write_robot)
    cfg, _ = servo_settings(rob)
    jaw = math.radians(jaw_deg)
    if records is not None:
        from ..calibration.sources import counts_from_csv

        counts, source = counts_from_csv(records, cfg.counts_per_rad, cfg.zero_counts), str(records)
    else:
        from ..calibration.jog import jog_and_record

        counts, source = jog_and_record(servo, rob, jaw, step_deg, speed_fraction, _ask, _say), f"servo {servo}"
    summary = calibrate_wrist(rob, counts, jaw, source)

    def write() -> Any:
        return write_robot_values(write_robot, ("servo", "zero_counts"), summary["zero_counts"])

    _finish(summary, wrist_lines(summary), as_json, "wrist servo zero calibration", write_robot, write,
            "servo.zero_counts", summary["zero_counts"])
