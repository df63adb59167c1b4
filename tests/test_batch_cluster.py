"""Jobs are self-contained, and a Dask cluster on 127.0.0.1 gives the same results as the local pool."""

from __future__ import annotations

import copy
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml
from batch_tasks import small_task
from typer.testing import CliRunner

from suturecli.batch.collect import collect_items
from suturecli.batch.folders import write_outcome
from suturecli.batch.jobs import run_job
from suturecli.cli import app
from suturecli.errors import TaskError
from suturecli.spec.resources import robots_dir

BASE: dict[str, Any] = small_task()


def write_task(folder: Path, name: str, **sections: Any) -> Path:
    data = {**copy.deepcopy(BASE), "name": name, **sections}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def private_robot(folder: Path) -> str:
    """A copy of the bundled robot in `folder`, with its URDF in a subfolder; returns the YAML path."""
    (folder / "urdf").mkdir(parents=True)
    shutil.copy(robots_dir() / "tm5_700_lnd.urdf", folder / "urdf" / "tm5_700_lnd.urdf")
    data = yaml.safe_load((robots_dir() / "tm5-700-lnd.yaml").read_text(encoding="utf-8"))
    data["urdf"] = "urdf/tm5_700_lnd.urdf"
    (folder / "my-robot.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    return str(folder / "my-robot.yaml")


def test_job_runs_after_its_source_files_are_gone(tmp_path: Path) -> None:
    """A job carries its task, robot YAML and URDF: it runs with the originals deleted (no shared disk)."""
    robot = private_robot(tmp_path / "robot")
    task = write_task(tmp_path, "portable", robot=robot)
    (item,) = collect_items([task], "plan", figures=False)
    assert item.job is not None
    shutil.rmtree(tmp_path / "robot")
    task.unlink()
    outcome = run_job(item.job)
    assert outcome.status == "passed", outcome.message
    assert outcome.summary is not None and outcome.summary["task"] == "portable"
    assert {"plan.csv", "summary.json"} <= set(outcome.files)


def test_outcome_files_cannot_escape_their_folder(tmp_path: Path) -> None:
    """An output file name from a worker that climbs out of DIR/<run> is refused."""
    from suturecli.batch.records import Outcome

    with pytest.raises(TaskError, match="refusing"):
        write_outcome(tmp_path / "run", Outcome("passed", files={"../evil.txt": b"x"}))
    assert not (tmp_path / "evil.txt").exists()


def test_dask_cluster_gives_the_same_numbers_as_the_local_pool(tmp_path: Path) -> None:
    """Scheduler + 2 workers on 127.0.0.1: summary.csv and every plan.csv equal the local pool's, byte for byte."""
    distributed = pytest.importorskip("distributed", reason="the cluster extra (dask[distributed]) is not installed")
    tasks = tmp_path / "tasks"
    tasks.mkdir()
    write_task(tasks, "ok", robot=private_robot(tmp_path / "robot"))
    write_task(tasks, "tight", acceptance={"tip_error_m": 1.0e-12, "rcm_error_m": 1.0e-4})
    write_task(tasks, "invalid", needle={"radius": 0.005})
    write_task(tasks, "swept", sweep={"mode": "random", "samples": 2, "seed": 5,
                                      "parameters": {"tissue_tilt_y_deg": {"min": -10.0, "max": 10.0}}})
    args = ["batch", str(tasks / "*.yaml"), "--command", "plan", "--no-figures"]
    runner = CliRunner()
    local = runner.invoke(app, [*args, "--workers", "2", "--out", str(tmp_path / "local")])
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address="127.0.0.1:0") as cluster:
        remote = runner.invoke(app, [*args, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")])
    assert local.exit_code == remote.exit_code == 1, remote.output
    summary = (tmp_path / "local" / "summary.csv").read_bytes()
    assert summary == (tmp_path / "dask" / "summary.csv").read_bytes()
    assert summary.count(b",passed,") == 3 and summary.count(b",failed,") == 1
    plans = sorted(p.relative_to(tmp_path / "local") for p in (tmp_path / "local").glob("*/plan.csv"))
    assert len(plans) == 4
    for rel in plans:
        assert (tmp_path / "local" / rel).read_bytes() == (tmp_path / "dask" / rel).read_bytes(), rel


def test_scheduler_without_workers_exits_2(tmp_path: Path) -> None:
    """A reachable scheduler with no worker is bad usage (exit 2, one line), not a batch that hangs."""
    distributed = pytest.importorskip("distributed", reason="the cluster extra (dask[distributed]) is not installed")
    task = write_task(tmp_path, "ok")
    with distributed.LocalCluster(host="127.0.0.1", n_workers=0, processes=True,
                                  dashboard_address="127.0.0.1:0") as cluster:
        result = CliRunner().invoke(app, ["batch", str(task), "--command", "plan", "--scheduler",
                                          cluster.scheduler_address, "--scheduler-timeout", "1",
                                          "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "has no workers" in lines[0], result.stderr
