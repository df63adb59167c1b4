"""The joint-space disturbance observer (sim.observer): its law against a plain implementation, what it does to
the sampled loop, and a stability check that refuses exactly what would diverge."""

from __future__ import annotations

import csv
import re

import numpy as np
import pinocchio as pin
import pytest
from sim_tasks import write_short_task
from typer.testing import CliRunner

import suturecli.sim.config as sim_config
from suturecli.cli import app
from suturecli.errors import DivergenceError, TaskError
from suturecli.sim.computed_torque import error_matrix, spectral_radius
from suturecli.sim.observer import (
    check_observer,
    make_observed_torque,
    make_torque_law,
    observer_gain,
    observer_matrix,
    observer_radius,
)
from suturecli.workflows.sim_job import execute_sim

DT = 1e-3
KP, KD = np.array([2.25e4] * 5 + [4e4] * 3), np.array([300.0] * 5 + [400.0] * 3)


def test_observed_torque_equals_a_plain_d1_to_d4(default_plan):
    """Over a run of steps, one of them clipped, the closure gives the torques of (D1)-(D4) written out plainly,
    with the clipped step's acceleration taken from the model's forward dynamics (anti-windup)."""
    model = default_plan.robot.model
    effort = default_plan.robot.limits.effort
    g = observer_gain(np.linspace(200.0, 1500.0, 8), DT)
    torque = make_observed_torque(model, g, DT, effort)
    data = model.createData()
    rng = np.random.default_rng(7)
    q0, qd0 = default_plan.q[len(default_plan.q) // 2], rng.normal(0.0, 0.05, 8)
    d, qd_prev, a_prev = np.zeros(8), None, None
    clipped = []
    for k in range(8):
        q, qd = q0 + rng.normal(0.0, 1e-3, 8), qd0 + rng.normal(0.0, 1e-4, 8)
        a = rng.normal(0.0, 1.0, 8)
        if k == 4:
            a[7] = 1e5  # far beyond the wrist's torque
        if qd_prev is not None:
            d = d + g * ((qd - qd_prev) / DT - a_prev - d)  # (D1), (D2)
        tau_ref = pin.rnea(model, data, q, qd, a - d)  # (D3), (D4)
        a_prev = pin.aba(model, data, q, qd, np.clip(tau_ref, -effort, effort)).copy()
        if np.any(np.abs(tau_ref) > effort):
            clipped.append(k)
        qd_prev = qd
        np.testing.assert_allclose(torque(q, qd, a), tau_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(torque.estimate, d, rtol=1e-9, atol=1e-9)
    assert clipped[0] == 4  # (later steps clip too: these speeds do not respond to the torques)


def test_torque_law_is_eq_17_minus_the_estimate_and_gives_the_plant_the_clipped_torque(default_plan):
    """make_torque_law (eq. 17 and D1-D3 in one product): over a run of steps with the default gains, one of them
    clipped, tau = rnea(q, qd, qdd_d + Kp e + Kd e_dot - d^) with d^ of (D1)-(D2), and `applied` is tau clipped."""
    model = default_plan.robot.model
    effort = default_plan.robot.limits.effort
    g = observer_gain(np.array([1000.0] * 5 + [500.0] * 3), DT)
    law = make_torque_law(model, KP, KD, g, DT, effort)
    data = model.createData()
    rng = np.random.default_rng(3)
    q0 = default_plan.q[len(default_plan.q) // 3]
    d, qd_prev, a_prev = np.zeros(8), None, None
    clipped = []
    for k in range(10):
        x = np.concatenate([q0 + rng.normal(0.0, 1e-4, 8), rng.normal(0.0, 0.05, 8)])
        x_d = x + rng.normal(0.0, 1e-5, 16)
        qdd = rng.normal(0.0, 1.0, 8)
        if k == 6:
            x_d[8] += 1.0  # 300 rad/s^2 more on joint 1: far beyond its torque
        q, qd = x[:8], x[8:]
        if qd_prev is not None:
            d = d + g * ((qd - qd_prev) / DT - a_prev - d)  # (D1), (D2)
        a = qdd + KP * (x_d[:8] - q) + KD * (x_d[8:] - qd) - d  # eq. 17, (D3)
        tau_ref = pin.rnea(model, data, q, qd, a)  # (D4)
        limited = np.clip(tau_ref, -effort, effort)
        a_prev = pin.aba(model, data, q, qd, limited).copy() if np.any(limited != tau_ref) else a
        if np.any(limited != tau_ref):
            clipped.append(k)
        qd_prev = qd
        tau = law(x_d, x, qdd)
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(law.applied, np.clip(tau, -effort, effort), rtol=0.0, atol=0.0)
        np.testing.assert_allclose(law.estimate, d, rtol=1e-9, atol=1e-9)
    assert 6 in clipped


@pytest.mark.parametrize("bandwidth", [100.0, 1000.0, 5000.0])
def test_on_a_perfect_model_the_observer_only_adds_its_own_decay(bandwidth):
    """kappa = 1, no damping: the loop's eigenvalues are those of eq. 18 sampled, the filter's 1 - g and zeros."""
    g = float(observer_gain(bandwidth, DT))
    for kp, kd in ((900.0, 60.0), (2.25e4, 300.0), (4e4, 400.0)):
        got = np.sort_complex(np.linalg.eigvals(observer_matrix(kp, kd, g, DT)))
        want = np.sort_complex(np.concatenate([np.linalg.eigvals(error_matrix(kp, kd, DT)), [1.0 - g, 0.0, 0.0]]))
        np.testing.assert_allclose(got, want, atol=1e-7)
        assert observer_radius(kp, kd, g, DT, 1.0, 0.0) == pytest.approx(max(spectral_radius(kp, kd, DT), 1 - g))


def test_observer_removes_a_constant_load_that_computed_torque_alone_leaves():
    """Sampled loop with a constant load d0 [rad/s^2] on a 20 % heavier plant: without the observer the joint
    settles d0 / (kappa Kp) off its reference; with it, on the reference (D2 at steady state)."""
    kp, kd, d0, kappa = 2.25e4, 300.0, 50.0, 1.0 / 1.2
    for g, expected in ((0.0, d0 / (kappa * kp)), (float(observer_gain(1000.0, DT)), 0.0)):
        A = observer_matrix(kp, kd, g, DT, kappa)
        drive = np.array([DT * DT, DT, 0.0, 0.0, 0.0]) * d0  # one period of q_ddot += d0 (semi-implicit Euler)
        z = np.zeros(5)
        for _ in range(5000):
            z = A @ z + drive
        assert z[0] == pytest.approx(expected, abs=1e-12)


def test_check_refuses_a_bandwidth_that_diverges_and_its_suggestion_holds(tmp_path, monkeypatch):
    """mass_scale 0.5 with 2000 rad/s: refused naming the key, joint and a bandwidth; forced past the check the
    run does diverge; at the suggested bandwidth it completes."""
    path = write_short_task(tmp_path, sim={"lead_in_s": 0.5, "observer_rad_s": 2000.0})
    with pytest.raises(TaskError, match=r"sim.observer_rad_s: 2000 on \w+ makes the loop unstable") as err:
        execute_sim(path, tmp_path / "refused", mass_scale=0.5, figures=False)
    suggested = float(re.search(r"use at most (\d+) rad/s", str(err.value)).group(1))
    assert 0.0 < suggested < 2000.0
    monkeypatch.setattr(sim_config, "check_observer", lambda *args, **kwargs: None)
    with pytest.raises(DivergenceError):
        execute_sim(path, tmp_path / "forced", mass_scale=0.5, figures=False)
    summary = execute_sim(path, tmp_path / "suggested", mass_scale=0.5, observer_rad_s=suggested, figures=False)
    assert summary["completed"] is True and summary["tip_error_max_m"] <= 5e-5


def test_cli_unstable_observer_exits_2_with_one_line(tmp_path):
    """An observer bandwidth the plant cannot hold exits 2 before running, in one line."""
    path = write_short_task(tmp_path, sim={"observer_rad_s": 2000.0})
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["sim", path, "--mass-scale", "0.5", "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert result.stderr.count("\n") == 1 and "sim.observer_rad_s: 2000 on " in result.stderr
    assert not (out / "sim.csv").exists()


def test_observer_holds_a_payload_computed_torque_alone_gives_way_to(tmp_path):
    """A 50 g payload at the jaw tip the model does not know: holding the start pose, computed torque alone
    sags by Kp^-1 M^-1 of its weight; with the observer the joints stay at the reference."""
    path = write_short_task(tmp_path, sim={"control": "joint", "lead_in_s": 1.0, "plant": {"payload_kg": 0.05}})
    sag = {}
    for name, bandwidth in (("off", 0.0), ("on", None)):
        execute_sim(path, tmp_path / name, observer_rad_s=bandwidth, figures=False)
        with open(tmp_path / name / "sim.csv") as fh:
            rows = list(csv.reader(fh))
        h = rows[0]
        last_hold = next(r for r in reversed(rows[1:]) if float(r[0]) < 0.0)
        q = np.array([float(last_hold[h.index(f"q{i}")]) for i in range(1, 9)])
        q_d = np.array([float(last_hold[h.index(f"q_d{i}")]) for i in range(1, 9)])
        sag[name] = np.abs(q_d - q).max()
    assert sag["off"] > 1e-5
    assert sag["on"] < 1e-3 * sag["off"]


def test_default_gains_pass_the_check_on_the_task_mismatch_plant():
    """The default gains and bandwidths hold the sampled loop on the nominal plant and with masses x1.2."""
    for mass_scale in (1.0, 1.2):
        check_observer(KP, KD, np.array([1000.0] * 5 + [500.0] * 3), 1000.0, mass_scale)
