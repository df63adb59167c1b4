"""`suture calibrate trocar|tip|wrist` through the CLI: JSON, write-back, exit codes, one-line errors."""

from __future__ import annotations

import datetime
import json
import math
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from suturecli.calibration import synthetic as syn
from suturecli.cli import app
from suturecli.model.robot import load_robot
from suturecli.spec.resources import default_task_path, robots_dir

runner = CliRunner()
TRUE_TIP = [0.0004, -0.0003, 0.0108]


@pytest.fixture(scope="module")
def trocar_csv(tmp_path_factory, robot):
    """12 noisy URDF poses with the shaft through syn.TROCAR_M, as a CSV file."""
    from suturecli.model.kinematics import Kinematics

    rng = np.random.default_rng(7)
    q = syn.trocar_joint_sets(Kinematics(robot), np.array(syn.TROCAR_M), syn.default_axis(), 12, 20.0, rng)
    path = tmp_path_factory.mktemp("trocar") / "poses.csv"
    syn.write_joint_csv(str(path), syn.add_joint_noise(q, math.radians(0.01), rng))
    return path


@pytest.fixture(scope="module")
def pivot_csv(tmp_path_factory):
    """12 noisy pivot poses of a tool whose tip offset is TRUE_TIP, as a CSV file."""
    from suturecli.model.kinematics import Kinematics

    folder = tmp_path_factory.mktemp("pivot")
    kin = Kinematics(load_robot(str(syn.robot_with_tip_offset(folder, TRUE_TIP))))
    rng = np.random.default_rng(8)
    q = syn.pivot_joint_sets(kin, np.array(syn.PIVOT_M), syn.default_axis(), 12, 15.0, rng)
    path = folder / "pivot.csv"
    syn.write_joint_csv(str(path), syn.add_joint_noise(q, math.radians(0.01), rng))
    return path


@pytest.fixture()
def robot_copy(tmp_path):
    """A writable copy of the bundled robot YAML and its URDF."""
    for name in ("tm5-700-lnd.yaml", "tm5_700_lnd.urdf"):
        shutil.copy(robots_dir() / name, tmp_path / name)
    return tmp_path / "tm5-700-lnd.yaml"


def _run(*args: str):
    return runner.invoke(app, ["calibrate", *args])


def _error_line(result) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    return lines[0]


def test_every_calibrate_command_has_help_with_an_example():
    """trocar, tip and wrist each document themselves with an example."""
    for cmd in ("trocar", "tip", "wrist"):
        result = _run(cmd, "--help")
        assert result.exit_code == 0 and "Example: suture calibrate" in result.stdout


def test_trocar_json_reports_the_point_and_rms(trocar_csv):
    """--json prints one JSON object whose trocar_m is within 0.3 mm of the truth, with rms_m."""
    result = _run("trocar", "--poses", str(trocar_csv), "--json")
    assert result.exit_code == 0, result.stderr
    s = json.loads(result.stdout)
    assert np.linalg.norm(np.array(s["trocar_m"]) - np.array(syn.TROCAR_M)) < 0.3e-3
    assert 0.0 < s["rms_m"] < 0.5e-3 and s["n_poses"] == 12 and s["written"] is None


def test_trocar_text_reports_constraint_figures(trocar_csv):
    """The text report shows the point, RMS and worst distance, spread, eigenvalues and 1-sigma."""
    result = _run("trocar", "--poses", str(trocar_csv))
    assert result.exit_code == 0
    for word in ("trocar", "line distance RMS", "worst", "span", "eigenvalues", "condition", "1-sigma"):
        assert word in result.stdout


def test_trocar_write_changes_only_the_trocar_line(trocar_csv, tmp_path):
    """--write TASK rewrites the trocar values and nothing else; the task still validates."""
    from suturecli.spec.task_file import load_task

    task = tmp_path / "task.yaml"
    # the synthetic trocar lies 0.2 m from the default task's stitch: a body wide enough to hold both
    task.write_text(default_task_path().read_text() + "body: {radius_m: 0.3}\n")
    before = task.read_text()
    result = _run("trocar", "--poses", str(trocar_csv), "--write", str(task), "--json")
    assert result.exit_code == 0, result.stderr
    after = task.read_text()
    changed = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(before.splitlines()) == len(after.splitlines()) and len(changed) == 1
    assert changed[0][0].startswith("trocar: ") and changed[0][1].startswith("trocar: ")
    s = json.loads(result.stdout)
    assert s["written"] == str(task)
    assert np.allclose(load_task(task).task.trocar, s["trocar_m"], atol=1e-6)


def test_trocar_failing_a_sanity_bound_is_shown_but_not_written(trocar_csv, tmp_path):
    """RMS above --max-rms-mm: exit 1, the result is printed, the task file is unchanged."""
    task = tmp_path / "task.yaml"
    shutil.copy(default_task_path(), task)
    before = task.read_text()
    result = _run("trocar", "--poses", str(trocar_csv), "--write", str(task), "--max-rms-mm", "0.01")
    assert result.exit_code == 1
    assert "line distance RMS" in result.stdout
    assert "not updated: RMS line distance" in _error_line(result)
    assert task.read_text() == before


def test_trocar_identical_poses_exit_2_saying_what_to_do(tmp_path):
    """Twelve identical rows are refused with exit 2 and one line asking to move the arm."""
    path = tmp_path / "same.csv"
    path.write_text("q1,q2,q3,q4,q5,q6\n" + "0.1,-0.5,1.2,0.2,0.4,0\n" * 12)
    result = _run("trocar", "--poses", str(path))
    assert result.exit_code == 2
    assert "only 1 distinct pose(s) among 12" in _error_line(result)


def test_trocar_parallel_poses_exit_2_with_the_spread_needed(kin, tmp_path):
    """Poses within a 1 deg cone are refused with exit 2 and the spread to reach."""
    rng = np.random.default_rng(3)
    q = syn.trocar_joint_sets(kin, np.array(syn.TROCAR_M), syn.default_axis(), 8, 0.5, rng)
    path = tmp_path / "parallel.csv"
    syn.write_joint_csv(str(path), q)
    result = _run("trocar", "--poses", str(path))
    assert result.exit_code == 2
    assert "spread the shaft directions by at least 5 deg" in _error_line(result)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("q1,q2,q3,q5,q6\n0,0,0,0,0\n", "missing column q4 or q4_deg"),
        ("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n0,0,x,0,0,0\n", "row 2 (line 3), column q3: 'x' is not a number"),
        ("q1,q2,q3,q4,q5,q6\n0,0,0,nan,0,0\n", "row 1 (line 2), column q4: nan is not a finite number"),
        ("q1,q2,q3,q4,q5,q6\n0.1,-0.5,1.2,0.2,0.4,0\n", "1 pose(s) recorded; the trocar needs at least 4"),
    ],
)
def test_trocar_malformed_csv_exits_2_with_one_line(tmp_path, text, needle):
    """Missing column, non-number, NaN and a single row each give exit 2 and one line naming the place."""
    path = tmp_path / "bad.csv"
    path.write_text(text)
    result = _run("trocar", "--poses", str(path))
    assert result.exit_code == 2
    assert needle in _error_line(result)


def test_trocar_needs_exactly_one_source(trocar_csv):
    """Neither or both of --poses and --robot is a usage error (exit 2)."""
    assert "give exactly one of --poses FILE or --robot HOST" in _error_line(_run("trocar"))
    result = _run("trocar", "--poses", str(trocar_csv), "--robot", "127.0.0.1")
    assert result.exit_code == 2


def test_tip_recovers_the_offset_and_writes_only_that_key(pivot_csv, robot_copy):
    """--write-robot sets tool.jaw_tip_offset_m within 0.3 mm of the truth; no other line changes."""
    before = robot_copy.read_text()
    result = _run("tip", "--poses", str(pivot_csv), "--write-robot", str(robot_copy), "--json")
    assert result.exit_code == 0, result.stderr
    s = json.loads(result.stdout)
    assert np.linalg.norm(np.array(s["jaw_tip_offset_m"]) - TRUE_TIP) < 0.3e-3
    after = robot_copy.read_text()
    changed = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(changed) == 1 and changed[0][1].lstrip().startswith("jaw_tip_offset_m: [")
    assert np.allclose(load_robot(str(robot_copy)).config.tool.jaw_tip_offset_m, s["jaw_tip_offset_m"], atol=1e-6)
    # the write is dated in the file (every summary.json records it); a second write replaces the date
    stamp = load_robot(str(robot_copy)).config.calibrated_utc
    assert stamp is not None and abs(datetime.datetime.now(datetime.timezone.utc) - datetime.datetime.strptime(
        stamp, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=datetime.timezone.utc)).total_seconds() < 300
    assert _run("tip", "--poses", str(pivot_csv), "--write-robot", str(robot_copy)).exit_code == 0
    assert robot_copy.read_text().count("calibrated_utc:") == 1


def test_tip_without_write_robot_writes_nothing(pivot_csv):
    """Without --write-robot the installed robot file is left alone."""
    bundled = robots_dir() / "tm5-700-lnd.yaml"
    before = bundled.read_text()
    result = _run("tip", "--poses", str(pivot_csv))
    assert result.exit_code == 0 and "jaw tip offset" in result.stdout
    assert bundled.read_text() == before


def test_tip_identical_poses_exit_2(tmp_path):
    """Eight identical pivot rows are refused with exit 2 and one line."""
    path = tmp_path / "same.csv"
    path.write_text("q1,q2,q3,q4,q5,q6,q7,q8\n" + "0.1,-0.5,1.2,0.2,0.4,0,0.1,0.1\n" * 8)
    result = _run("tip", "--poses", str(path))
    assert result.exit_code == 2 and "only 1 distinct pose(s) among 8" in _error_line(result)


def test_wrist_records_set_zero_counts(robot_copy, tmp_path):
    """Straight-instrument counts give servo.zero_counts; only that line of the robot file changes."""
    robot = load_robot(str(robot_copy))
    M = np.array(robot.config.coupling.joint_to_disc)
    cpr = robot.config.servo.counts_per_rad
    true_zero = np.array([0, 410, -230, 95])
    straight = (true_zero + M @ np.zeros(4) * cpr)[1:]
    path = tmp_path / "straight.csv"
    rows = [straight + d for d in ([0, 0, 0], [1, -1, 0], [-1, 1, 1], [0, 0, -1])]
    path.write_text("a5_counts,a6_counts,a7_counts\n" + "".join(",".join(str(int(v)) for v in r) + "\n" for r in rows))
    before = robot_copy.read_text()
    result = _run("wrist", "--records", str(path), "--write-robot", str(robot_copy), "--json")
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["zero_counts"] == true_zero.tolist()
    changed = [(a, b) for a, b in zip(before.splitlines(), robot_copy.read_text().splitlines()) if a != b]
    assert len(changed) == 1 and "zero_counts: [0, 410, -230, 95]" in changed[0][1]
    assert list(load_robot(str(robot_copy)).config.servo.zero_counts) == true_zero.tolist()


def test_wrist_malformed_records_exit_2(tmp_path):
    """A non-number in a counts column names row and column (exit 2)."""
    path = tmp_path / "bad.csv"
    path.write_text("a5_counts,a6_counts,a7_counts\n1,2,3\n1,two,3\n")
    result = _run("wrist", "--records", str(path))
    assert result.exit_code == 2 and "row 2 (line 3), column a6_counts: 'two' is not a number" in _error_line(result)


def test_trocar_beyond_the_shaft_is_shown_but_exits_1(kin, tmp_path):
    """Lines meeting 5-8 cm past the wrist: the shaft cannot reach that point; exit 1, result shown."""
    from suturecli.planning.start import start_candidates

    rng = np.random.default_rng(9)
    x = np.array(syn.TROCAR_M) + 0.13 * syn.default_axis()  # the wrist stays where trocar poses put it
    q = []
    for u, d in zip(syn.cone_directions(syn.default_axis(), 20.0, 10, rng), rng.uniform(0.05, 0.08, 10)):
        q.append(start_candidates(kin, x - d * u, x - 0.2 * u, max_candidates=1)[0])  # P_tool short of x
    path = tmp_path / "short.csv"
    syn.write_joint_csv(str(path), np.array(q))
    result = _run("trocar", "--poses", str(path))
    assert result.exit_code == 1
    assert "trocar" in result.stdout
    assert "beyond the wrist (P_tool) for 10 pose(s)" in _error_line(result)


def test_tip_live_without_servo_is_a_usage_error():
    """--robot for the tip needs --servo for the wrist angles: exit 2 before connecting."""
    result = _run("tip", "--robot", "127.0.0.1")
    assert result.exit_code == 2 and "needs --servo HOST:PORT" in _error_line(result)
