"""The whole `suture plan` pipeline on every shipped task, and its infeasibility reports."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from suturecli.analysis.evaluation import evaluate_motion
from suturecli.errors import InfeasibleError
from suturecli.model.kinematics import Kinematics
from suturecli.planning.planner import plan_task
from suturecli.spec.resources import bundled_tasks, default_task_path
from suturecli.spec.task_file import load_task, task_from_mapping

SHIPPED = bundled_tasks()


@pytest.fixture(scope="module", params=[p.stem for p in SHIPPED])
def shipped(request):
    path = next(p for p in SHIPPED if p.stem == request.param)
    plan = plan_task(load_task(path))
    summary, trace, tip_err, _ = evaluate_motion(plan, Kinematics(plan.robot), plan.t, plan.q, plan.tip_d)
    return plan, summary, trace, tip_err


def test_at_least_three_tasks_ship():
    """The default single throw, a three-throw task and a tilted-tissue task are bundled."""
    names = {p.stem for p in SHIPPED}
    assert {"single-stitch", "three-throw", "tilted-tissue"} <= names
    assert default_task_path().stem == "single-stitch"


def test_plan_errors_are_within_the_issue_bounds(shipped):
    """Tip and RCM error <= 1e-6 m, entry/exit <= 1e-5 m, bite depth within 2e-5 m, compensation <= 8."""
    plan, s, _, _ = shipped
    assert s["tip_error_max_m"] <= 1e-6
    assert s["rcm_error_max_m"] <= 1e-6
    assert s["entry_error_m"] <= 1e-5 and s["exit_error_m"] <= 1e-5
    for throw in s["throws"]:
        assert abs(throw["bite_depth_m"] - throw["bite_depth_planned_m"]) <= 2e-5
    assert len(s["throws"]) == len(plan.loaded.task.stitches)
    assert s["compensation_iterations_max"] <= 8


def test_trajectory_is_smooth_and_within_limits(shipped):
    """q, qd, qdd are continuous on the 1 kHz grid, inside position and speed limits, at rest at both ends."""
    plan, s, _, _ = shipped
    lim = plan.robot.limits
    dt = 1.0 / plan.loaded.task.motion.rate_hz
    np.testing.assert_allclose(np.diff(plan.t), dt, atol=1e-12)
    assert np.all(plan.q >= lim.lower) and np.all(plan.q <= lim.upper)
    assert np.all(np.abs(plan.qd) <= lim.velocity)
    assert s["joint_limit_margin_min_rad"] > 0
    np.testing.assert_allclose(plan.qd[[0, -1]], 0.0, atol=1e-12)
    # finite differences of q match qd (no jumps between segments either)
    np.testing.assert_allclose(np.diff(plan.q, axis=0) / dt, 0.5 * (plan.qd[1:] + plan.qd[:-1]), atol=2e-4)
    np.testing.assert_allclose(np.diff(plan.qd, axis=0) / dt, 0.5 * (plan.qdd[1:] + plan.qdd[:-1]), atol=5e-3)


def test_transfers_keep_the_needle_out_of_the_tissue(shipped):
    """Between throws the needle tip stays above the tissue surface."""
    from suturecli.analysis.evaluation import segment_at
    from suturecli.planning.planner import surface_height

    plan, _, trace, _ = shipped
    seg = segment_at(plan, plan.t)
    for i, s in enumerate(plan.segments):
        if s.kind == "transfer":
            h = surface_height(plan.loaded, trace.tip[seg == i])
            assert h.min() > -1e-9


def test_planning_is_deterministic(default_task_path):
    """The same task gives the same joint trajectory, bit for bit."""
    a = plan_task(load_task(default_task_path))
    b = plan_task(load_task(default_task_path))
    np.testing.assert_array_equal(a.q, b.q)


def _variant(**changes):
    data = yaml.safe_load(default_task_path().read_text())
    for key, value in changes.items():
        node = data
        *path, last = key.split(".")
        for k in path:
            node = node[k]
        node[last] = value
    return task_from_mapping(data, "variant", "variant")


def test_unreachable_point_is_reported_before_any_output():
    """A trocar 1.45 m from the base is out of reach: category reach, naming the trocar and how far."""
    with pytest.raises(InfeasibleError, match=r"trocar: 1\.450 m from the arm's shoulder .* \(107 mm too far\)") as err:
        plan_task(_variant(**{"trocar": [1.45, 0.0, 0.17], "tissue.point": [1.55, 0.0, 0.05],
                              "stitches": [{"entry": [1.55, 0.009, 0.05], "exit": [1.55, -0.009, 0.05]}]}))
    assert err.value.category == "reach"


def test_a_start_out_of_reach_names_stitch_1_waypoint_0_and_the_shortfall():
    """A stitch the shaft reaches but the arm cannot hold names stitch 1, waypoint 0 and the flange distance."""
    with pytest.raises(InfeasibleError, match="stitch 1, waypoint 0") as err:
        plan_task(_variant(**{"trocar": [1.1, 0.0, 0.17], "tissue.point": [1.2, 0.0, 0.05],
                              "stitches": [{"entry": [1.2, 0.009, 0.05], "exit": [1.2, -0.009, 0.05]}]}))
    assert err.value.category == "reach" and "flange" in str(err.value)
    assert err.value.where.stitch == 1 and err.value.where.waypoint == 0


def test_wrist_beyond_its_limit_names_waypoint_joint_and_excess():
    """Tissue tilted 40 deg away from the trocar needs ~90 deg of wrist: the error names waypoint, joint, excess."""
    a = np.radians(40.0)
    with pytest.raises(InfeasibleError) as err:
        plan_task(_variant(**{"tissue.normal": [-np.sin(a), 0.0, np.cos(a)]}))
    msg = str(err.value)
    assert "stitch 1, waypoint 0/400" in msg and "wrist_yaw needs" in msg and "beyond its limit" in msg
    assert " by 9.8 deg" in msg


def test_speed_limit_names_joint_and_duration():
    """A 0.2 s throw is too fast: the error names the joint, its speed limit and a duration that would do."""
    with pytest.raises(InfeasibleError, match=r"motion.stitch_duration_s to at least"):
        plan_task(_variant(**{"motion.stitch_duration_s": 0.2}))
