"""The figure convention: decimation keeps every extreme, errors in mm with their limit, joint limits in view."""

from __future__ import annotations

import itertools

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


def test_plot_series_draws_every_buckets_minimum_and_maximum():
    """A long noisy series with one-sample spikes is drawn through at most two points a bucket, and each
    bucket's smallest and largest sample (so every spike, up or down) is among them."""
    from suturecli.figures.kit import SCREEN_BUCKETS, plot_series

    rng = np.random.default_rng(3)
    t = np.arange(224_000) * 1e-3
    y = rng.normal(size=len(t))
    y[[17, 100_003, 223_999]] = [40.0, -25.0, 60.0]
    ax = new_figure((6, 3)).add_subplot()
    line = plot_series(ax, t, y, lw=0.5, label="y")
    td, yd = line.get_xdata(), line.get_ydata()
    assert len(td) <= 2 * SCREEN_BUCKETS and np.all(np.diff(td) > 0) and line.get_label() == "y"
    drawn = dict(zip(td.tolist(), yd.tolist()))
    edges = np.linspace(0, len(t), SCREEN_BUCKETS + 1).astype(int)
    for a, b in itertools.pairwise(edges):
        for k in (a + int(np.argmin(y[a:b])), a + int(np.argmax(y[a:b]))):
            assert drawn[t[k]] == y[k]


def test_plan_figures_draw_no_line_of_every_sample(default_plan, tmp_path, monkeypatch):
    """Every line of every plan figure has at most a screen's worth of points (the plan has tens of
    thousands of samples), and all five PNGs are written."""
    from matplotlib.figure import Figure

    from suturecli.figures.kit import SCREEN_BUCKETS, SCREEN_POINTS
    from suturecli.figures.plan_figures import PLAN_FIGURES, plan_figure_jobs
    from suturecli.model.kinematics import Kinematics
    from suturecli.workflows.plan_job import plan_summary

    _, trace, tip_err, in_body = plan_summary(default_plan, Kinematics(default_plan.robot))
    longest = []
    savefig = Figure.savefig

    def measured(fig, *args, **kwargs):
        longest.append(max(len(line.get_xdata()) for ax in fig.axes for line in ax.get_lines()))
        return savefig(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", measured)
    paths = [draw() for _, draw in plan_figure_jobs(default_plan, trace.shaft(), tip_err, in_body, tmp_path)]
    assert [p.name for p in paths] == list(PLAN_FIGURES) and all(p.stat().st_size > 0 for p in paths)
    assert len(default_plan.t) > 10 * SCREEN_BUCKETS
    assert max(longest) <= max(2 * SCREEN_BUCKETS, SCREEN_POINTS) + 1
