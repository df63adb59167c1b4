"""Needle-tissue load in `suture sim` (sim.contact): the wrench reaches the plant as the model gave it, kind none
is no load at all, forces stay bounded, the real needle's radius matters, and the controller holds under load."""

from __future__ import annotations

import csv

import numpy as np
import pinocchio as pin
import pytest
from sim_tasks import write_short_task

from suturecli.errors import TaskError
from suturecli.planning.segment import PHASES, SUTURE
from suturecli.sim.config import resolve_settings
from suturecli.sim.contact import jaw_load, release_steps
from suturecli.sim.references import build_timeline
from suturecli.sim.results import NEEDLE_COLUMNS
from suturecli.sim.runner import build_plant
from suturecli.sim.tissue import needle_tissue_for_task
from suturecli.spec.resources import default_task_path
from suturecli.spec.task_file import load_task
from suturecli.workflows.sim_job import execute_sim

MISMATCH = {"mass_scale": 1.2, "joint_damping": [0.5] * 6 + [0.005] * 2, "sensor_noise": 1e-5}
ZERO_FORCES = {"friction_n_per_m": 0.0, "compression_n_per_m2": 0.0, "cutting_force_n": 0.0}


def _csv(path):
    """Header, the numeric columns (all but `phase`) and the phase names."""
    with open(path) as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    return header, np.array([[float(v) for v in r[:-1]] for r in rows[1:]]), np.array([r[-1] for r in rows[1:]])


def _column(header, data, name):
    return data[:, header.index(name)]


class _FixedWrench:
    """A stand-in for NeedleTissue that always returns one wrench."""

    swept_area_m2 = 0.0

    def __init__(self, force, torque):
        self.force, self.torque = tuple(force), tuple(torque)

    def step(self, p, R):
        return self.force, self.torque

    def release(self):
        pass

    def clearance_m(self, p):
        return -1.0  # always within reach


def test_joint_torques_move_the_plant_as_pybullets_own_wrench_at_the_jaw(default_plan):
    """J_jaw^T [f; m] on the joints accelerates the plant exactly like applyExternalForce + applyExternalTorque
    (WORLD_FRAME, at the jaw tip) do, and as M^-1 J^T [f; m] of the model predicts: frames and lever are right."""
    plan = default_plan
    settings = resolve_settings(plan.loaded, plan)
    q = plan.q[int(np.flatnonzero(plan.phase == SUTURE)[0]) + 3000]
    force, torque = np.array([0.7, -0.4, 1.1]), np.array([0.01, -0.02, 0.015])
    model = plan.robot.model
    jaw = plan.robot.frame_ids["jaw_tip"]
    load = jaw_load(model, jaw, _FixedWrench(force, torque), np.zeros(1, bool), 1e-3)
    tau_ext, wrench, _ = load(0, np.concatenate([q, np.zeros(8)]))
    assert wrench == (*force, *torque)
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, jaw, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)  # also places the jaw
    p_jaw = data.oMf[jaw].translation.copy()
    tau_g = pin.rnea(model, data, q, np.zeros(8), np.zeros(8))
    plant = build_plant(plan, settings)
    p, cid, body, joints = plant.p, plant.cid, plant.body, plant.joints
    dt = 1.0 / settings.rate_hz

    def accel(tau, external=None):
        plant.reset(q)
        plant.apply(tau.tolist())
        if external:
            p.applyExternalForce(body, joints[7], force.tolist(), p_jaw.tolist(), p.WORLD_FRAME, physicsClientId=cid)
            p.applyExternalTorque(body, joints[7], torque.tolist(), p.WORLD_FRAME, physicsClientId=cid)
        plant.step()
        return plant.read()[1] / dt

    try:
        base = accel(tau_g)
        by_joints = accel(tau_g + tau_ext) - base
        by_pybullet = accel(tau_g, external=True) - base
    finally:
        plant.close()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    predicted = np.linalg.solve(M, J.T @ np.concatenate([force, torque]))
    scale = np.abs(predicted).max()
    np.testing.assert_allclose(by_joints, by_pybullet, rtol=0.0, atol=1e-8 * scale)
    np.testing.assert_allclose(by_joints, predicted, rtol=0.0, atol=1e-6 * scale)


def test_kind_none_is_no_load_and_the_same_motion_as_a_model_without_forces(tmp_path):
    """kind none: zero force, torque and area in sim.csv and summary; the joints move exactly as with a lumped
    model whose coefficients are zero (the load path itself changes nothing)."""
    none = write_short_task(tmp_path, "none", tissue={"model": {"kind": "none"}})
    zero = write_short_task(tmp_path, "zero", tissue={"model": ZERO_FORCES})
    s_none = execute_sim(none, tmp_path / "none", figures=False)
    s_zero = execute_sim(zero, tmp_path / "zero", figures=False)
    assert s_none["needle_force_max_n"] == 0.0 and s_none["needle_torque_max_nm"] == 0.0
    assert s_none["tissue_swept_area_m2"] == 0.0 and s_none["tissue_model"] == "none"
    assert s_zero["needle_force_max_n"] == 0.0 and s_zero["tissue_swept_area_m2"] > 0.0  # the needle did go in
    h, d_none, _ = _csv(tmp_path / "none" / "sim.csv")
    _, d_zero, _ = _csv(tmp_path / "zero" / "sim.csv")
    assert not d_none[:, [h.index(c) for c in NEEDLE_COLUMNS]].any()
    joints = [h.index(f"{c}{i}") for c in ("q", "qd", "tau") for i in range(1, 9)]
    np.testing.assert_array_equal(d_none[:, joints], d_zero[:, joints])


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("default")
    return execute_sim(default_task_path(), out, figures=True), out


def test_default_task_feels_newtons_and_holds_tip_and_rcm(default_run):
    """Default task, default tissue, nominal plant: peak force 0.1..5 N; tip and RCM within the 5e-5 m acceptance."""
    summary, _ = default_run
    assert summary["tissue_model"] == "lumped"
    assert 0.1 <= summary["needle_force_max_n"] <= 5.0
    assert summary["tip_error_max_m"] <= 5e-5 and summary["rcm_error_max_m"] <= 5e-5
    assert summary["ok"] is True and summary["torque_saturation_fraction"] == 0.0


def test_load_acts_only_during_the_throw_and_the_csv_matches_the_summary(default_run):
    """The needle is loaded in the throw (released at its end), at most grazing the tissue elsewhere; sim.csv's
    magnitudes match its components and the summary's peaks; the tissue figure is written."""
    summary, out = default_run
    h, data, phase = _csv(out / "sim.csv")
    f = data[:, [h.index(c) for c in NEEDLE_COLUMNS[:3]]]
    force = _column(h, data, "needle_force_N")
    np.testing.assert_allclose(force, np.linalg.norm(f, axis=1), rtol=1e-9, atol=1e-12)
    assert force.max() == pytest.approx(summary["needle_force_max_n"], rel=1e-9)
    assert _column(h, data, "needle_torque_Nm").max() == pytest.approx(summary["needle_torque_max_nm"], rel=1e-9)
    assert set(phase) <= set(PHASES)
    # Outside the throw the tip only grazes the surface (micrometres) where the insertion ends and the
    # retraction starts, both at the throw's entry point.
    assert force[phase != "suture"].max() < 1e-3 and force[phase == "suture"].max() > 0.1
    png = (out / "sim_tissue.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_skipping_steps_far_from_the_tissue_changes_nothing(default_run, default_plan):
    """Over the default run's true joints, the load (which skips steps while the jaw cannot reach the slab) gives
    exactly the wrenches, torques and swept area of the model evaluated at every step."""
    _, out = default_run
    h, data, _ = _csv(out / "sim.csv")
    x = data[:, [h.index(f"{c}{i}") for c in ("q", "qd") for i in range(1, 9)]]
    plan = default_plan
    task, model, jaw = plan.loaded.task, plan.robot.model, plan.robot.frame_ids["jaw_tip"]
    settings = resolve_settings(plan.loaded, plan)
    timeline = build_timeline(plan, settings.rate_hz, settings.lead_in_s, settings.settle_s)
    release = release_steps(plan, timeline.plan_index)
    skipping = needle_tissue_for_task(task, task.tissue.model)
    load = jaw_load(model, jaw, skipping, release, timeline.dt)
    every = needle_tissue_for_task(task, task.tissue.model)
    pdata = model.createData()
    skipped = 0
    for k in range(len(x)):
        tau_ext, wrench, area = load(k, np.ascontiguousarray(x[k]))
        J = pin.computeFrameJacobian(model, pdata, x[k, :8], jaw, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        f, m = every.step(pdata.oMf[jaw].translation, pdata.oMf[jaw].rotation)
        if release[k]:
            every.release()
        assert wrench == (*f, *m) and area == every.swept_area_m2
        if tau_ext is not None:
            np.testing.assert_array_equal(tau_ext, J.T @ np.array(wrench))
        skipped += int(every.clearance_m(pdata.oMf[jaw].translation) > 0.0)
    assert skipped > len(x) // 4 and every.swept_area_m2 > 0.0


def test_mismatched_plant_holds_under_load(tmp_path):
    """Masses x1.2, 0.5 N m s/rad on the arm, 1e-5 rad noise, tissue on: tip and RCM error <= 0.1 mm."""
    summary = execute_sim(default_task_path(), tmp_path, figures=False, **MISMATCH)
    assert summary["needle_force_max_n"] > 0.1
    assert summary["tip_error_max_m"] <= 1e-4 and summary["rcm_error_max_m"] <= 1e-4


def test_damped_plant_holds_the_whole_sequence_under_load(tmp_path):
    """0.5 N m s/rad on every joint, masses x1.2, 1e-5 rad noise, the tissue on: the default task, dock to dock,
    keeps the tip within 0.1 mm and the RCM within 0.1 mm (its wrist moves are slow enough for that damping)."""
    summary = execute_sim(default_task_path(), tmp_path, figures=False, **{**MISMATCH, "joint_damping": 0.5})
    assert summary["plan_torque_demand_ratio"] < 1.0
    assert summary["tip_error_max_m"] <= 1e-4 and summary["rcm_error_max_m"] <= 1e-4, summary["failures"]
    assert summary["needle_force_max_n"] > 0.1


def test_larger_real_needle_sweeps_more_tissue_and_pushes_harder(tmp_path):
    """A real needle 15 % larger than planned is dragged off its own curve: >= 5x the swept area, more force."""
    path = write_short_task(tmp_path)
    nominal = execute_sim(path, tmp_path / "nominal", figures=False)
    larger = execute_sim(path, tmp_path / "larger", figures=False, needle_radius_scale=1.15)
    assert larger["plant"]["needle_radius_scale"] == 1.15
    assert larger["tissue_swept_area_m2"] >= 5.0 * nominal["tissue_swept_area_m2"] > 0.0
    assert larger["needle_force_max_n"] > nominal["needle_force_max_n"]


def test_needle_radius_scale_defaults_to_1_and_is_range_checked(tmp_path):
    """sim.plant.needle_radius_scale is 1 by default; outside 0.5..2 it is bad input (TaskError), naming the key."""
    assert load_task(default_task_path()).task.sim.plant.needle_radius_scale == 1.0
    with pytest.raises(TaskError, match="sim.plant.needle_radius_scale"):
        execute_sim(default_task_path(), tmp_path, figures=False, needle_radius_scale=3.0)
