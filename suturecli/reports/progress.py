"""The one progress bar of the commands (sim, batch, ports): transient, on stderr, redrawn by a thread it joins.

rich's own refresh thread is only signalled to stop, never joined, so a process could still have a second
thread when `figures.pool` decides whether to fork (it forks only a single-threaded process). This bar runs
rich with auto_refresh off and redraws from a thread of its own, which `stop()` ends and joins: once the bar
has stopped, the process is single-threaded again.
"""

from __future__ import annotations

import threading
from typing import Any

from typing_extensions import Self


class ProgressBar:
    """A rich progress bar: `label`, the bar, then a percentage and the time left (`percent`) or done/total and the
    time elapsed; `note` is a rich column text such as "{task.fields[feasible]} feasible" (its fields given to
    start)."""

    def __init__(self, label: str, *, percent: bool = False, note: str | None = None,
                 refresh_per_second: float = 10.0, console: Any = None) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            ProgressColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        columns: list[ProgressColumn] = [TextColumn(label), BarColumn()]
        columns.append(TextColumn("{task.percentage:>3.0f}%") if percent else MofNCompleteColumn())
        if note is not None:
            columns.append(TextColumn(note))
        columns.append(TimeRemainingColumn() if percent else TimeElapsedColumn())
        self.progress = Progress(*columns, console=console or Console(stderr=True), transient=True,
                                 auto_refresh=False)
        self.label = label
        self._period_s = 1.0 / refresh_per_second
        self._task: Any = None
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, total: float, **fields: Any) -> None:
        """Show the bar, at 0 of `total`; `fields` fill the note's {task.fields[...]}."""
        self.progress.start()
        self._task = self.progress.add_task(self.label, total=total, **fields)
        self._done.clear()
        self._thread = threading.Thread(target=self._redraw, name="progress-bar", daemon=True)
        self._thread.start()

    def update(self, *, advance: float | None = None, completed: float | None = None, total: float | None = None,
               **fields: Any) -> None:
        """Move the bar (redrawn by the next tick)."""
        self.progress.update(self._task, advance=advance, completed=completed, total=total, **fields)

    def print(self, markup: str, soft_wrap: bool = False) -> None:
        """A line above the bar (rich markup)."""
        self.progress.console.print(markup, soft_wrap=soft_wrap)

    def __call__(self, k: int, n: int) -> None:
        """The simulation loop's callback: step k of n; at the last step the bar ends (and its thread with it)."""
        self.update(completed=k, total=n)
        if k >= n:
            self.stop()

    def stop(self) -> None:
        """End the redraw thread (joined) and remove the bar; a bar never started prints nothing."""
        if self._thread is not None:
            self._done.set()
            self._thread.join()
            self._thread = None
            self.progress.stop()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _redraw(self) -> None:
        while not self._done.wait(self._period_s):
            self.progress.refresh()
