"""Commission a controller into a folder: measure (suturecli.commissioning), write commission.json, and on
request a copy of the robot file with its `tm.commissioned` block.

Which robot file: the robot of `--task` (a task file or bundled task name), by default the bundled default
task's, i.e. the bundled robot `tm5-700-lnd`. It gives the Modbus unit, the PVT time unit, joint 6's limits
and the servo map the measurement uses, and it is the file `--write` copies.
"""

from __future__ import annotations

import datetime
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import TaskError

DEFAULT_OUT = Path("suture-out") / "commission"


def _atomic_write(path: Path, text: str, option: str) -> None:
    """Write text to path through a temporary file in the same folder and a rename: never half a file."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        raise TaskError(f"{option}: cannot write {path} ({exc.strerror})") from None


def commissioned_robot_text(robot_path: Path, block: dict[str, Any]) -> str:
    """The robot file's text with `tm.commissioned` set to block and a relative `urdf` made absolute, so the
    copy validates wherever it is written; every other byte (comments) kept."""
    from ..files.yaml_edit import set_block, set_string
    from ..files.yaml_reader import read_text
    from ..model.robot import load_robot_config

    text = read_text(robot_path, "robot")
    urdf = load_robot_config(robot_path).urdf
    if not Path(urdf).expanduser().is_absolute():
        text = set_string(text, str(robot_path), ("urdf",), str((robot_path.parent / urdf).resolve()))
    return set_block(text, str(robot_path), ("tm", "commissioned"), block)


def write_commissioned_robot(robot_path: Path, target: Path, block: dict[str, Any]) -> None:
    """Write the commissioned copy of robot_path to target, only if it loads as a robot (the URDF included)."""
    from ..files.yaml_edit import write_validated
    from ..model.robot import load_robot

    text = commissioned_robot_text(robot_path, block)
    target = target.expanduser()
    existed = target.exists()
    try:
        if not existed:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text, encoding="utf-8")  # write_validated replaces an existing file
        write_validated(target, text, lambda p: load_robot(str(p.resolve())))
    except OSError as exc:
        raise TaskError(f"--write: cannot write {target} ({exc.strerror})") from None
    except BaseException:
        if not existed:
            target.unlink(missing_ok=True)
        raise


def commission_controller(
    task_path: Path, host: str, tm_port: int | None, modbus_port: int | None, servo: str | None,
    out: Path | None, write: Path | None, confirm: Callable[[str], bool], say: Callable[[str], None],
) -> tuple[Any, Path]:
    """Measure the controller at host; returns (the Commissioning, the commission.json written).

    Raises HardwareError (exit 3) naming the endpoint on a link or robot failure, TaskError (exit 2) on a bad
    option; nothing moves unless `confirm` says yes.
    """
    from ..commissioning.procedure import commission
    from ..errors import HardwareError
    from ..hardware.servo import check_servo_spec
    from ..model.robot import load_robot
    from ..spec.task_file import load_task

    loaded = load_task(task_path)
    robot = load_robot(loaded.task.robot, task_path.parent)
    tm = robot.config.tm
    if robot.config.servo is None:
        raise TaskError(f"{robot.yaml_path}: commissioning needs the robot file's servo section")
    servo = servo or f"{host}:{robot.config.servo.port}"
    check_servo_spec(servo)
    folder = out if out is not None else DEFAULT_OUT
    if not confirm(f"commissioning {host} (robot file {robot.yaml_path}): joint 6 rolls a few degrees and the "
                   f"wrist's pitch disc moves 3 degrees and back. The instrument must be out of any body."):
        raise HardwareError("commissioning not confirmed: nothing moved")
    t0 = datetime.datetime.now(datetime.timezone.utc)
    result = commission(host, tm_port or tm.listen_port, modbus_port or tm.modbus_port, servo, robot, say)
    path = folder / "commission.json"
    _atomic_write(path, json.dumps(result.to_json(), indent=2) + "\n", "--out")
    if write is not None:
        block = {"date": t0.strftime("%Y-%m-%dT%H:%M:%SZ"), **result.to_json()}
        write_commissioned_robot(robot.yaml_path, write, block)
    return result, path
