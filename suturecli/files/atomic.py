"""Result files written whole or not at all: a temporary name in the same folder, then os.replace.

A reader (a script polling the folder, a batch collector, a crash) sees either the earlier file or the
complete new one, never half of one: the temporary file is a hidden sibling (`.STEM.PID.K.tmp.SUFFIX`, same
file system, so the rename is atomic), flushed to disk before the rename. A full disk or a read-only
folder is one OutputError naming the file; the temporary file is removed, an earlier file of that name
and the files written before it are kept.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Iterator
from pathlib import Path

from ..errors import OutputError

CSV_CHUNK_ROWS = 4096  # rows formatted and written at a time (a few MB of text at most)
_COUNTER = itertools.count()  # distinct temporary names for writers in threads of one process


def cannot_write(path: Path, exc: OSError) -> OutputError:
    """The one-line error of a file that could not be written."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return OutputError(f"{path}: cannot write ({reason}); the files written before it are kept")


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside `path`; when the block ends, move what was written there onto `path`.

    Raises OutputError (exit 1) for an OSError of the block or the rename; an exception of the block
    leaves `path` untouched and removes the temporary file.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{next(_COUNTER)}.tmp{path.suffix}")  # suffix kept for readers
    try:
        yield tmp
        _sync(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise cannot_write(path, exc) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def _sync(path: Path) -> None:
    # The data reaches the disk before the name does: after a power loss the file is the old or the new one.
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes_atomic(path: Path | str, data: bytes) -> Path:
    """Replace `path` by `data` atomically (see `atomic_path`); returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: Path | str, text: str) -> Path:
    """Replace `path` by UTF-8 `text` atomically, newlines as given (see `atomic_path`); returns the path."""
    with atomic_path(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as fh:
        fh.write(text)
    return Path(path)
