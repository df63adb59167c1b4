"""A CSV log written while the control loop runs: whole lines, at most FLUSH_S behind, never in its way.

The loop only formats its row and appends it to a queue (no system call). A writer thread hands the
queued lines to the kernel every FLUSH_S in one os.write of whole lines; the write releases the GIL, so
a slow disk delays the file, not the loop. A `kill -9` of the process therefore loses at most the rows of
the last FLUSH_S (plus the thread's wake-up) and leaves whole lines: the kernel can cut a write short only
at a page boundary when a fatal signal arrives inside it, and an appending writer (`suture run --recover`)
first drops such a cut line. A write that fails (a full disk) is kept as `error`: the next `write` raises
LogWriteError, so a run stops the robot; the rows already written stay.
"""

from __future__ import annotations

import collections
import errno
import os
import threading
from pathlib import Path

import numpy as np
from typing_extensions import Self

from ..errors import LogWriteError

FLUSH_S = 0.02  # the most a kill -9 can lose of the log, less the writer thread's wake-up [s]
FMT = "%.12g"


class RowWriter:
    """Append CSV rows as they arrive; a thread writes them out every `flush_s` (see the module doc).

    The file is opened at the first row, so a run refused before it moves leaves an earlier log as it
    was; the folder's writability is checked at once (without touching an existing file).
    """

    def __init__(self, path: Path, header: list[str], append: bool = False, flush_s: float = FLUSH_S) -> None:
        """A new file with `header`, or (append) more rows for an existing one that has this header."""
        self.path = Path(path)
        self._header = ",".join(header)
        self.width = len(header)
        self.flush_s = flush_s
        self._append = append and self.path.is_file() and self.path.stat().st_size > 0
        if self._append:
            with self.path.open(encoding="utf-8") as fh:
                first = fh.readline().rstrip("\r\n")
            if first != self._header:
                raise ValueError(f"{self.path}: its header is not {self._header}")
        existed = self.path.exists()
        self.path.open("a", encoding="utf-8").close()  # raises OSError now if the folder or file is not writable
        if not existed:
            self.path.unlink()
        self._fd: int | None = None
        self._queue: collections.deque[str] = collections.deque()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()  # one drain at a time: lines reach the file in order
        self.error: OSError | None = None

    def write(self, row: np.ndarray | list[float | str]) -> None:
        """Queue one row: numbers as %.12g, strings (e.g. the phase) as they are. Raises LogWriteError once a
        write has failed."""
        if self.error is not None:
            raise self._failure()
        if self._fd is None:
            self._open()
        self._queue.append(",".join(v if isinstance(v, str) else FMT % v for v in row) + "\n")

    def flush(self) -> None:
        """Write every queued row now (from the caller's thread)."""
        if self._fd is not None:
            self._drain()

    def close(self) -> None:
        """Write what is queued, sync the file and close it. Raises LogWriteError if a write failed."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        if self._fd is not None:
            self._drain()
            try:
                os.fsync(self._fd)
            except OSError as exc:
                self.error = self.error or exc
            os.close(self._fd)
            self._fd = None
        if self.error is not None:
            raise self._failure()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        try:
            self.close()
        except LogWriteError:
            if exc_type is None:  # never hide the exception that is already on its way
                raise

    def _open(self) -> None:
        flags = os.O_WRONLY | os.O_CREAT | (os.O_APPEND if self._append else os.O_TRUNC)
        self._fd = os.open(self.path, flags, 0o666)
        if self._append:
            _drop_cut_line(self._fd, self.path)
        else:  # the header at once: from its opening on the file says what its columns are
            os.write(self._fd, (self._header + "\n").encode("utf-8"))
        self._thread = threading.Thread(target=self._run, name=f"log-{self.path.name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.flush_s):
            self._drain()

    def _drain(self) -> None:
        with self._lock:
            self._drain_locked()

    def _drain_locked(self) -> None:
        lines = []
        while self._queue:  # deque.popleft is atomic: the loop may append meanwhile
            lines.append(self._queue.popleft())
        if not lines or self.error is not None or self._fd is None:
            return
        data = "".join(lines).encode("utf-8")
        try:
            while data:
                data = data[os.write(self._fd, data):]
        except OSError as exc:
            self.error = exc

    def _failure(self) -> LogWriteError:
        exc = self.error or OSError(errno.EIO, "write failed")
        reason = exc.strerror or str(exc)
        return LogWriteError(f"{self.path}: cannot write ({reason}); the rows before are kept")


def _drop_cut_line(fd: int, path: Path) -> None:
    """Truncate a last line without its newline (a write cut short by a kill) before appending."""
    size = os.fstat(fd).st_size
    if size == 0:
        return
    with path.open("rb") as fh:
        fh.seek(max(0, size - 65536))
        tail = fh.read()
    if tail.endswith(b"\n"):
        return
    cut = tail.rfind(b"\n")
    if cut >= 0:
        os.ftruncate(fd, size - len(tail) + cut + 1)
