"""Where a command writes: exactly `--out`, or ./suture-out/<task name>/<command>/."""

from __future__ import annotations

from pathlib import Path

OUT_ROOT = Path("suture-out")
COMMAND_FOLDERS = ("plan", "sim", "run", "air-run", "ports", "robust")


def output_dir(out: Path | None, task_name: str, command: str) -> Path:
    """DIR, default ./suture-out/<task name>/<command>/ (created); `--out` is exactly that folder."""
    if command not in COMMAND_FOLDERS:
        raise ValueError(f"no output folder for command {command!r}")
    path = out if out is not None else OUT_ROOT / task_name / command
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from ..errors import TaskError

        raise TaskError(f"--out: cannot create output folder {path} ({exc.strerror})") from None
    return path
