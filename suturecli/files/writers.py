"""CSV logs and JSON summaries (units in the column names; deterministic formatting)."""

from __future__ import annotations

import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from typing_extensions import Self

JOINT_COLUMNS = [f"q{i}" for i in range(1, 9)]
TIP_COLUMNS = ["tip_x_m", "tip_y_m", "tip_z_m"]
FMT = "%.12g"


def json_ready(value: Any, *, null_non_finite: bool = False) -> Any:
    """`value` in plain JSON types, for every JSON file and summary the project writes or returns.

    Dicts (keys kept, in order), lists and tuples (as lists) are converted item by item; numpy scalars become
    Python numbers (json cannot serialise them) and numpy arrays lists. With null_non_finite, NaN and +-inf
    (the figures of a diverged run) become None, JSON's null: JSON has no NaN. Anything else is returned as it is.
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()  # nested lists of Python numbers (a number for a 0-d array)
    if isinstance(value, dict):
        return {k: json_ready(v, null_non_finite=null_non_finite) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v, null_non_finite=null_non_finite) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if null_non_finite and isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_csv(path: Path, header: list[str], columns: list[np.ndarray], text: Sequence[Sequence[str]] = ()) -> None:
    """Write numeric columns (each (N,) or (N, k)) then text columns under header.

    %.12g keeps 1e-12 relative precision; text columns (e.g. `phase`) come last, one string per row.
    """
    data = np.column_stack([np.asarray(c, dtype=float).reshape(len(c), -1) for c in columns])
    if data.shape[1] + len(text) != len(header):
        raise ValueError(f"{path.name}: {data.shape[1] + len(text)} columns for {len(header)} names")
    if not text:
        np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt=FMT)
        return
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", fmt=FMT)
    rows = buf.getvalue().splitlines()
    tails = [",".join(cells) for cells in zip(*text)]
    with path.open("w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        fh.writelines(f"{r},{t}\n" for r, t in zip(rows, tails))


def plan_csv_header() -> list[str]:
    """Columns of plan.csv (units in the names; joints q1..q8 in rad)."""
    return ["t_s", *JOINT_COLUMNS, *TIP_COLUMNS, "tip_error_m", "rcm_error_m", "in_body", "phase"]


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    """summary.json, keys in insertion order, floats as Python repr (round-trips exactly)."""
    path.write_text(json.dumps(json_ready(summary), indent=2, allow_nan=False) + "\n", encoding="utf-8")


class RowWriter:
    """Append CSV rows as they arrive and flush each one (a crash loses nothing).

    The file is opened at the first row, so a run refused before it moves leaves an earlier log as it
    was; the folder's writability is checked at once (without touching an existing file).
    """

    def __init__(self, path: Path, header: list[str], append: bool = False) -> None:
        """A new file with `header`, or (append) more rows for an existing one that has this header."""
        self.path = path
        self._header = ",".join(header)
        self.width = len(header)
        self._append = append and path.is_file() and path.stat().st_size > 0
        if self._append:
            with path.open(encoding="utf-8") as fh:
                first = fh.readline().rstrip("\r\n")
            if first != self._header:
                raise ValueError(f"{path}: its header is not {self._header}")
        existed = path.exists()
        path.open("a", encoding="utf-8").close()  # raises OSError now if the folder or file is not writable
        if not existed:
            path.unlink()
        self._fh: IO[str] | None = None

    def write(self, row: np.ndarray | list[float | str]) -> None:
        """One row: numbers as %.12g, strings (e.g. the phase) as they are."""
        if self._fh is None:
            self._fh = self.path.open("a" if self._append else "w", encoding="utf-8", newline="")
            if not self._append:
                self._fh.write(self._header + "\n")
        self._fh.write(",".join(v if isinstance(v, str) else FMT % v for v in row) + "\n")
        self._fh.flush()

    def close(self) -> None:
        if self._fh is not None and not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
