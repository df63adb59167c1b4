"""`suture robust`: drawn truths, the trial physics against `suture plan`, the statistics, files and exit codes."""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from batch_tasks import small_task
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.robust.stats import wilson_interval
from suturecli.robust.truths import draw_truth, trial_seed
from suturecli.spec.task_file import load_task
from suturecli.spec.uncertainty import Uncertainty, drawn_keys
from suturecli.workflows.robust_job import PLAN_COMMAND, execute_robust

TRIALS = 24  # in-process kinematic trials per sigma: one plan, then one forward-kinematics pass each


def write_task(folder: Path, name: str, **sections: Any) -> Path:
    data = {**copy.deepcopy(small_task()), "name": name}
    for key, value in sections.items():  # a section given merges into the small task's own
        data[key] = {**data.get(key, {}), **value}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def task_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_task(tmp_path_factory.mktemp("robust"), "robust-small")


def kinematic_trials(path: Path, u: Uncertainty, seed: int = 7) -> list[dict[str, Any]]:
    """TRIALS trials of `--command plan` in this process (what a worker runs for each job)."""
    return [execute_robust(path, PLAN_COMMAND, draw_truth(u, trial_seed(seed, k))) for k in range(TRIALS)]


def test_draws_are_reproducible_and_scaled_by_their_sigma() -> None:
    """Same seed, same truth; a sigma only scales its own values; trial seeds differ per trial."""
    u = Uncertainty(trocar_sigma_m=[1e-3, 2e-3, 0.0], servo_zero_sigma_rad=0.01)
    a, b = draw_truth(u, 11), draw_truth(u, 11)
    assert a == b and list(a) == drawn_keys()
    v = draw_truth(u.model_copy(update={"trocar_sigma_m": [2e-3, 4e-3, 0.0]}), 11)
    assert v["trocar_dx_m"] == pytest.approx(2 * a["trocar_dx_m"]) and v["trocar_dz_m"] == 0.0
    assert v["servo_zero_q7_rad"] == a["servo_zero_q7_rad"]
    assert len({trial_seed(0, k) for k in range(1000)}) == 1000
    big = np.array([draw_truth(u, trial_seed(3, k))["trocar_dy_m"] for k in range(2000)])
    assert np.std(big) == pytest.approx(2e-3, rel=0.1)  # 2000 draws: the SD within ~3 %


def test_wilson_interval_matches_the_textbook_case() -> None:
    """Wilson 95 %: 0 of 10 -> [0, 0.2775]; 10 of 10 -> [0.7225, 1]; the interval holds p."""
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.27753, abs=1e-4)
    low, high = wilson_interval(10, 10)
    assert low == pytest.approx(0.72247, abs=1e-4) and high == 1.0
    low, high = wilson_interval(37, 50)
    assert low < 37 / 50 < high


def test_zero_uncertainty_is_the_nominal_plan_in_every_trial(task_path: Path) -> None:
    """With every sigma 0 each trial's errors are `suture plan`'s own (the truth is the task as written)."""
    from suturecli.workflows.plan_job import plan_summary
    from suturecli.workflows.robust_job import believed_plan

    plan, kin, _ = believed_plan(task_path)
    nominal = plan_summary(plan, kin).summary
    for trial in kinematic_trials(task_path, Uncertainty())[:4]:
        assert trial["ok"]
        for key in ("tip_error_max_m", "rcm_error_max_m", "entry_error_m", "exit_error_m", "bite_depth_m"):
            assert trial[key] == nominal[key], key


@pytest.mark.parametrize("sigma", [2e-4, 1e-3])
def test_trocar_sigma_gives_a_median_rcm_error_of_that_order(task_path: Path, sigma: float) -> None:
    """The shaft pivots about the planned trocar, so the true trocar's offset across the shaft is the port's
    error: its largest value over the motion has a median between 0.5 s and 3 s."""
    trials = kinematic_trials(task_path, Uncertainty(trocar_sigma_m=sigma))
    median = float(np.median([t["rcm_error_max_m"] for t in trials]))
    assert 0.5 * sigma <= median <= 3.0 * sigma


def test_success_falls_as_sigma_grows(task_path: Path) -> None:
    """The same draws scaled up: the success fraction never rises, and 2 mm fails far more often than 0.1 mm."""
    rates = []
    for sigma in (1e-4, 5e-4, 2e-3):
        trials = kinematic_trials(task_path, Uncertainty(trocar_sigma_m=sigma, tip_offset_sigma_m=sigma / 2))
        rates.append(np.mean([t["ok"] for t in trials]))
    assert rates[0] >= rates[1] >= rates[2]
    assert rates[0] == 1.0 and rates[2] <= 0.25


def test_servo_zero_error_moves_the_tip_not_the_port(task_path: Path) -> None:
    """A wrist zero error turns the needle about the wrist: the tip, a jaw and needle away from it, moves by about angle x lever, far
    more than the shaft at the port (the bent wrist only passes the trocar on the way in and out)."""
    trials = kinematic_trials(task_path, Uncertainty(servo_zero_sigma_rad=0.01))[:6]
    assert np.median([t["tip_error_max_m"] for t in trials]) > 1e-4
    assert all(t["rcm_error_max_m"] < t["tip_error_max_m"] for t in trials)


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_files_exit_codes_and_determinism(tmp_path: Path) -> None:
    """`suture robust --command plan` on 2 workers: robust.csv and summary.json (timings aside) are the same bytes
    for the same seed; 8 successes of 8 cannot show 0.95 (exit 1), min_success 0.5 can (exit 0)."""
    path = write_task(tmp_path, "rb", uncertainty={"trocar_sigma_m": 1e-5},
                      acceptance={"min_success": 0.5})
    strict = write_task(tmp_path, "rb-strict", uncertainty={"trocar_sigma_m": 1e-5})
    runner = CliRunner()
    args = ["--command", "plan", "--trials", "8", "--seed", "3", "--workers", "2"]
    one = runner.invoke(app, ["robust", str(path), *args, "--out", str(tmp_path / "a")])
    two = runner.invoke(app, ["robust", str(path), *args, "--out", str(tmp_path / "b")])
    assert one.exit_code == two.exit_code == 0, one.output
    assert (tmp_path / "a" / "robust.csv").read_bytes() == (tmp_path / "b" / "robust.csv").read_bytes()
    sa, sb = (json.loads((tmp_path / d / "summary.json").read_text()) for d in "ab")
    for s in (sa, sb):
        s.pop("wall_s"), s.pop("trial_s_mean")
    assert sa == sb
    rows = read_rows(tmp_path / "a" / "robust.csv")
    assert [int(r["trial"]) for r in rows] == list(range(8)) and all(r["success"] == "1" for r in rows)
    assert sa["successes"] == 8 and sa["success_ci95"] == list(wilson_interval(8, 8))
    assert sa["sensitivity"][0]["value"].startswith("trocar_d")
    assert (tmp_path / "a" / "robust.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    low = runner.invoke(app, ["robust", str(strict), *args, "--out", str(tmp_path / "c")])
    assert low.exit_code == 1 and "acceptance.min_success" in low.output


@pytest.mark.parametrize("extra, needle", [
    (["--trials", "0"], "--trials"),
    (["--command", "run"], "--command"),
    (["--calibration", "/nonexistent/cal.json"], "--calibration"),
])
def test_bad_input_exits_2_with_one_line(tmp_path: Path, extra: list[str], needle: str) -> None:
    result = CliRunner().invoke(app, ["robust", "single-stitch", *extra, "--out", str(tmp_path)])
    assert result.exit_code == 2 and needle in result.output and "Traceback" not in result.output


def test_bad_uncertainty_key_names_the_field(tmp_path: Path) -> None:
    path = write_task(tmp_path, "bad", uncertainty={"trocar_sigma_m": [1e-3, 1e-3]})
    result = CliRunner().invoke(app, ["robust", str(path), "--command", "plan", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "uncertainty.trocar_sigma_m" in result.output
    assert load_task(write_task(tmp_path, "ok", uncertainty={"trocar_sigma_m": [1e-3, 0, 0]}))


def test_zero_uncertainty_sim_trial_is_the_nominal_sim(tmp_path: Path) -> None:
    """`--command sim` with every sigma 0: each trial's figures are `suture sim`'s own, to the bit (same plant,
    same plan, measured at the task's trocar). 500 Hz keeps it quick and the computed-torque loop stable."""
    from suturecli.workflows.robust_job import SIM_COMMAND
    from suturecli.workflows.sim_job import execute_sim

    path = write_task(tmp_path, "rsim", sim={"rate_hz": 500})
    nominal = execute_sim(path, tmp_path / "sim", figures=False)
    for k in range(2):
        truth = {**draw_truth(Uncertainty(), trial_seed(1, k)), "seed": trial_seed(1, k)}
        trial = execute_robust(path, SIM_COMMAND, truth)
        for key in ("tip_error_max_m", "rcm_error_max_m", "entry_error_m", "exit_error_m", "bite_depth_m",
                    "needle_force_max_n", "tissue_swept_area_m2"):
            assert trial[key] == nominal[key], key
        assert nominal["needle_force_max_n"] > 0.1  # the tissue model is on: the comparison covers the forces


def test_dask_cluster_gives_the_same_bytes_as_the_local_pool(tmp_path: Path) -> None:
    """Scheduler + 2 workers on 127.0.0.1: robust.csv is byte for byte the local pool's, summary.json too
    (timings aside)."""
    distributed = pytest.importorskip("distributed", reason="the cluster extra (dask[distributed]) is not installed")
    path = write_task(tmp_path, "rbd", uncertainty={"trocar_sigma_m": 3e-4, "servo_zero_sigma_rad": 0.003})
    args = ["robust", str(path), "--command", "plan", "--trials", "6", "--seed", "9"]
    runner = CliRunner()
    local = runner.invoke(app, [*args, "--workers", "2", "--out", str(tmp_path / "local")])
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address="127.0.0.1:0") as cluster:
        remote = runner.invoke(app, [*args, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")])
    assert local.exit_code == remote.exit_code == 1, remote.output
    assert (tmp_path / "local" / "robust.csv").read_bytes() == (tmp_path / "dask" / "robust.csv").read_bytes()
    sl, sd = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("local", "dask"))
    for s in (sl, sd):
        s.pop("wall_s"), s.pop("trial_s_mean")
    assert sl == sd and sl["trials"] == 6
