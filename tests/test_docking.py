"""Docking, insertion and retraction in every plan (issue 10): the body rule, the dock pose, smoothness."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from body_rule import assert_body_rule, check_task_motion

from suturecli.batch.sweep import apply_values
from suturecli.errors import InfeasibleError, TaskError
from suturecli.model.kinematics import Kinematics, needle_points
from suturecli.planning.line import line_system, line_through, solve_on_line
from suturecli.planning.planner import plan_task
from suturecli.planning.segment import DOCK, INSERT, RETRACT, SUTURE, TRANSFER
from suturecli.spec.resources import tasks_dir
from suturecli.spec.task import Task
from suturecli.spec.task_file import task_from_mapping

VARIANTS = {
    "shifted": ("single-stitch", {"stitch_dx_m": -0.02, "stitch_dy_m": 0.025}),
    "rotated": ("single-stitch", {"stitch_rotation_deg": 40.0}),
    "tilted-x": ("single-stitch", {"tissue_tilt_x_deg": 15.0}),
    "tilted-tissue": ("tilted-tissue", {}),
    "three-throw": ("three-throw", {}),
}


def _data(name: str) -> dict:
    return yaml.safe_load((tasks_dir() / f"{name}.yaml").read_text())


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def variant_plan(request):
    base, values = VARIANTS[request.param]
    data = _data(base)
    if values:
        data = apply_values(data, Task.model_validate(data), values)
    return plan_task(task_from_mapping(data, request.param))


def test_every_row_keeps_the_body_rule(variant_plan):
    """First and last rows outside; in the body the shaft passes the trocar (0.5 mm); wrist straight in the cannula."""
    plan = variant_plan
    report = check_task_motion(plan.robot, plan.loaded.task, plan.q, stride=5)
    assert_body_rule(report, plan.loaded.task.docking.cannula_m)
    assert report.in_body[0] == report.in_body[-1] == False
    assert float(report.wall_error_m[report.in_body].max()) < 1e-6  # the plan itself: far inside the 0.5 mm


def test_phases_run_in_order_and_start_and_end_docked(variant_plan):
    """dock -> insert -> suture (with transfers) -> retract -> dock, each phase one contiguous block."""
    plan = variant_plan
    assert plan.phase[0] == DOCK and plan.phase[-1] == DOCK
    order = [int(p) for i, p in enumerate(plan.phase) if i == 0 or p != plan.phase[i - 1]]
    n = len(plan.loaded.task.stitches)
    middle = [SUTURE] + [TRANSFER, SUTURE] * (n - 1)
    assert order == [DOCK, INSERT, *middle, RETRACT, DOCK]


def test_motion_is_smooth_across_phase_boundaries(variant_plan):
    """Position, speed and acceleration continuous everywhere: no jump at any segment boundary."""
    plan = variant_plan
    dt = plan.t[1] - plan.t[0]
    jerk = np.abs(np.diff(plan.qdd, axis=0)).max() / dt
    assert np.abs(np.diff(plan.q, axis=0)).max() <= np.abs(plan.qd).max() * dt * 1.01 + 1e-12
    assert np.abs(np.diff(plan.qd, axis=0)).max() <= np.abs(plan.qdd).max() * dt * 1.01 + 1e-12
    assert np.isfinite(jerk) and jerk < 100.0  # rad/s^3: bounded jerk, so the acceleration has no step
    ends = np.flatnonzero(np.diff(plan.segment_of)) + 1
    assert np.abs(plan.qd[ends]).max() < 1e-6 and np.abs(plan.qdd[[0, -1]]).max() < 1e-9


def test_dock_pose_is_on_the_port_line_with_everything_standoff_outside():
    """Dock pose: shaft on the line trocar -> first suture pose's shaft, wrist straight, all >= standoff out."""
    plan = plan_task(task_from_mapping(_data("single-stitch"), "t"))
    task, kin = plan.loaded.task, Kinematics(plan.robot)
    first_suture = int(np.flatnonzero(plan.phase == SUTURE)[0])
    trocar = np.asarray(task.trocar)
    suture = kin.pose(plan.q[first_suture])
    u = (suture.p_base_tool - trocar) / np.linalg.norm(suture.p_base_tool - trocar)
    dock = kin.pose(plan.q[0])
    for p in (dock.p_base_P, dock.p_base_tool):
        off = (p - trocar) - ((p - trocar) @ u) * u
        assert np.linalg.norm(off) < 1e-9  # the shaft lies on the port's line
    assert np.abs(plan.q[0, 6:8]).max() < 1e-12  # wrist straight
    needle = needle_points(task.needle, 200)
    pts = np.vstack([dock.p_base_jaw, dock.p_base_jaw + needle @ dock.R_base_jaw.T])
    height = (pts - trocar) @ np.asarray(task.tissue.normal)
    assert height.min() >= task.docking.standoff_m - 1e-9
    assert height.min() <= task.docking.standoff_m + 1e-6  # and no further out than needed


def test_insertion_and_retraction_keep_the_docking_speed():
    """Along the port the shaft end moves no faster than docking.speed_m_s."""
    data = _data("single-stitch")
    data["docking"]["speed_m_s"] = 0.01
    plan = plan_task(task_from_mapping(data, "t"))
    kin = Kinematics(plan.robot)
    fastest = 0.0
    for i, seg in enumerate(plan.segments):
        if seg.line is None or seg.jaw_path is None:  # the moves along the port (not the wrist opening)
            continue
        p = np.array([kin.pose(q).p_base_tool for q in plan.q[plan.segment_of == i][::10]])
        fastest = max(fastest, float(np.linalg.norm(np.diff(p, axis=0), axis=1).max()) / (10 * (plan.t[1] - plan.t[0])))
    assert 0.0099 < fastest <= 0.01 * 1.001


def test_line_task_jacobian_matches_finite_differences(kin, default_plan):
    """d[P_tool; N^T P]/dq of the line task equals central differences of forward kinematics."""
    q = default_plan.q[len(default_plan.q) // 3].copy()
    pose = kin.pose(q)
    line = line_through(pose.p_base_tool + [0.0, 0.0, 0.05], pose.p_base_tool - pose.p_base_P)
    A = line_system(kin, q, line, pose.p_base_tool).A
    h = 1e-6
    for j in range(5):
        dq = np.zeros(8)
        dq[j] = h
        a, b = kin.pose(q + dq), kin.pose(q - dq)
        col = np.concatenate([(a.p_base_tool - b.p_base_tool), line.normals @ (a.p_base_P - b.p_base_P)]) / (2 * h)
        np.testing.assert_allclose(A[:, j], col, atol=1e-8)


def test_solve_on_line_puts_both_shaft_points_on_the_line(kin, default_plan):
    """After solve_on_line P and P_tool lie on the line and P_tool at the asked depth (1e-12 m)."""
    q0 = default_plan.q[int(np.flatnonzero(default_plan.phase == SUTURE)[0])]
    pose = kin.pose(q0)
    trocar = default_plan.trocar
    line = line_through(trocar, pose.p_base_tool - pose.p_base_P)
    depth = float((pose.p_base_tool - trocar) @ line.u) - 0.06
    q = solve_on_line(kin, q0, line, depth)
    out = kin.pose(q)
    for p in (out.p_base_P, out.p_base_tool):
        rel = p - trocar
        assert np.linalg.norm(rel - (rel @ line.u) * line.u) < 1e-12
    assert abs((out.p_base_tool - trocar) @ line.u - depth) < 1e-12


def test_a_trocar_too_low_for_the_wrist_to_open_is_infeasible():
    """A trocar 65 mm above the tissue leaves no room to open the wrist clear of it: infeasible, naming the key."""
    data = _data("single-stitch")
    data["trocar"] = [0.75, 0.0, 0.115]
    with pytest.raises(InfeasibleError, match="docking.cannula_m"):
        plan_task(task_from_mapping(data, "t"))


@pytest.mark.parametrize(("change", "named"), [
    ({"body": {"radius_m": 0.05}}, "body.radius_m"),
    ({"body": {"normal": [0.0, 0.0, -1.0]}}, "body.normal"),
    ({"body": {"normal": [0.0, 0.0, 0.0]}}, "body.normal: must be a non-zero vector"),
    ({"body": {"radius": 0.2}}, "body.radius: unknown key"),
    ({"docking": {"speed_m_s": 0.0}}, "docking.speed_m_s"),
])
def test_body_and_docking_sections_are_validated(change, named):
    """Bad body or docking settings are refused naming the key (stitches outside the body, flipped normal, ...)."""
    data = _data("single-stitch")
    data.update(change)
    with pytest.raises(TaskError, match=named.replace(".", r"\.").replace("[", r"\[")):
        task_from_mapping(data, "t")


@pytest.mark.parametrize("name", ["single-stitch", "three-throw"])
def test_the_simulated_sequence_keeps_the_body_rule(name, tmp_path):
    """sim.csv, dock to dock under dynamics: outside at both ends, the shaft through the trocar in the body, wrist
    straight in the cannula, checked from its joints by the independent checker; the sim's floors hold."""
    from suturecli.workflows.sim_job import execute_sim

    path = tasks_dir() / f"{name}.yaml"
    summary = execute_sim(path, tmp_path, figures=False)
    assert summary["ok"], summary["failures"]
    header = (tmp_path / "sim.csv").read_text().split("\n", 1)[0].split(",")
    cols = [header.index(f"q{i}") for i in range(1, 9)]
    q = np.loadtxt(tmp_path / "sim.csv", delimiter=",", skiprows=1, usecols=cols)
    plan = plan_task(task_from_mapping(_data(name), name))
    report = check_task_motion(plan.robot, plan.loaded.task, q, stride=7)
    assert_body_rule(report, plan.loaded.task.docking.cannula_m)
    assert summary["tip_error_max_m"] <= 5e-5 and summary["rcm_error_max_m"] <= 5e-5
