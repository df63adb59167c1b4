"""Figures drawn in a forked child and the parent: every figure written, in order, whatever the child does."""

from __future__ import annotations

import os
import sys

import pytest

from suturecli.figures.pool import FigureDrawing, start_figures

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="the child is forked on Linux only")


def _writer(path, fail_in_child: bool = False):
    parent = os.getpid()

    def draw():
        if fail_in_child and os.getpid() != parent:
            raise RuntimeError("drawing failed in the child")
        path.write_text(str(os.getpid()))
        return path

    return draw


def test_child_draws_its_share_and_paths_come_back_in_job_order(tmp_path):
    """With two processes the child draws part of the figures; all are written and returned in job order."""
    paths = [tmp_path / f"f{k}.png" for k in range(5)]
    jobs = [(cost, _writer(p)) for cost, p in zip([2.0, 1.0, 1.1, 1.0, 0.6], paths)]
    drawn = start_figures(jobs, parallel=True).finish()
    assert drawn == paths
    pids = {p.read_text() for p in paths}
    assert str(os.getpid()) in pids and len(pids) == 2


def test_the_costliest_figure_goes_to_the_child_and_the_loads_balance():
    """Longest first into the emptier bin: the child starts the most expensive figure; neither bin exceeds half + the largest."""
    costs = [0.6, 2.0, 1.1, 1.0, 1.15]
    drawing = FigureDrawing([(c, lambda: None) for c in costs], parallel=True)
    child, parent = drawing._theirs, drawing._mine
    assert 1 in child and sorted(child + parent) == list(range(5))
    assert abs(sum(costs[k] for k in child) - sum(costs[k] for k in parent)) <= max(costs)


def test_a_failing_child_is_redrawn_here(tmp_path):
    """A figure that fails in the child is drawn by the parent: nothing is missing."""
    paths = [tmp_path / f"f{k}.png" for k in range(4)]
    jobs = [(1.0, _writer(p, fail_in_child=True)) for p in paths]
    assert start_figures(jobs, parallel=True).finish() == paths
    assert {p.read_text() for p in paths} == {str(os.getpid())}


def test_serial_draws_everything_here(tmp_path):
    """parallel=False draws every figure in this process, in order."""
    paths = [tmp_path / f"f{k}.png" for k in range(3)]
    assert start_figures([(1.0, _writer(p)) for p in paths], parallel=False).finish() == paths
    assert {p.read_text() for p in paths} == {str(os.getpid())}


def test_finish_frees_the_reference_cycles_its_figures_left(tmp_path):
    """A figure is a web of reference cycles holding what it was drawn from: once `finish` returns, the data
    of the figures this process drew is freed, not left for the collector's next full pass."""
    import gc
    import weakref

    class Data:  # stands for a plan's traces, held by a drawn figure's cycles
        pass

    data = Data()
    alive = weakref.ref(data)

    def draw(d=[data]):  # noqa: B006 - the job holds the data as a figure function's closure does
        cycle: list = [d.pop()]
        cycle.append(cycle)  # the figure's artists refer to each other

    gc.disable()
    try:
        del data
        FigureDrawing([(1.0, draw)], parallel=False).start().finish()
        assert alive() is None
    finally:
        gc.enable()
