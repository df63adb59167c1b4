"""The local pool: a worker that dies takes down only its own task, and rows arrive for every job."""

from __future__ import annotations

import os

from suturecli.batch.jobs import Entry, Job, Outcome, RobotFiles
from suturecli.batch.runners import run_local, start_pool

ROBOT = RobotFiles("r.yaml", "", "r.urdf", "", "r.yaml")


def fake_run(job: Job, dest: str | None) -> Outcome:
    """Stand-in for run_job (imported by the spawned workers): 'boom' kills its process like a segfault."""
    if job.entry.run == "boom":
        os._exit(11)
    return Outcome("passed", message=job.entry.run)


def test_a_crashing_worker_fails_only_its_own_task() -> None:
    """A job whose process dies is an error row; every other job of the broken pool still passes."""
    names = ["a", "boom", "b", "c", "d"]
    jobs = [Job(Entry(run=n, task=n, file=f"{n}.yaml"), "plan", "", ROBOT) for n in names]
    seen: dict[str, Outcome] = {}
    run_local(jobs, start_pool(2), lambda job, outcome: seen.__setitem__(job.entry.run, outcome), fn=fake_run)
    assert sorted(seen) == sorted(names)
    assert seen["boom"].status == "error" and "worker process died" in seen["boom"].message
    assert all(seen[n].status == "passed" for n in names if n != "boom")
