"""A command's figures drawn in two processes at once, overlapping the CSV and summary writing.

Drawing and encoding the PNGs is most of a command's time (issue 13: about 3 s of `suture plan` on the
three-throw task), all of it in matplotlib's single-threaded Agg code. On a machine with a second core a
forked child draws about half of them (by cost) while the parent writes the CSV and summary and draws the
rest. A fork shares the plan and the results without pickling. Inside batch workers (pool and Dask worker
processes, which share the cores with their siblings already), in a process with a second thread, without
fork, or on one core, everything is drawn in order in this process. If the child fails, the parent draws
its figures too, so every figure is always written.
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

FigureJob = tuple[float, Callable[[], "Path | None"]]  # (relative drawing cost, draw it and return its path)


def _fork_pays() -> bool:
    # Only a single-threaded process forks: another thread could hold a lock (logging, a console, a font
    # cache) at the fork, which the child would then wait on for ever.
    # A batch or Dask worker (a multiprocessing child) already shares the cores with its siblings.
    return (sys.platform == "linux" and (os.cpu_count() or 1) > 1 and threading.active_count() == 1
            and multiprocessing.parent_process() is None)


def _draw(jobs: list[Callable[[], Path | None]]) -> list[Path | None]:
    return [draw() for draw in jobs]


def _child(jobs: list[Callable[[], Path | None]], conn: Any) -> None:
    try:
        conn.send([None if p is None else str(p) for p in _draw(jobs)])
    except Exception:  # noqa: BLE001 - the parent draws them again and reports the error in one line
        conn.send(None)
    conn.close()


class FigureDrawing:
    """Figures being drawn: `start` hands the child its share, `finish` draws the rest and waits."""

    def __init__(self, jobs: list[FigureJob], parallel: bool | None = None) -> None:
        self._jobs = [draw for _, draw in jobs]
        self._mine: list[int] = list(range(len(jobs)))
        self._theirs: list[int] = []
        self._proc: Any = None
        self._conn: Any = None
        if (_fork_pays() if parallel is None else parallel) and len(jobs) > 1:
            # Longest first into the emptier of two bins (the child's first: it starts at once).
            loads = [0.0, 0.0]
            bins: list[list[int]] = [[], []]
            for k in sorted(range(len(jobs)), key=lambda k: -jobs[k][0]):
                b = 0 if loads[0] <= loads[1] else 1
                bins[b].append(k)
                loads[b] += jobs[k][0]
            self._theirs, self._mine = sorted(bins[0]), sorted(bins[1])

    def start(self) -> FigureDrawing:
        """Fork the child that draws its share (nothing happens in the serial case)."""
        if self._theirs:
            ctx = multiprocessing.get_context("fork")
            self._conn, child_conn = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_child, args=([self._jobs[k] for k in self._theirs], child_conn),
                                     daemon=True)
            self._proc.start()
            child_conn.close()
        return self

    def finish(self) -> list[Path]:
        """Draw this process's share, wait for the child's (redrawing it here if the child failed); the paths."""
        out: dict[int, Path | None] = dict(zip(self._mine, _draw([self._jobs[k] for k in self._mine])))
        # A drawn figure is a web of reference cycles (artists, the canvas and its pixels, the parse errors of
        # mathtext tick labels with the frames that drew them, and through those frames the plan's traces):
        # freed now, while the child still draws, not at the collector's next full pass (a 20-throw plan's
        # view.html would read its log on top of 60 MB of them).
        gc.collect()
        if self._theirs:
            got: list[str | None] | None = None
            try:
                got = self._conn.recv()
            except (EOFError, OSError):
                got = None
            self._proc.join()
            if got is None or self._proc.exitcode != 0:
                got = [None if p is None else str(p) for p in _draw([self._jobs[k] for k in self._theirs])]
            out.update({k: None if p is None else Path(p) for k, p in zip(self._theirs, got)})
        return [p for _, p in sorted(out.items()) if p is not None]


    def abandon(self) -> None:
        """Stop the child without waiting for its figures (the command failed; the files written stay)."""
        if self._proc is not None and self._proc.is_alive():
            self._proc.terminate()
        if self._proc is not None:
            self._proc.join()
        self._theirs = []


def start_figures(jobs: list[FigureJob], parallel: bool | None = None) -> FigureDrawing:
    """Start drawing `jobs`; call `finish()` on the result after the other work."""
    return FigureDrawing(jobs, parallel).start()
