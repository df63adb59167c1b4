"""Progress along the plan from measured joints, and the disc drives' lag (hardware/progress.py)."""

from __future__ import annotations

import numpy as np

from suturecli.hardware.plan_tracker import DiscLag, ProgressTracker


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
