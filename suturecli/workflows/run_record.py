"""A run's folder as one record across a stop and its recoveries.

- Folder: `--out` exactly; without it ./suture-out/<task>/run/ for the first run and run-2, run-3, ... for
  the next ones (a run never overwrites or appends to an earlier one); `--recover` without `--out` goes to
  the newest of them. A recovery never appends to a run that completed (or was already recovered).
- run.csv: a recovery appends its samples with `t_s` continuing from the last row (plus the time between).
- summary.json: the stopped run's keys stay as they were (`ok: false`, `completed: false`, its stop cause
  and time); the recovery is added under `recover` (earlier recoveries under `earlier_recoveries`). A run
  whose process died left no summary: it is rebuilt from run.csv (stop cause `no_summary`).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TaskError
from ..files.writers import RowWriter
from .output_folder import OUT_ROOT


def _numbered(base: Path) -> list[Path]:
    """base, base-2, base-3, ... that exist, in order."""
    found = [base] if base.is_dir() else []
    k = 2
    while Path(f"{base}-{k}").is_dir():
        found.append(Path(f"{base}-{k}"))
        k += 1
    return found


def _has_record(folder: Path) -> bool:
    return (folder / "run.csv").is_file() or (folder / "summary.json").is_file()


def run_folder(out: Path | None, task_name: str, recover: bool, kind: str = "run") -> Path:
    """Where this run writes (not created here: a recovery with nothing to recover changes no file); kind "run"
    or "air-run" (`suture run --air-offset`)."""
    if out is not None:
        return out
    base = OUT_ROOT / task_name / kind
    existing = _numbered(base)
    if recover:
        return existing[-1] if existing else base
    if not existing or not _has_record(existing[-1]):
        return existing[-1] if existing else base
    return Path(f"{base}-{len(existing) + 1}")


def make_folder(folder: Path) -> Path:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TaskError(f"--out: cannot create output folder {folder} ({exc.strerror})") from None
    return folder


def _read_summary(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def check_recoverable(folder: Path) -> None:
    """TaskError (exit 2, nothing moved) if the folder's run completed or was already recovered."""
    earlier = _read_summary(folder)
    if earlier is None:
        return
    rec = earlier.get("recover")
    if earlier.get("completed") or (isinstance(rec, dict) and rec.get("completed")):
        what = "completed" if earlier.get("completed") else "was recovered to its dock pose"
        raise TaskError(f"--recover: the run in {folder} {what}; a recovery is not appended to it. Give --out "
                        f"with the folder of the run that stopped; nothing was moved")


def _last_t(log_path: Path) -> float | None:
    """The last row's t_s of run.csv (None if it has no rows)."""
    try:
        with log_path.open("rb") as fh:
            fh.seek(0, 2)
            fh.seek(max(0, fh.tell() - 4096))
            lines = fh.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        try:
            return float(line.split(",", 1)[0])
        except ValueError:
            continue
    return None


class ContinuedLog(RowWriter):
    """run.csv appended by a recovery: `t_s` continues from the stopped run's last row, plus the wall time
    since it was written (the file's modification time), so it never goes backwards."""

    def __init__(self, path: Path, header: list[str]) -> None:
        super().__init__(path, header, append=True)
        last = _last_t(path) if path.is_file() else None
        gap = max(0.0, time.time() - path.stat().st_mtime) if last is not None else 0.0
        self.offset_s = 0.0 if last is None else last + gap
        self.first_t_s: float | None = None

    def write(self, row: np.ndarray | list[float | str]) -> None:
        row = list(row)
        row[0] = float(row[0]) + self.offset_s
        if self.first_t_s is None:
            self.first_t_s = row[0]
        super().write(row)


def earlier_run(folder: Path, task: str) -> dict[str, Any]:
    """The stopped run's summary as it was, or one rebuilt from its run.csv when its process died."""
    earlier = _read_summary(folder)
    if earlier is not None:
        return earlier
    last = _last_t(folder / "run.csv")
    if last is None:  # a recovery into a folder without the stopped run's record (another --out)
        return {"task": task, "command": "run", "ok": False, "completed": False, "failures": [],
                "stop_cause": None, "stop_detail": "no record of the stopped run in this folder", "stop_time_s": None}
    return {"task": task, "command": "run", "ok": False, "completed": False, "failures": [
        "stopped: the run left no summary.json (its process ended without one)"], "stop_cause": "no_summary",
        "stop_detail": "the run left no summary.json (its process ended without one)", "stop_time_s": last}


def with_recovery(folder: Path, task: str, recovery: dict[str, Any]) -> dict[str, Any]:
    """The stopped run's summary (top-level keys kept) with this recovery under `recover`."""
    earlier = earlier_run(folder, task)
    previous = earlier.pop("recover", None)
    if previous is not None:
        earlier["earlier_recoveries"] = [*earlier.get("earlier_recoveries", []), previous]
    return {**earlier, "recover": recovery}


def read_log(path: Path) -> dict[str, np.ndarray]:
    """run.csv's columns by name (phase as strings)."""
    with path.open(encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    cols = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=None, encoding="utf-8", names=header, ndmin=1)
    return {name: np.asarray(cols[name]) for name in header}


def redraw_record(folder: Path, loaded: Any, robot: Any, marks: list[tuple[float, str]]) -> list[Path]:
    """run_joints.png and run_errors.png of the whole run.csv (run and recoveries) with `marks` (t_s, label)."""
    from ..figures.run_figures import record_figures

    log = read_log(folder / "run.csv")
    path = log["phase"] != "approach"
    if path.sum() < 2:
        return []
    q = np.stack([log[f"q{j}"] for j in range(1, 9)], axis=1)[path].astype(float)
    lim = loaded.task.run.limits
    return record_figures(loaded.name, log["t_s"][path].astype(float), q, log["tip_error_m"][path].astype(float),
                          log["rcm_error_m"][path].astype(float), log["in_body"][path].astype(float) > 0.5,
                          log["phase"][path], (lim.accept_tip_error_m, lim.accept_rcm_error_m), robot.limits,
                          marks, folder)
