"""Self-contained batch jobs and the worker function that runs one.

A job carries the task text and the robot YAML + URDF text, so a worker needs suturecli installed but no
shared filesystem: it writes them to a private temporary folder, runs the command there and returns the
summary and every output file as bytes. The local pool and the Dask cluster run this same function on the
same payload, which is why their results agree.
"""

from __future__ import annotations

import importlib
import json
import tempfile
import threading
import time
import traceback
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..errors import EXIT_LIMITS, DivergenceError, InfeasibleError, SutureError
from ..files.writers import json_ready
from .folders import prepare_run_folder, write_outcome
from .records import ACCEPTANCE, DIVERGED, INTERNAL, INVALID, OUT_DIR, ROBOT_DIR, TASK_FILE, Job, Outcome

# Pinocchio, PyBullet and matplotlib state is per process; a Dask worker with several threads must still
# run one job at a time in it.
_RUN_LOCK = threading.Lock()


def _materialise(job: Job, root: Path) -> Path:
    robot_dir = root / ROBOT_DIR
    robot_dir.mkdir()
    (robot_dir / job.robot.yaml_name).write_text(job.robot.yaml_text, encoding="utf-8")
    (robot_dir / job.robot.urdf_name).write_text(job.robot.urdf_text, encoding="utf-8")
    task_path = root / TASK_FILE
    task_path.write_text(job.task_text, encoding="utf-8")
    return task_path


def _execute(command: str, task_path: Path, out: Path, figures: bool, values: dict[str, float]) -> dict[str, Any]:
    if command.startswith("robust-"):  # one trial of `suture robust`: the entry's values are its drawn truth
        from ..workflows.robust_job import execute_robust

        return execute_robust(task_path, command, values)
    if command == "ports":  # one candidate of `suture ports`: the plan's summary and margins, no files
        from ..workflows.port_job import execute_port

        return execute_port(task_path)
    if command == "plan":
        from ..workflows.plan_job import execute_plan

        return execute_plan(task_path, out, figures=figures, check_remedies=False)  # no search per variant
    from ..workflows.sim_job import execute_sim

    return execute_sim(task_path, out, figures=figures, check_remedies=False)


def _collect_files(out: Path) -> dict[str, bytes]:
    if not out.is_dir():
        return {}
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def _clean(message: str, job: Job, root: Path) -> str:
    # Messages name the worker's private copies; point them back at what the user gave.
    label = job.entry.file if job.entry.variant is None else f"{job.entry.file} variant {job.entry.variant}"
    message = message.replace(str(root / TASK_FILE), label)
    message = message.replace(str(root / ROBOT_DIR / job.robot.yaml_name), job.robot.origin)
    message = message.replace(str(root / ROBOT_DIR), str(Path(job.robot.origin).parent))
    message = message.replace(str(root / OUT_DIR), job.entry.run)  # cluster runs: files land in DIR/<run>/
    return " ".join(message.split())


def _category(exc: SutureError) -> str:
    if isinstance(exc, InfeasibleError):
        return exc.category
    if isinstance(exc, DivergenceError):
        return DIVERGED
    return ACCEPTANCE if exc.exit_code == EXIT_LIMITS else INVALID


def _run(job: Job, root: Path, out: Path) -> tuple[str, str, str, dict[str, Any] | None, dict[str, bytes]]:
    """Status, category, raw message, returned summary and extra files (a traceback) of one command run."""
    try:
        summary = _execute(job.command, _materialise(job, root), out, job.figures, job.entry.values)
    except SutureError as exc:
        status = "failed" if exc.exit_code == EXIT_LIMITS else "error"
        return status, _category(exc), "; ".join(exc.lines()), None, {}
    except Exception as exc:  # noqa: BLE001  a bug, not the task's fault: keep the traceback beside the row
        trace = traceback.format_exc().encode("utf-8")
        return "error", INTERNAL, f"internal error: {type(exc).__name__}: {exc}", None, {"traceback.txt": trace}
    summary.pop("out_dir", None)
    message = "; ".join(str(f) for f in summary.get("failures", []))
    if summary.get("ok"):
        return "passed", "", message, summary, {}
    return "failed", ACCEPTANCE, message, summary, {}


def _summary(out: Path, returned: dict[str, Any] | None) -> dict[str, Any] | None:
    path = out / "summary.json"
    if path.is_file():  # the written file is the record, in plain JSON types
        return json.loads(path.read_text(encoding="utf-8"))
    return None if returned is None else json.loads(json.dumps(json_ready(returned), default=str))


def run_job(job: Job, dest: str | None = None) -> Outcome:
    """Run one job; never raises for a task's own failure.

    With `dest` (a local worker sharing the client's disk) the command writes straight into that folder
    and the outcome carries no files; without it (a cluster worker) it writes into a private temporary
    folder and every output file comes back as bytes.
    """
    with _RUN_LOCK, tempfile.TemporaryDirectory(prefix="suture-job-") as tmp:
        root = Path(tmp)
        out = root / OUT_DIR if dest is None else Path(dest)
        if dest is not None:
            prepare_run_folder(out)
        start = time.perf_counter()
        status, category, message, returned, extra = _run(job, root, out)
        wall_s = time.perf_counter() - start
        outcome = Outcome(status, _clean(message, job, root), _summary(out, returned), extra, wall_s,
                          category=category)
        if dest is None:
            return replace(outcome, files={**_collect_files(out), **extra})
        write_outcome(out, outcome)
        return replace(outcome, files={}, written=True)


def worker_preloads(figures: bool) -> list[str]:
    """The modules a local worker imports before its first job: the pipeline, and matplotlib if it draws."""
    return ["suturecli.batch.preload_pipeline"] + (["suturecli.batch.preload_figures"] if figures else [])


def warm_up(figures: bool = True) -> None:
    """Pool initializer: import `worker_preloads`, so they are loaded before the first job is timed.

    A no-op in a worker forked from a fork server that preloaded them; the import itself under spawn.
    """
    for name in worker_preloads(figures):
        importlib.import_module(name)
