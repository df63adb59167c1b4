"""reports.progress.ProgressBar: draws, prints above itself, and leaves the process single-threaded when it stops."""

from __future__ import annotations

import io
import threading

from rich.console import Console

from suturecli.reports.progress import ProgressBar


def _console() -> tuple[Console, io.StringIO]:
    buf = io.StringIO()
    return Console(file=buf, force_terminal=True, width=100, color_system=None), buf


def test_counting_bar_draws_its_count_note_and_lines_above_it() -> None:
    console, buf = _console()
    bar = ProgressBar("ports", note="{task.fields[feasible]} feasible", refresh_per_second=50, console=console)
    bar.start(3, feasible=0)
    bar.update(advance=1, feasible=1)
    bar.print("[red]error[/red]  trocar [0.7, 0.0, 0.2]: boom")
    bar.update(advance=1, feasible=1)
    bar.progress.refresh()
    bar.stop()
    text = buf.getvalue()
    assert "error  trocar [0.7, 0.0, 0.2]: boom" in text
    assert "2/3" in text and "1 feasible" in text and "ports" in text


def test_sim_callback_ends_the_bar_and_its_thread_at_the_last_step() -> None:
    """figures.pool forks only a single-threaded process: after the last step no thread of the bar is left."""
    before = threading.active_count()
    console, _ = _console()
    with ProgressBar("sim t", percent=True, refresh_per_second=5, console=console) as bar:
        bar.start(1)
        assert threading.active_count() == before + 1
        for k in range(0, 1001, 250):
            bar(k, 1000)
        assert threading.active_count() == before  # joined inside the callback, before the with block ends
        assert not bar.progress.live.is_started
    assert threading.active_count() == before


def test_a_bar_never_started_writes_nothing_and_stops_twice() -> None:
    console, buf = _console()
    bar = ProgressBar("batch", console=console)
    bar.stop()
    bar.stop()
    assert buf.getvalue() == ""
    bar.start(2)
    bar.stop()
    bar.stop()
    assert all(t.name != "progress-bar" for t in threading.enumerate())
