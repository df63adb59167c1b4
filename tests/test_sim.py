"""`suture sim` end to end on a short task: accuracy, eq. 18, saturation, determinism, divergence, exit codes."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from sim_tasks import write_short_task
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.errors import DivergenceError
from suturecli.sim.computed_torque import error_matrix
from suturecli.workflows.sim_job import execute_sim

runner = CliRunner()
DT = 1e-3


def _write_task(tmp_path, name: str = "short", sim: dict | None = None, duration_s: float = 2.0) -> str:
    """The default throw, coarse and (by default) fast: 40 waypoints in 2 s, short holds."""
    return write_short_task(tmp_path, name, sim, duration_s)


def _csv(path):
    """Header and the numeric columns (all but the last, `phase`)."""
    with open(path) as fh:
        header = next(csv.reader(fh))
    return header, np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(len(header) - 1))


@pytest.fixture(scope="module")
def short_task(tmp_path_factory):
    return _write_task(tmp_path_factory.mktemp("task"))


def test_task_control_nominal_tracks_within_5e_5(short_task, tmp_path):
    """Online RCM control on the nominal plant keeps tip and RCM error within 5e-5 m; files and keys."""
    summary = execute_sim(short_task, tmp_path, figures=False)
    assert summary["ok"] is True, summary["failures"]
    assert summary["tip_error_max_m"] <= 5e-5 and summary["rcm_error_max_m"] <= 5e-5
    assert summary["torque_saturation_fraction"] == 0.0 and summary["completed"] is True
    assert summary["plan_torque_demand_ratio"] < 1.0
    for key in ("realtime_factor", "sim_time_s", "wall_time_s", "torque_saturation_fraction", "tip_error_max_m",
                "entry_error_m", "bite_depth_m", "joint_limit_margin_min_rad", "pipeline_time_s"):
        assert key in summary
    header, data = _csv(tmp_path / "sim.csv")
    assert header[:2] == ["t_s", "q1"] and "tau8" in header and header[-9:] == [
        "tip_error_m", "rcm_error_m", "needle_fx_N", "needle_fy_N", "needle_fz_N", "needle_force_N", "needle_torque_Nm",
        "in_body", "phase"]
    moving = data[:, 0] >= 0.0
    tip_err, rcm_err, in_body = (data[:, header.index(c)] for c in ("tip_error_m", "rcm_error_m", "in_body"))
    np.testing.assert_allclose(tip_err[moving].max(), summary["tip_error_max_m"], rtol=1e-9)
    np.testing.assert_allclose(rcm_err[moving & (in_body == 1)].max(), summary["rcm_error_max_m"], rtol=1e-9)
    assert json.loads((tmp_path / "summary.json").read_text())["ok"] is True


def test_joint_control_tracks_the_plan(short_task, tmp_path):
    """Joint-space computed torque on the planned trajectory stays within 5e-5 m too."""
    summary = execute_sim(short_task, tmp_path, control="joint", figures=False)
    assert summary["control"] == "joint" and summary["ok"] is True
    assert summary["tip_error_max_m"] <= 5e-5


def test_perfect_model_error_decays_as_eq_18(tmp_path):
    """With the nominal plant an initial offset decays exactly as the sampled e'' + Kd e' + Kp e = 0 predicts."""
    offset = [0.01, -0.008, 0.006, 0.01, -0.01, 0.02, 0.01, -0.01]
    path = _write_task(tmp_path, sim={"lead_in_s": 0.4, "control": "joint", "kp": 900.0, "kd": 60.0,
                                      "plant": {"start_offset_rad": offset}})
    execute_sim(path, tmp_path, figures=False)
    _, data = _csv(tmp_path / "sim.csv")
    lead = data[:, 0] < 0.0
    q, q_d = data[lead, 1:9], data[lead, 17:25]
    e_sim = q_d - q
    A = error_matrix(900.0, 60.0, DT)
    state = np.stack([-np.asarray(offset), np.zeros(8)])  # (e, e_dot) at t = -lead_in
    e_pred = []
    for _ in range(len(e_sim)):
        e_pred.append(state[0].copy())
        state = A @ state
    e_pred = np.array(e_pred)
    scale = np.abs(offset)
    assert np.abs(e_sim - e_pred).max(axis=0).max() < 1e-6 * scale.max()
    # and the continuous solution of eq. 18 (critically damped, wn = 30 rad/s) to within the O(dt) of sampling
    tau = np.arange(len(e_sim))[:, None] * DT
    e_cont = -np.asarray(offset) * (1.0 + 30.0 * tau) * np.exp(-30.0 * tau)
    assert np.abs(e_sim - e_cont).max(axis=0).max() < 0.03 * scale.max()
    assert np.abs(e_sim[-1]).max() < 1e-3 * scale.max()


def test_torque_limited_run_reports_saturation(tmp_path):
    """A start 0.05 rad off on the wrist asks Kp e = 500 rad/s^2, over its 0.2 N m: clipped and reported."""
    path = _write_task(tmp_path, sim={"control": "joint", "lead_in_s": 0.3,
                                      "plant": {"start_offset_rad": [0, 0, 0, 0, 0, 0, 0, -0.05]}})
    summary = execute_sim(path, tmp_path, figures=False)
    assert summary["torque_saturation_fraction"] > 0.0
    assert summary["torque_saturation_joints"] == ["wrist_yaw"]
    header, data = _csv(tmp_path / "sim.csv")
    tau8 = data[:, header.index("tau8")]
    assert np.abs(tau8).max() == pytest.approx(0.20, rel=1e-12)


def test_same_seed_gives_identical_csv(short_task, tmp_path):
    """Two noisy runs with the same seed write byte-identical sim.csv; another seed does not."""
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        execute_sim(short_task, tmp_path / name, sensor_noise=1e-5, seed=seed, figures=False)
    a, b, c = ((tmp_path / n / "sim.csv").read_bytes() for n in "abc")
    assert a == b
    assert a != c


def test_mismatched_plant_stays_within_5e_4(tmp_path):
    """Masses x1.2, 0.5 N m s/rad on the arm joints, 1e-5 rad noise (nominal model in the controller): <= 5e-4 m."""
    path = _write_task(tmp_path, name="slow", duration_s=6.0)  # the default speeds: damping torque grows with them
    summary = execute_sim(path, tmp_path, mass_scale=1.2, joint_damping=[0.5] * 6 + [0.005] * 2,
                          sensor_noise=1e-5, lead_in_s=0.5, figures=False)
    assert summary["tip_error_max_m"] <= 5e-4 and summary["rcm_error_max_m"] <= 5e-4
    assert summary["torque_saturation_fraction"] == 0.0


def test_wrist_damping_beyond_its_torque_saturates(short_task, tmp_path):
    """0.5 N m s/rad on the wrist needs 0.5 x its planned speed, more than its 0.20 N m: reported as saturation."""
    summary = execute_sim(short_task, tmp_path, joint_damping=0.5, figures=False)
    assert "wrist_yaw" in summary["torque_saturation_joints"]
    assert summary["plan_torque_demand_ratio"] > 1.0 and summary["plan_torque_demand_joint"] == "wrist_yaw"


def test_divergence_stops_keeps_the_csv_and_names_the_joint(tmp_path):
    """A 6 kg payload makes the wrist fall: exit 1 at once, saying when and which joint; the CSV is kept."""
    path = _write_task(tmp_path, sim={"plant": {"payload_kg": 6.0}})
    out = tmp_path / "out"
    result = runner.invoke(app, ["sim", path, "--out", str(out), "--no-figures"])
    assert result.exit_code == 1
    line = result.stderr.strip()
    assert line.count("\n") == 0 and "diverged at t = " in line
    assert "wrist_pitch" in line or "wrist_yaw" in line
    header, data = _csv(out / "sim.csv")
    t_stop = float(line.split("t = ")[1].split(" s")[0])
    assert data[-1, 0] == pytest.approx(t_stop, abs=1e-9)
    assert data[-1, 0] < 2.0  # stopped long before the end
    q = data[:, header.index("q7") : header.index("q8") + 1]
    qd = data[:, header.index("qd7") : header.index("qd8") + 1]
    bad = (np.abs(q) > np.radians(80.0)) | (np.abs(qd) > 2.0 * 3.0)  # position limit, 2 x speed limit
    assert not bad[:-1].any() and bad[-1].any()  # the last row kept is the first bad one
    assert json.loads((out / "summary.json").read_text())["completed"] is False
    with pytest.raises(DivergenceError):
        execute_sim(path, tmp_path / "lib", figures=False)


def test_cli_nominal_exit_0_and_figures(short_task, tmp_path):
    """suture sim TASK --headless exits 0 and writes the CSV, summary and four PNGs."""
    result = runner.invoke(app, ["sim", short_task, "--headless", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "real-time factor" in result.stdout
    for name in ("sim_errors.png", "sim_tracking.png", "sim_torques.png", "sim_snapshot.png"):
        png = (tmp_path / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    page = (tmp_path / "view.html").read_text()  # the replay beside the figures: achieved path, needle force
    assert '"kind":"sim"' in page and "needle force [N]" in page and '"achieved_tip":[[' in page


def test_cli_outside_acceptance_exits_1(tmp_path):
    """A sim acceptance limit below what the run reaches exits 1, naming the figure."""
    path = _write_task(tmp_path, sim={"acceptance": {"tip_error_m": 1e-12}})
    result = runner.invoke(app, ["sim", path, "--out", str(tmp_path / "o"), "--no-figures"])
    assert result.exit_code == 1
    assert "tip error" in result.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--kp", "-1"], "--kp: must be > 0"),
        (["--kd", "5000"], "--kd: 5000 on joint_6 makes the computed-torque loop unstable"),
        (["--kp", "5e6"], "--kp: 5e+06"),
        (["--joint-damping", "5"], "sim.rate_hz: 1000 Hz cannot support --joint-damping"),
        (["--control", "cartesian"], "--control: Input should be 'task' or 'joint'"),
        (["--mass-scale", "0"], "--mass-scale:"),
        (["--rate", "50"], "--rate:"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(short_task, tmp_path, args, message):
    """Unstable gains, a rate the loop cannot hold and malformed values exit 2 before running, one line naming
    the option that set them."""
    out = tmp_path / "out"
    result = runner.invoke(app, ["sim", short_task, "--out", str(out), *args])
    assert result.exit_code == 2, result.output
    assert result.stderr.count("\n") == 1 and message in result.stderr
    assert not (out / "sim.csv").exists()


def test_cli_missing_task_exits_2(tmp_path):
    """A task file that does not exist is bad input (exit 2)."""
    result = runner.invoke(app, ["sim", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2
