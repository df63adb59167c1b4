"""`suture ports`: the candidate grid, the map against `suture plan`, local against Dask, and bad input."""

from __future__ import annotations

import csv
import json
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.files.yaml_edit import set_number_list
from suturecli.ports.grid import MAX_CANDIDATES, candidate_grid, check_grid, wall_basis
from suturecli.ports.port_files import CSV_COLUMNS
from suturecli.spec.resources import default_task_path, robots_dir
from suturecli.spec.task_file import load_task

STEP = "0.04"  # a coarse grid (13 candidates within 0.08 m) keeps this file quick
FIXED_COLUMNS = ["x_m", "y_m", "z_m", "feasible", "reason", "joint_limit_margin_min_rad", "manipulability_min",
                 "wrist_margin_min_rad", "insertion_depth_max_m"]


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def local_map(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    """`suture ports single-stitch --step-m 0.04` on two local workers."""
    out = tmp_path_factory.mktemp("ports") / "local"
    result = CliRunner().invoke(app, ["ports", "single-stitch", "--step-m", STEP, "--workers", "2", "--out", str(out),
                                      "--write-best"])
    return result, out


def test_grid_is_centred_on_the_task_trocar_on_the_wall() -> None:
    """The grid holds the task's trocar exactly at its centre; every candidate lies on the wall within the radius."""
    task = load_task(default_task_path()).task
    basis = wall_basis(task.trocar, np.array([0.3, 0.0, 1.0]))  # a tilted wall, not the base axes
    grid = candidate_grid(basis, 0.08, 0.01)
    assert len(grid) == check_grid(0.08, 0.01) == 197  # the points of the 17 x 17 square within 80 mm
    centre = [c for c in grid if c.i == 0 and c.j == 0]
    assert len(centre) == 1 and centre[0].point_m == tuple(task.trocar)
    pts = np.array([c.point_m for c in grid])
    rel = pts - np.asarray(task.trocar)
    np.testing.assert_allclose(rel @ basis.n, 0.0, atol=1e-11)
    assert np.linalg.norm(rel, axis=1).max() <= 0.08 + 1e-11
    np.testing.assert_allclose(basis.project(pts), [[c.u_m, c.v_m] for c in grid], atol=1e-11)
    assert [(c.j, c.i) for c in grid] == sorted((c.j, c.i) for c in grid)


def test_default_task_map_has_both_feasible_and_infeasible_ports(local_map: tuple[Any, Path]) -> None:
    """single-stitch: exit 0, its own trocar feasible, and the map holds feasible and infeasible cells."""
    result, out = local_map
    assert result.exit_code == 0, result.output
    with (out / "ports.csv").open(encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    assert header[:9] == FIXED_COLUMNS and header == list(CSV_COLUMNS)
    rows = read_rows(out / "ports.csv")
    own = [r for r in rows if (float(r["u_m"]), float(r["v_m"])) == (0.0, 0.0)]
    assert len(own) == 1 and own[0]["feasible"] == "1"
    assert [float(own[0][k]) for k in ("x_m", "y_m", "z_m")] == [0.7, 0.0, 0.17]
    assert {r["feasible"] for r in rows} == {"0", "1"}
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["candidates"] == len(rows) == 13
    assert summary["feasible"] == sum(r["feasible"] == "1" for r in rows)
    assert summary["task_trocar_feasible"] is True and summary["task_trocar_m"] == [0.7, 0.0, 0.17]
    assert sum(summary["reasons"].values()) == summary["infeasible"] == len(rows) - summary["feasible"]
    assert (out / "ports.png").stat().st_size > 10_000


def test_feasible_rows_carry_sensible_margins_and_the_best_has_the_top_score(local_map: tuple[Any, Path]) -> None:
    """Feasible rows: positive margins, the all-joint margin never above the wrist's, the insertion past
    acceptance.min_insertion_m, p above zero; infeasible rows name a reason; the best port has the top score."""
    _, out = local_map
    rows = read_rows(out / "ports.csv")
    for r in rows:
        if r["feasible"] == "1":
            assert r["reason"] == ""
            jl, wr = float(r["joint_limit_margin_min_rad"]), float(r["wrist_margin_min_rad"])
            assert 0.0 < jl <= wr
            assert float(r["insertion_depth_max_m"]) >= 0.03
            assert float(r["manipulability_min"]) > 0.0 and float(r["score"]) <= 1.0
        else:
            assert r["reason"] and r["message"] and r["manipulability_min"] == ""
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    feasible = [r for r in rows if r["feasible"] == "1"]
    top = max(feasible, key=lambda r: float(r["score"]))
    assert summary["best_trocar_m"] == [float(top[k]) for k in ("x_m", "y_m", "z_m")]
    assert summary["best"]["score"] == float(top["score"])


def test_ports_agree_with_suture_plan(local_map: tuple[Any, Path], tmp_path: Path) -> None:
    """Candidates picked at random (seed 14): `suture plan` with that trocar exits 0 exactly when the map says
    feasible, and a feasible port's margins are the plan's summary figures."""
    _, out = local_map
    rows = read_rows(out / "ports.csv")
    rng = random.Random(14)
    picks = rng.sample([r for r in rows if r["feasible"] == "1"], 2) + rng.sample([r for r in rows if r["feasible"] == "0"], 2)
    text = default_task_path().read_text(encoding="utf-8")
    runner = CliRunner()
    for k, r in enumerate(picks):
        trocar = [float(r[c]) for c in ("x_m", "y_m", "z_m")]
        task = tmp_path / f"candidate-{k}.yaml"
        task.write_text(set_number_list(text, str(task), ("trocar",), trocar), encoding="utf-8")
        res = runner.invoke(app, ["plan", str(task), "--no-figures", "--out", str(tmp_path / f"plan-{k}")])
        assert (res.exit_code == 0) == (r["feasible"] == "1"), (trocar, r["reason"], res.output)
        if r["feasible"] == "1":
            plan = json.loads((tmp_path / f"plan-{k}" / "summary.json").read_text(encoding="utf-8"))
            for key in ("joint_limit_margin_min_rad", "insertion_depth_max_m"):
                assert float(r[key]) == plan[key], key


def test_write_best_keeps_the_task_but_its_trocar(local_map: tuple[Any, Path]) -> None:
    """--write-best: a copy of the task, comments kept, with `trocar` the best port; the output says where."""
    result, out = local_map
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    (written,) = out.glob("*-best-port.yaml")
    assert str(written.name) in result.output
    original, copy = default_task_path().read_text(encoding="utf-8"), written.read_text(encoding="utf-8")
    assert yaml.safe_load(copy)["trocar"] == summary["best_trocar_m"]
    assert [ln for ln in original.splitlines() if not ln.startswith("trocar:")] == \
        [ln for ln in copy.splitlines() if not ln.startswith("trocar:")]
    assert list(load_task(written).task.trocar) == summary["best_trocar_m"]


def test_dask_cluster_gives_the_same_map(local_map: tuple[Any, Path], tmp_path: Path) -> None:
    """Scheduler + 2 workers on 127.0.0.1: ports.csv equal to the local pool's, byte for byte."""
    distributed = pytest.importorskip("distributed", reason="the cluster extra (dask[distributed]) is not installed")
    _, local = local_map
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address="127.0.0.1:0") as cluster:
        remote = CliRunner().invoke(app, ["ports", "single-stitch", "--step-m", STEP, "--scheduler",
                                          cluster.scheduler_address, "--out", str(tmp_path / "dask")])
    assert remote.exit_code == 0, remote.output
    assert (tmp_path / "dask" / "ports.csv").read_bytes() == (local / "ports.csv").read_bytes()
    assert "Dask cluster" in json.loads((tmp_path / "dask" / "summary.json").read_text(encoding="utf-8"))["where"]


def test_no_feasible_port_exits_1(tmp_path: Path) -> None:
    """A stitch whose every candidate trocar is beyond the arm's reach: exit 1, the map and summary written."""
    data = yaml.safe_load(default_task_path().read_text(encoding="utf-8"))
    data.update(trocar=[1.45, 0.0, 0.17], tissue={"normal": [0.0, 0.0, 1.0], "point": [1.55, 0.0, 0.05]},
                stitches=[{"entry": [1.55, 0.009, 0.05], "exit": [1.55, -0.009, 0.05]}])
    task = tmp_path / "far.yaml"
    task.write_text(yaml.safe_dump(data), encoding="utf-8")
    res = CliRunner().invoke(app, ["ports", str(task), "--radius-m", "0.02", "--step-m", "0.02", "--workers", "1",
                                   "--out", str(tmp_path / "out")])
    assert res.exit_code == 1, res.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert summary["feasible"] == 0 and summary["best_trocar_m"] is None and summary["reasons"] == {"reach": 5}
    assert (tmp_path / "out" / "ports.png").exists()


@pytest.mark.parametrize(("args", "option"), [
    (["--step-m", "0"], "--step-m"),
    (["--step-m", "-0.01"], "--step-m"),
    (["--radius-m", "0"], "--radius-m"),
    (["--radius-m", "0.01", "--step-m", "0.02"], "--step-m"),
    (["--radius-m", "0.08", "--step-m", "0.0005"], "--step-m"),  # ~80 000 candidates
    (["--workers", "0"], "--workers"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers"),
    (["--scheduler", "127.0.0.1"], "--scheduler"),
])
def test_bad_options_exit_2_with_one_line(args: list[str], option: str, tmp_path: Path) -> None:
    """A bad option exits 2 with one line naming it, no traceback, nothing written."""
    res = CliRunner().invoke(app, ["ports", "single-stitch", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and option in lines[0], res.stderr
    assert "Traceback" not in res.output and not (tmp_path / "o").exists()


def test_candidate_limit_is_counted_within_the_radius() -> None:
    """The candidate limit counts the points within the radius, not the bounding square."""
    assert check_grid(0.5, 0.0089) <= MAX_CANDIDATES < (2 * 56 + 1) ** 2


def test_write_best_points_a_relative_robot_at_the_same_file(tmp_path: Path) -> None:
    """A task naming its robot by a relative path: the copy in DIR names the same robot file and validates."""
    (tmp_path / "robots").mkdir()
    for name in ("tm5-700-lnd.yaml", "tm5_700_lnd.urdf"):
        (tmp_path / "robots" / name).write_bytes((robots_dir() / name).read_bytes())
    text = default_task_path().read_text(encoding="utf-8").replace("robot: tm5-700-lnd", "robot: robots/tm5-700-lnd.yaml")
    task = tmp_path / "rel.yaml"
    task.write_text(text, encoding="utf-8")
    res = CliRunner().invoke(app, ["ports", str(task), "--radius-m", "0.04", "--step-m", "0.04", "--workers", "1",
                                   "--out", str(tmp_path / "out"), "--write-best"])
    assert res.exit_code == 0, res.output
    copy = tmp_path / "out" / "rel-best-port.yaml"
    assert yaml.safe_load(copy.read_text(encoding="utf-8"))["robot"] == str((tmp_path / "robots" / "tm5-700-lnd.yaml").resolve())
    assert CliRunner().invoke(app, ["check", str(copy)]).exit_code == 0


def test_missing_task_exits_2_with_one_line(tmp_path: Path) -> None:
    """A task file that does not exist: exit 2, one line naming it, before any worker starts."""
    res = CliRunner().invoke(app, ["ports", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "nope.yaml" in lines[0] and "Traceback" not in res.output
