"""Write a batch row's output files under DIR/<run>/ (on the client, or on a local worker directly)."""

from __future__ import annotations

from pathlib import Path, PurePosixPath

from ..errors import TaskError
from ..files.atomic import write_bytes_atomic, write_text_atomic
from .records import Outcome

STALE = ("summary.json", "error.txt", "traceback.txt")


def prepare_run_folder(folder: Path) -> None:
    """Create DIR/<run>/ and drop the record files of an earlier batch, which would mislead."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in STALE:
        (folder / name).unlink(missing_ok=True)


def _safe_name(name: str) -> Path:
    # Files come back from workers we do not control: never write outside the run folder.
    rel = PurePosixPath(name)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts:
        raise TaskError(f"refusing output file name {name!r} from a worker")
    return Path(*rel.parts)


def write_outcome(folder: Path, outcome: Outcome) -> None:
    """The outcome's files under `folder`, plus error.txt (the one-line message) for an error row."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in outcome.files.items():
        path = folder / _safe_name(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, data)
    if outcome.status == "error":
        write_text_atomic(folder / "error.txt", outcome.message + "\n")
