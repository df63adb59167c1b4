"""What a `kill -9` of `suture run` leaves of its run.csv: rows lost at the end, torn lines (issue 20 item 3).

`suture run` runs in a subprocess against an emulator of this process (127.0.0.1). While it runs,
run.csv's tail is polled every POLL_S: each new last row's `t_s` against the time it was first seen
gives the run's clock origin on CLOCK_MONOTONIC (the same clock in every process) to within the smallest
lag of a row seen (`lag_bound_s`: a row period plus a poll). At plan time kill_plan_s the run is killed
with SIGKILL; the rows lost are the time from the last row in the file to the kill.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import NamedTuple

POLL_S = 0.002


class LogKill(NamedTuple):
    """run.csv after a kill."""

    rows: int  # whole data rows in the file
    torn: int  # lines with the wrong number of cells, or a last line without its newline
    lost_s: float  # from the last row in the file to the kill (at least; up to lag_bound_s more)
    lag_bound_s: float  # how late the clock origin can be: the row period plus a poll
    row_period_s: float  # median time between rows

    @property
    def rows_lost(self) -> int:
        return max(0, round(self.lost_s / self.row_period_s)) if self.row_period_s > 0 else 0


def _tail(path: Path, size_hint: int = 4096) -> tuple[str | None, int]:
    """(last whole line, file size), or (None, 0) before the first row."""
    try:
        with path.open("rb") as fh:
            size = fh.seek(0, os.SEEK_END)
            fh.seek(max(0, size - size_hint))
            lines = fh.read().decode("utf-8", errors="replace").split("\n")[:-1]
    except FileNotFoundError:
        return None, 0
    return (lines[-1] if len(lines) >= 2 or size > size_hint else None), size


def log_kill_trial(run_args: list[str], out: Path, kill_plan_s: float, timeout_s: float = 180.0) -> LogKill:
    """Start `suture run_args... --out out`, SIGKILL it once run.csv reaches plan time kill_plan_s; what is left."""
    exe = str(Path(sys.executable).with_name("suture"))
    log = Path(out) / "run.csv"
    Path(out).mkdir(parents=True, exist_ok=True)
    err = (Path(out) / "stderr.txt").open("w+", encoding="utf-8")
    proc = subprocess.Popen([exe, *run_args, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=err)
    origin, seen, killed_at = float("inf"), None, None
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(POLL_S)
            last, _ = _tail(log)
            now = time.monotonic()
            if last is None or last == seen:
                continue
            seen = last
            cells = last.split(",")
            if len(cells) < 3:
                continue
            origin = min(origin, now - float(cells[0]))
            if cells[1] != "approach" and float(cells[2]) >= kill_plan_s:
                os.kill(proc.pid, signal.SIGKILL)
                killed_at = time.monotonic()
                break
        if killed_at is None:
            proc.poll() is None and proc.kill()
            proc.wait(10)
            err.seek(0)
            said = err.read().strip().splitlines()
            raise RuntimeError(f"suture run ended (exit {proc.returncode}) or timed out before plan t = {kill_plan_s} s"
                               f": {said[-1] if said else ''}")
    finally:
        if proc.poll() is None and killed_at is None:
            proc.kill()
        proc.wait(10)
        err.close()
    data = log.read_bytes().decode("utf-8", errors="replace")
    lines = data.split("\n")
    width = len(lines[0].split(","))
    body, cut = lines[1:-1], lines[-1]
    torn = sum(len(line.split(",")) != width for line in body) + (cut != "")
    t = [float(line.split(",")[0]) for line in body if len(line.split(",")) == width]
    gaps = sorted(b - a for a, b in itertools.pairwise(t))
    period = gaps[len(gaps) // 2] if gaps else 0.0
    return LogKill(len(t), torn, killed_at - origin - t[-1], period + POLL_S, period)
