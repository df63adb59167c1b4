"""CSV files and JSON summaries (units in the column names; deterministic formatting; written atomically)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import CSV_CHUNK_ROWS, atomic_path, write_text_atomic
from .row_writer import FMT, RowWriter

__all__ = ["FMT", "JOINT_COLUMNS", "TIP_COLUMNS", "RowWriter", "atomic_path", "json_ready", "plan_csv_header",
           "write_csv", "write_summary", "write_text_atomic"]

JOINT_COLUMNS = [f"q{i}" for i in range(1, 9)]
TIP_COLUMNS = ["tip_x_m", "tip_y_m", "tip_z_m"]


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
    """Write numeric columns (each (N,) or (N, k)) then text columns under header, atomically (`atomic_path`).

    %.12g keeps 1e-12 relative precision; text columns (e.g. `phase`) come last, one string per row. Rows
    are formatted and written CSV_CHUNK_ROWS at a time, so a long plan never exists as one string.
    """
    blocks = [np.asarray(c).reshape(len(c), -1) for c in columns]
    n = len(blocks[0]) if blocks else 0
    width = sum(b.shape[1] for b in blocks)
    if width + len(text) != len(header):
        raise ValueError(f"{path.name}: {width + len(text)} columns for {len(header)} names")
    row_fmt = ",".join([FMT] * width)
    with atomic_path(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for a in range(0, n, CSV_CHUNK_ROWS):
            b = min(n, a + CSV_CHUNK_ROWS)
            chunk = np.column_stack([blk[a:b].astype(float) for blk in blocks])
            tails = [",".join(cells) for cells in zip(*(col[a:b] for col in text))] if text else None
            # np.savetxt's own row format (fmt % tuple(row)): the bytes are those it wrote in one piece
            lines = [row_fmt % tuple(row) for row in chunk]
            if tails is not None:
                lines = [f"{r},{t}" for r, t in zip(lines, tails)]
            fh.write("\n".join(lines) + "\n")


def plan_csv_header() -> list[str]:
    """Columns of plan.csv (units in the names; joints q1..q8 in rad)."""
    return ["t_s", *JOINT_COLUMNS, *TIP_COLUMNS, "tip_error_m", "rcm_error_m", "in_body", "phase"]


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    """summary.json, keys in insertion order, floats as Python repr (round-trips exactly)."""
    write_text_atomic(path, json.dumps(json_ready(summary), indent=2, allow_nan=False) + "\n")
