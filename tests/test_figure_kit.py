"""The figure convention: decimation keeps every extreme, errors in mm with their limit, joint limits in view."""

from __future__ import annotations

import numpy as np

from suturecli.figures.kit import draw_joints, envelope, error_panel, new_figure


def test_envelope_keeps_the_extremes_of_every_bucket_in_time_order():
    """A 1e6-sample series with one spike is cut to ~3000 points that keep the spike and the minimum."""
    t = np.linspace(0.0, 10.0, 1_000_000)
    y = np.sin(t)
    y[123_457] = 50.0
    y[800_001] = -7.0
    td, yd = envelope(t, y)
    assert len(td) <= 3000 and np.all(np.diff(td) > 0)
    assert yd.max() == 50.0 and yd.min() == -7.0


def test_short_series_are_drawn_as_they_are():
    """A series shorter than two points a bucket is not decimated."""
    t = np.arange(10.0)
    assert envelope(t, t ** 2)[1].tolist() == (t ** 2).tolist()


def test_error_panel_is_in_mm_on_a_log_axis_with_the_limit_in_view():
    """An error of a few um against a 0.05 mm limit: log axis in mm spanning both, the limit line drawn."""
    fig = new_figure((6, 3))
    ax = fig.add_subplot()
    t = np.linspace(0.0, 1.0, 100)
    error_panel(ax, t, 3e-6 + 1e-6 * np.sin(t), 5e-5, "tip error")
    lo, hi = ax.get_ylim()
    assert ax.get_yscale() == "log" and lo <= 2e-3 and hi >= 0.05
    assert any(np.allclose(line.get_ydata(), 0.05) for line in ax.get_lines())
    assert ax.get_ylabel() == "tip error [mm]"


def test_every_joint_panel_shows_both_limits_and_its_margin():
    """Joints far from their limits still get panels whose y range holds both limits; titles give margins."""
    lower, upper = -np.radians([270, 180, 155, 180, 180, 270, 80, 80]), np.radians([270, 180, 155, 180, 180, 270, 80, 80])
    t = np.linspace(0.0, 1.0, 50)
    q = np.zeros((50, 8))
    q[:, 6] = np.radians(70.0) * t  # wrist pitch reaches 70 deg: 10 deg margin, the least
    fig = draw_joints(t, [("planned", q, {})], lower, upper, "test")
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert len(panels) == 8
    for ax, lo, hi in zip(panels, np.degrees(lower[[0, 4, 1, 5, 2, 6, 3, 7]]), np.degrees(upper[[0, 4, 1, 5, 2, 6, 3, 7]])):
        y0, y1 = ax.get_ylim()
        assert y0 < lo and y1 > hi
    pitch = next(ax for ax in panels if "wrist_pitch" in ax.get_title())
    assert "margin 10.0 deg" in pitch.get_title() and "least" in pitch.get_title()
