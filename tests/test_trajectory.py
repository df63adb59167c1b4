"""The quintic time law's peak speed, the one constant every move duration is derived from."""

from __future__ import annotations

import numpy as np

from suturecli.planning.trajectory import QUINTIC_PEAK_SPEED, quintic_duration, sample_segment, time_law


def test_quintic_peak_speed_is_the_maximum_of_the_time_law_rate() -> None:
    tau = np.linspace(0.0, 1.0, 200001)
    _, du, _ = time_law(tau)
    assert QUINTIC_PEAK_SPEED == 1.875  # 15/8, exactly representable: callers' numbers are unchanged
    assert abs(float(du.max()) - QUINTIC_PEAK_SPEED) < 1e-15
    assert tau[int(du.argmax())] == 0.5


def test_a_move_timed_by_quintic_duration_peaks_at_the_speed_limit() -> None:
    """A joint move of dq timed by quintic_duration(|dq|, v) reaches v on its fastest joint and never exceeds it."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        dq, vmax = rng.uniform(-1.0, 1.0, 8), rng.uniform(0.5, 3.0, 8)
        T = float(np.max(quintic_duration(np.abs(dq), vmax)))
        t = np.linspace(0.0, T, 4001)
        s = sample_segment(np.array([0.0, 0.5, 1.0]), np.outer([0.0, 0.5, 1.0], dq), T, t)
        ratio = np.abs(s.qd).max(axis=0) / vmax
        assert abs(ratio.max() - 1.0) < 1e-6 and ratio.max() <= 1.0 + 1e-12


def test_quintic_duration_is_the_formula_it_replaced() -> None:
    rng = np.random.default_rng(4)
    d, v = rng.uniform(0.0, 2.0, 1000), rng.uniform(0.01, 3.0, 1000)
    assert np.array_equal(quintic_duration(d, v), 1.875 * d / v)
    assert quintic_duration(0.3, 0.05) == 1.875 * 0.3 / 0.05
