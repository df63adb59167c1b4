"""Batch scheduling (batch.cost): the cost estimate follows the planned duration and the command, and both the
local pool and a Dask cluster start the costliest job first."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml
from batch_tasks import small_task

from suturecli.batch.cost import job_cost_s, longest_first, planned_duration_s, task_text_cost_s
from suturecli.batch.engine import BatchOptions, run_batch
from suturecli.batch.records import Entry, Job, Outcome, RobotFiles
from suturecli.batch.runners import run_local, start_pool
from suturecli.planning.planner import plan_task
from suturecli.spec.resources import bundled_tasks
from suturecli.spec.task import Task
from suturecli.spec.task_file import load_task

THREE = [{"entry": [0.744 + 0.006 * i, 0.009, 0.05], "exit": [0.744 + 0.006 * i, -0.009, 0.05]} for i in range(3)]
ROBOT = RobotFiles("r.yaml", "", "r.urdf", "", "r.yaml")


def _write(folder: Path, name: str, **top: Any) -> str:
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(small_task(name=name, **top)), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("task", [*bundled_tasks(), "small", "small-three"], ids=lambda t: getattr(t, "stem", t))
def test_planned_duration_is_within_15_percent_of_the_plan(task: Path | str, tmp_path: Path) -> None:
    """The estimate from durations, docking speed and geometry is within 15 % of the planned dock-to-dock time
    (the bundled tasks, and the small batch task with one and three throws)."""
    if isinstance(task, str):
        task = Path(_write(tmp_path, task, **({"stitches": THREE} if task == "small-three" else {})))
    loaded = load_task(task)
    plan = plan_task(loaded)
    assert planned_duration_s(loaded.task) == pytest.approx(plan.t[-1] - plan.t[0], rel=0.15)


def test_more_throws_longer_throws_and_sim_cost_more() -> None:
    """A three-throw task costs more than one throw, a longer throw more than a shorter one, sim more than plan."""
    one = Task.model_validate(small_task())
    three = Task.model_validate(small_task(stitches=THREE))
    slow = Task.model_validate(small_task(motion={**small_task()["motion"], "stitch_duration_s": 6.0}))
    for command in ("plan", "sim"):
        assert job_cost_s(three, command) > job_cost_s(one, command)
        assert job_cost_s(slow, command) > job_cost_s(one, command)
    assert job_cost_s(one, "sim") > 2.0 * job_cost_s(one, "plan")


def test_longest_first_keeps_the_input_order_for_equal_costs() -> None:
    """Jobs sort by falling cost; equal tasks stay in input order; text that is not a task costs 0 and goes last."""
    one, three = yaml.safe_dump(small_task()), yaml.safe_dump(small_task(stitches=THREE))
    jobs = [Job(Entry(run=n, task=n, file=f"{n}.yaml"), "sim", text, ROBOT)
            for n, text in (("a", one), ("bad", "- not a task"), ("b", one), ("c", three))]
    ordered = longest_first(jobs)
    assert [job.entry.run for job, _ in ordered] == ["c", "a", "b", "bad"]
    assert ordered[0][1] == task_text_cost_s(three, "sim") > ordered[1][1] == ordered[2][1] > ordered[3][1] == 0.0


def record_start(job: Job, dest: str | None) -> Outcome:
    """Stand-in for run_job: reports when it started."""
    import time

    return Outcome("passed", message=repr(time.monotonic()))


def test_the_local_pool_starts_jobs_in_the_order_given() -> None:
    """One worker runs the jobs exactly in the order they were submitted (first come, first served)."""
    names = ["e", "a", "d", "b", "c"]
    jobs = [Job(Entry(run=n, task=n, file=f"{n}.yaml"), "plan", "", ROBOT) for n in names]
    started: dict[str, float] = {}
    run_local(jobs, start_pool(1, figures=False), lambda job, o: started.__setitem__(job.entry.run, float(o.message)),
              fn=record_start)
    assert sorted(started, key=started.get) == names


def test_batch_runs_a_long_task_listed_last_first(tmp_path: Path) -> None:
    """Two one-throw tasks and a three-throw task listed last, one worker: the three-throw task runs first,
    and the rows still come back in input order."""
    paths = [_write(tmp_path, "one-a"), _write(tmp_path, "one-b"), _write(tmp_path, "three", stitches=THREE)]
    finished: list[str] = []
    result = run_batch(paths, tmp_path / "out", BatchOptions(command="plan", workers=1, figures=False),
                       on_done=lambda record: finished.append(record.entry.run))
    assert finished[0] == "three"
    assert [r.entry.run for r in result.records] == ["one-a", "one-b", "three"]


def test_dask_runs_the_costliest_job_first(tmp_path: Path) -> None:
    """On a one-thread Dask worker the three-throw task listed last runs first (submission order and priority)."""
    distributed = pytest.importorskip("distributed", reason="the cluster extra (dask[distributed]) is not installed")
    paths = [_write(tmp_path, "one-a"), _write(tmp_path, "one-b"), _write(tmp_path, "three", stitches=THREE)]
    finished: list[str] = []
    with distributed.LocalCluster(host="127.0.0.1", n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address="127.0.0.1:0") as cluster:
        run_batch(paths, tmp_path / "out", BatchOptions(command="plan", scheduler=cluster.scheduler_address,
                                                        figures=False),
                  on_done=lambda record: finished.append(record.entry.run))
    assert finished[0] == "three"
