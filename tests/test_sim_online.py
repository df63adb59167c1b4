"""The fast online controller step equals the reference implementations it is built from."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from suturecli.model.kinematics import Kinematics
from suturecli.planning.line import line_rates
from suturecli.planning.rcm import rcm_step
from suturecli.planning.segment import INSERT, SUTURE
from suturecli.planning.wrist import solve_wrist
from suturecli.sim.computed_torque import computed_torque
from suturecli.sim.observer import observer_gain
from suturecli.sim.online import JointController, TaskController
from suturecli.sim.references import build_timeline, joint_reference, tool_reference


def _in_throw(plan, timeline, offset_s: float) -> int:
    """The step `offset_s` after the first throw starts (the earlier steps are the insertion)."""
    first = int(np.flatnonzero(plan.phase == SUTURE)[0])
    return timeline.n_lead + first + round(offset_s * timeline.rate_hz)


@pytest.fixture(scope="module")
def setup(default_plan):
    plan = default_plan
    kin = Kinematics(plan.robot)
    timeline = build_timeline(plan, 1000.0, 0.1, 0.1)
    return plan, kin, timeline, joint_reference(plan, timeline), tool_reference(plan, kin, timeline)


def test_task_step_equals_rcm_step_wrist_solver_and_computed_torque(setup):
    """At a perturbed state the step gives eq. 7 rates (rcm_step), eq. 34 angles (solve_wrist), eq. 17 torque."""
    plan, kin, timeline, jref, tref = setup
    task = plan.loaded.task
    kp, kd = np.full(8, 900.0), np.full(8, 60.0)
    ctrl = TaskController(kin, jref, tref, plan.trocar, task.gains.k1, task.gains.k2, task.damping.sigma0,
                          task.damping.p_s, kp, kd, timeline.dt)
    rng = np.random.default_rng(5)
    k = _in_throw(plan, timeline, 2.5)
    q = jref.q[k] + rng.normal(0.0, 2e-3, 8)
    qd = jref.qd[k] + rng.normal(0.0, 1e-2, 8)
    ctrl.reset(jref.q[k])
    tau, x_d = ctrl.step(k, np.concatenate([q, qd]))
    ref = rcm_step(kin, q, tref.p_tool[k], tref.v_tool[k], plan.trocar, task.gains.k1, task.gains.k2,
                   task.damping.sigma0, task.damping.p_s)
    np.testing.assert_allclose(x_d[8:13], ref.qdot, rtol=1e-9, atol=1e-12)
    kin.pose(q)  # forward kinematics of q in kin.data for R_0^6'
    w = solve_wrist(kin.R_base_6prime(), tref.R_jaw[k], jref.q[k, 5:], plan.robot.limits.lower[5:],
                    plan.robot.limits.upper[5:])
    np.testing.assert_allclose(x_d[5:8], w.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(x_d[:5], jref.q[k, :5], rtol=0.0, atol=0.0)  # the integrated reference
    model = plan.robot.model
    expected = computed_torque(model, model.createData(), q, qd, x_d[:8], x_d[8:], jref.qdd[k], kp, kd)
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)
    _, x_d2 = ctrl.step(k + 1, np.concatenate([q, qd]))
    np.testing.assert_allclose(x_d2[:5], x_d[:5] + timeline.dt * x_d[8:13], rtol=0.0, atol=1e-15)


def test_task_step_at_the_plan_reproduces_the_plan(setup):
    """On the planned state the online loop asks for the planned joints and rates (zero feedback)."""
    plan, kin, timeline, jref, tref = setup
    task = plan.loaded.task
    ctrl = TaskController(kin, jref, tref, plan.trocar, task.gains.k1, task.gains.k2, task.damping.sigma0,
                          task.damping.p_s, np.full(8, 900.0), np.full(8, 60.0), timeline.dt)
    k = _in_throw(plan, timeline, 3.0)
    ctrl.reset(jref.q[k])
    _, x_d = ctrl.step(k, np.concatenate([jref.q[k], jref.qd[k]]))
    np.testing.assert_allclose(x_d[:8], jref.q[k], atol=1e-9)
    np.testing.assert_allclose(x_d[8:], jref.qd[k], atol=1e-8)
    assert ctrl.p_min > task.damping.p_s  # an ordinary pose: sigma = 0


def test_joint_step_is_computed_torque_on_the_plan(setup):
    """JointController: tau = rnea(q, qd, qdd_plan + Kd (qd_plan - qd) + Kp (q_plan - q))."""
    plan, kin, timeline, jref, _ = setup
    kp, kd = np.linspace(500.0, 1e4, 8), np.linspace(40.0, 200.0, 8)
    ctrl = JointController(kin, jref, kp, kd)
    k = timeline.n_lead + 1000
    q, qd = jref.q[k] + 1e-3, jref.qd[k] - 2e-3
    tau, x_d = ctrl.step(k, np.concatenate([q, qd]))
    a = jref.qdd[k] + kd * (jref.qd[k] - qd) + kp * (jref.q[k] - q)
    model = plan.robot.model
    np.testing.assert_allclose(tau, pin.rnea(model, model.createData(), q, qd, a), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(x_d, np.concatenate([jref.q[k], jref.qd[k]]))


def test_near_a_singular_pose_the_step_uses_the_damped_inverse(setup):
    """When p < p_s (eq. 23) the rates are rcm_step's damped least squares, not J^-1."""
    plan, kin, timeline, jref, tref = setup
    task = plan.loaded.task
    p_s = 1.0  # every pose counts as near-singular
    ctrl = TaskController(kin, jref, tref, plan.trocar, task.gains.k1, task.gains.k2, 1e-3, p_s,
                          np.full(8, 900.0), np.full(8, 60.0), timeline.dt)
    k = _in_throw(plan, timeline, 1.5)
    q = jref.q[k] + 1e-3
    ctrl.reset(jref.q[k])
    _, x_d = ctrl.step(k, np.concatenate([q, jref.qd[k]]))
    ref = rcm_step(kin, q, tref.p_tool[k], tref.v_tool[k], plan.trocar, task.gains.k1, task.gains.k2, 1e-3, p_s)
    assert ref.sigma > 0.0 and ctrl.damped_steps == 1
    np.testing.assert_allclose(x_d[8:13], ref.qdot, rtol=1e-12, atol=1e-15)


def test_on_the_port_line_the_step_uses_the_line_task(setup):
    """During insertion the arm rates are the line task's (planning.line), not eq. 7 (singular at lambda = 1)."""
    plan, kin, timeline, jref, tref = setup
    task = plan.loaded.task
    ctrl = TaskController(kin, jref, tref, plan.trocar, task.gains.k1, task.gains.k2, task.damping.sigma0,
                          task.damping.p_s, np.full(8, 900.0), np.full(8, 60.0), timeline.dt)
    first_insert = int(np.flatnonzero(plan.phase == INSERT)[0])
    k = timeline.n_lead + first_insert + 500
    seg = plan.segments[int(plan.segment_of[timeline.plan_index[k]])]
    assert seg.line is not None and tref.on_line[k]
    q = jref.q[k] + np.random.default_rng(3).normal(0.0, 1e-3, 8)
    ctrl.reset(jref.q[k])
    _, x_d = ctrl.step(k, np.concatenate([q, jref.qd[k]]))
    ref = line_rates(kin, q, seg.line, tref.p_tool[k], tref.v_tool[k], task.gains.k1, task.gains.k2)
    np.testing.assert_allclose(x_d[8:13], ref, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(tref.line_normals[k], seg.line.normals)


def test_task_step_with_the_observer_subtracts_its_estimate(setup):
    """With the observer on, the second step's torque is eq. 17 minus d^ = g ((qd_2 - qd_1)/dt - a_1) (D1-D4),
    on the same eq. 7 / eq. 34 reference as without it."""
    plan, kin, timeline, jref, tref = setup
    task = plan.loaded.task
    kp, kd = np.full(8, 2.25e4), np.full(8, 300.0)
    g = observer_gain(np.full(8, 1000.0), timeline.dt)
    args = (kin, jref, tref, plan.trocar, task.gains.k1, task.gains.k2, task.damping.sigma0, task.damping.p_s, kp,
            kd, timeline.dt)
    observed = TaskController(*args, observer=g, effort=plan.robot.limits.effort)
    plain = TaskController(*args)
    k = _in_throw(plan, timeline, 2.0)
    rng = np.random.default_rng(11)
    x1 = np.concatenate([jref.q[k] + rng.normal(0.0, 1e-4, 8), jref.qd[k]])
    x2 = np.concatenate([jref.q[k + 1] + rng.normal(0.0, 1e-4, 8), jref.qd[k] + rng.normal(0.0, 1e-3, 8)])
    for ctrl in (observed, plain):
        ctrl.reset(jref.q[k])
    tau1, x_d1 = observed.step(k, x1)
    np.testing.assert_allclose(tau1, plain.step(k, x1)[0], rtol=1e-12, atol=1e-12)  # no estimate yet
    a1 = jref.qdd[k] + kp * (x_d1[:8] - x1[:8]) + kd * (x_d1[8:] - x1[8:])
    tau2, x_d2 = observed.step(k + 1, x2)
    np.testing.assert_allclose(x_d2, plain.step(k + 1, x2)[1], rtol=1e-12, atol=1e-15)
    d_hat = g * ((x2[8:] - x1[8:]) / timeline.dt - a1)
    a2 = jref.qdd[k + 1] + kp * (x_d2[:8] - x2[:8]) + kd * (x_d2[8:] - x2[8:]) - d_hat
    model = plan.robot.model
    np.testing.assert_allclose(tau2, pin.rnea(model, model.createData(), x2[:8], x2[8:], a2), rtol=1e-9, atol=1e-10)
