"""run.csv's writer: whole lines, at most FLUSH_S behind the loop, a kill -9 costs only the last rows,
a full disk stops the run with the rows before kept (issue 20 item 3)."""

from __future__ import annotations

import errno
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time

import pytest

from suturecli.errors import LogWriteError
from suturecli.files import row_writer
from suturecli.files.row_writer import FLUSH_S, RowWriter

HEADER = ["t_s", "phase", "x"]


def _lines(path):
    return path.read_bytes().decode("utf-8").split("\n")


def test_rows_reach_the_file_within_the_flush_period_and_the_loop_never_waits(tmp_path):
    path = tmp_path / "run.csv"
    with RowWriter(path, HEADER) as log:
        t0 = time.perf_counter()
        for k in range(2000):
            log.write([k * 1e-3, "suture", k / 3])
        per_row = (time.perf_counter() - t0) / 2000
        deadline = time.monotonic() + 10 * FLUSH_S + 2.0  # the thread's period, with room for a loaded machine
        while len(_lines(path)) < 2002 and time.monotonic() < deadline:
            time.sleep(FLUSH_S / 4)
        seen = _lines(path)
    assert seen[0] == "t_s,phase,x" and len(seen) == 2002 and seen[-1] == ""  # every row, each ending in \n
    assert seen[1 + 1999] == f"1.999,suture,{1999 / 3:.12g}"
    assert per_row < 1e-3  # formatting only: no system call per row (a 1 kHz loop has 1 ms)


def test_close_writes_everything_in_order(tmp_path):
    path = tmp_path / "run.csv"
    with RowWriter(path, HEADER, flush_s=0.001) as log:
        for k in range(5000):
            log.write([float(k), "p", 0.5])
    rows = _lines(path)[1:-1]
    assert [float(r.split(",")[0]) for r in rows] == [float(k) for k in range(5000)]


def test_a_cut_last_line_is_dropped_before_appending(tmp_path):
    path = tmp_path / "run.csv"
    path.write_text("t_s,phase,x\n0,approach,1\n1,suture,2\n2,sut", encoding="utf-8")  # a write cut by a kill
    with RowWriter(path, HEADER, append=True) as log:
        log.write([3.0, "recover", 4.0])
    assert path.read_text(encoding="utf-8") == "t_s,phase,x\n0,approach,1\n1,suture,2\n3,recover,4\n"


def test_a_full_disk_raises_on_the_next_row_and_keeps_the_rows_before(tmp_path, monkeypatch):
    path = tmp_path / "run.csv"
    log = RowWriter(path, HEADER)
    log.write([0.0, "suture", 1.0])
    log.flush()
    real_write = os.write

    def full(fd, data):
        if fd == log._fd:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr(row_writer.os, "write", full)
    log.write([1.0, "suture", 2.0])
    log.flush()
    with pytest.raises(LogWriteError, match=r"run\.csv: cannot write \(No space left on device\)"):
        log.write([2.0, "suture", 3.0])
    with pytest.raises(LogWriteError):
        log.close()
    assert path.read_text(encoding="utf-8") == "t_s,phase,x\n0,suture,1\n"


CHILD = textwrap.dedent("""
    import mmap, struct, sys, time
    from suturecli.files.row_writer import RowWriter
    log = RowWriter(sys.argv[1], ["t_mono_s", "phase", "k"])
    with open(sys.argv[2], "r+b") as fh:
        last = mmap.mmap(fh.fileno(), 16)  # the latest row produced, kept by the page cache after a kill
    k = 0
    while True:  # a 1 kHz loop
        t = time.monotonic()
        log.write([t, "suture", k])
        struct.pack_into("dq", last, 0, t, k)
        k += 1
        if k == 200:
            print("running", flush=True)
        time.sleep(0.001)
""")


@pytest.mark.parametrize("trial", range(2))
def test_kill_9_loses_at_most_the_last_50_ms_of_rows_and_no_line_is_torn(tmp_path, trial):
    """A process logging at 1 kHz, killed with SIGKILL: every line whole, the rows lost are at most the last 50 ms
    of those it produced (it records the latest it produced in a shared page, which survives the kill)."""
    path, last = tmp_path / "run.csv", tmp_path / "last.bin"
    last.write_bytes(bytes(16))
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path), str(last)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "running"
        time.sleep(0.3 + 0.137 * trial)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(10)
    data = path.read_bytes()
    assert data.endswith(b"\n")
    rows = data.decode().split("\n")[1:-1]
    assert all(len(r.split(",")) == 3 for r in rows)
    ks = [int(r.split(",")[2]) for r in rows]
    assert ks == list(range(len(ks)))  # nothing missing before the end
    t_produced, k_produced = struct.unpack("dq", last.read_bytes())
    lost_s = t_produced - float(rows[-1].split(",")[0])
    assert k_produced >= ks[-1]
    assert lost_s <= 0.05, f"{k_produced - ks[-1]} rows ({lost_s * 1e3:.0f} ms) lost (load {os.getloadavg()[0]:.1f})"
