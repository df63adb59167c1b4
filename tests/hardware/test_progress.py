"""Progress along the plan from measured joints, and the disc drives' lag (hardware/progress.py)."""

from __future__ import annotations

import numpy as np

from suturecli.hardware.plan_tracker import DiscLag, ProgressTracker


def _on_plan(t: np.ndarray, q: np.ndarray, s: float) -> np.ndarray:
    """The plan's arm joints q (K, 6) at plan time s, interpolated between its samples at t."""
    return np.array([np.interp(s, t, q[:, j]) for j in range(q.shape[1])])


def test_disc_lag_estimate_finds_a_drive_that_follows_12_ms_late():
    """Targets ramping, discs measured as the targets 12 ms earlier: the estimate converges to 12 ms (+-1)."""
    lag = DiscLag()
    for k in range(400):
        t = k * 0.004
        lag.commanded(t, np.full(4, 0.5 * t))
        lag.measured(t, np.full(4, 0.5 * max(t - 0.012, 0.0)))
    assert abs(lag.lag_s - 0.012) <= 0.001


def test_disc_lag_stays_put_while_the_discs_stand_still():
    """Standing targets tell nothing about the lag: the estimate is left as it was."""
    lag = DiscLag()
    lag.lag_s = 0.007
    for k in range(100):
        lag.commanded(k * 0.004, np.ones(4))
        lag.measured(k * 0.004, np.ones(4))
    assert lag.lag_s == 0.007


def test_tracker_follows_a_moving_arm_and_paces_through_a_rest():
    """An arm moving, resting 0.3 s and moving on: the estimate tracks within 2 ms throughout, the rest included."""
    t = np.arange(0, 3.0, 0.001)
    s_law = np.clip(t, 0, 1.0) + np.clip(t - 1.3, 0, None)  # moves, holds 1.0..1.3 s, moves again
    q = np.stack([0.2 * s_law] * 6, axis=1)
    q[(t > 1.0) & (t < 1.3)] = q[np.searchsorted(t, 1.0)]
    tracker = ProgressTracker(t, q)
    worst = max(abs(tracker.update(np.interp(w, t, q[:, 0]) * np.ones(6), w) - w) for w in np.arange(0.0, 2.9, 0.005))
    assert worst <= 0.002


def test_an_arm_settling_beside_the_start_is_at_the_plans_start_not_further_on(default_plan):
    """The default path leaves its first pose from rest: its first 0.1 s lie within 25 urad of it. An arm that
    the approach left 0.116 mrad beside it (joints 1 and 6, as a CI run's first path sample found it) and that
    settles onto the path as it starts (20 ms): the estimate starts at the plan's start and keeps within 2 ms
    of the arm. (The nearest sample put it 71 ms ahead in that run, and 0.46 s of motion was then queued
    against the 0.4 s look-ahead.)"""
    t, q = default_plan.t - default_plan.t[0], default_plan.q[:, :6]
    offset = np.array([-1.16e-4, 0.0, 0.0, 0.0, 0.0, -1.16e-4])
    tracker = ProgressTracker(t, q)
    estimates = [(w, tracker.update(_on_plan(t, q, w) + offset * np.exp(-w / 0.02), w)) for w in np.arange(0.0, 2.0, 0.005)]
    assert estimates[0][1] == 0.0
    assert max(abs(s - w) for w, s in estimates) <= 0.002


def test_an_arm_at_4x_found_after_a_stall_at_the_start_is_on_the_path(default_plan):
    """A controller at 4x and a loop that stalls 0.1 s right after its first sample: the arm is then 0.42 s into
    the default path, beyond the window around the pace-1 prediction, whose last samples (where the plan barely
    moves) are all tied with the nearest. The window grows on through them: the arm is found on the path (a
    residual under 0.2 mrad; 4.1 mrad, a tracking stop, when ties ended the search), and the estimate is within
    2 ms of it from then on."""
    t, q = default_plan.t - default_plan.t[0], default_plan.q[:, :6]
    tracker = ProgressTracker(t, q)
    tracker.update(q[0], 0.0)
    residuals, errors = [], []
    for w in np.arange(0.105, 0.4, 0.005):
        s = tracker.update(_on_plan(t, q, 4.0 * w), w)
        residuals.append(tracker.residual)
        errors.append(abs(s - 4.0 * w))
    assert max(residuals) < 2e-4
    assert max(errors) <= 0.002


def test_an_arm_ahead_of_the_window_is_found_on_the_path_not_called_off_it():
    """The arm read 0.3 s of plan ahead of the prediction (a controller at 4x seen through a 75 ms gap, before its
    pace is fitted): found on the plan within 1 ms of where it is, no residual. One off the plan by 3 mrad still
    shows its 3 mrad; once the pace is fitted the window does not grow: one 0.3 s behind the prediction (an arm
    that stopped) or 0.3 s ahead of it is off the path."""
    t = np.arange(0.0, 5.0, 0.002)
    q = np.stack([0.2 * t + 0.01 * k * np.sin(t) for k in range(6)], axis=1)  # every joint moving
    tracker = ProgressTracker(t, q)
    assert abs(tracker.update(q[0], 0.0)) <= 1e-3
    s_true = 0.3 + 0.075  # pace 1 predicts 0.075 s: the arm is 0.3 s past it
    at = _on_plan(t, q, s_true)
    assert abs(tracker.update(at, 0.075) - s_true) <= 1e-3 and tracker.residual <= 1e-6
    off = at + np.array([3e-3, -3e-3, 0, 0, 0, 0])  # across the path (joints 1 and 2 move alike along it)
    tracker.update(off, 0.08)
    assert abs(tracker.residual - 3e-3) <= 3e-4
    tracker = ProgressTracker(t, q)
    for k in range(0, 1001, 5):  # along the plan at pace 1 to s = 2.0
        tracker.update(q[k], t[k])
    assert abs(tracker.rate() - 1.0) <= 1e-3
    assert tracker.fitted
    tracker.update(q[1000 - 150], 2.01)  # 0.3 s back
    assert tracker.residual >= 0.2 * 0.25
    tracker.update(q[1000 + 150], 2.02)  # 0.3 s ahead
    assert tracker.residual >= 0.2 * 0.1


def test_a_wrist_read_after_the_arm_is_judged_at_the_arms_time():
    """The wrist read 20 ms (of plan time) after the arm: a wrist on the plan at its own read is put on the plan
    at the arm's; one 1 mrad off stays 1 mrad off; the arm's joints are untouched."""
    from suturecli.hardware.run_loop import wrist_at_arm_time

    t_plan = np.linspace(0.0, 10.0, 1001)
    plan_q = np.zeros((1001, 8))
    plan_q[:, 0] = 0.01 * t_plan
    plan_q[:, 6], plan_q[:, 7] = 0.3 * t_plan, -0.2 * t_plan
    q_arm = plan_q[300, :6]  # at s = 3.0
    on_plan_later = np.concatenate([q_arm, [0.3 * 3.02, -0.2 * 3.02]])
    assert np.allclose(wrist_at_arm_time(on_plan_later, 3.0, 0.02, t_plan, plan_q), plan_q[300], atol=1e-12)
    off = on_plan_later + np.array([0, 0, 0, 0, 0, 0, 1e-3, -1e-3])
    aligned = wrist_at_arm_time(off, 3.0, 0.02, t_plan, plan_q)
    assert np.allclose(aligned[6:] - plan_q[300, 6:], [1e-3, -1e-3], atol=1e-12)
    assert np.array_equal(aligned[:6], q_arm)
    assert wrist_at_arm_time(off, 3.0, 0.0, t_plan, plan_q) is off  # read together: nothing to carry
