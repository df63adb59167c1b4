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
