"""Recorded poses from a CSV file: joint angles q1..q8 (or other named columns) with row/column errors.

Columns are found by name in the header (case-insensitive); `q1` is in rad, `q1_deg` in degrees (one of
the two, not both).
Extra columns are ignored, blank lines and lines starting with `#` are skipped. Every bad cell is
reported as `FILE: row R (line L), column C: ...` so the user can find it in a spreadsheet.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import TaskError
from ..files.yaml_reader import read_text

MAX_CSV_BYTES = 4 << 20
JOINT_COLUMNS = ("q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8")
ANGLE_UNITS: Mapping[str, float] = {"": 1.0, "_deg": math.pi / 180.0}  # column suffix -> scale to rad


class PoseTable(NamedTuple):
    """Values of the requested columns, one row per recorded pose, in SI units (rad)."""

    values: np.ndarray  # (n, len(columns))
    columns: tuple[str, ...]
    lines: tuple[int, ...]  # file line of each row (1-based), for messages
    source: str


def _read_csv_text(path: Path) -> str:
    return read_text(path, "poses", max_bytes=MAX_CSV_BYTES, kind="CSV")


def _column_map(
    header: list[str], columns: Sequence[str], optional: Sequence[str], units: Mapping[str, float], source: str
) -> dict[str, tuple[int, float] | None]:
    """For each wanted column, (index in header, scale to SI) or None when optional and absent."""
    names = [h.strip().lower() for h in header]
    found: dict[str, tuple[int, float] | None] = {}
    for col in columns:
        hits = [(i, scale) for suffix, scale in units.items() for i, n in enumerate(names) if n == col + suffix]
        spelled = " or ".join(col + suffix for suffix in units)
        if len(hits) > 1:
            raise TaskError(f"{source}: header: column {col} appears more than once (as {spelled})")
        if hits:
            found[col] = hits[0]
        elif col in optional:
            found[col] = None
        else:
            raise TaskError(f"{source}: header: missing column {spelled}; the header has {', '.join(names)}")
    return found


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _parse_cell(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TaskError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise TaskError(f"{where}: {text.strip()} is not a finite number")
    return value


def parse_pose_csv(
    text: str,
    source: str,
    columns: Sequence[str] = JOINT_COLUMNS,
    optional: Sequence[str] = ("q7", "q8"),
    units: Mapping[str, float] = ANGLE_UNITS,
) -> PoseTable:
    """Parse CSV text into a PoseTable of `columns` (absent optional columns read as 0).

    `units` maps a column-name suffix to its scale to SI, e.g. {"": 1, "_deg": pi/180}.
    """
    lines = [
        (i + 1, line) for i, line in enumerate(text.splitlines()) if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise TaskError(f"{source}: poses file is empty (expected a header with {', '.join(columns)})")
    reader = csv.reader(io.StringIO("\n".join(line for _, line in lines)))
    rows = list(reader)
    header = rows[0]
    if header and all(_is_number(cell) for cell in header):
        raise TaskError(
            f"{source}: line {lines[0][0]} holds numbers, not a header; the first line must name the columns: "
            + " or ".join(",".join(c + suffix for c in columns[:6]) for suffix in units)
        )
    cmap = _column_map(header, columns, optional, units, source)
    values = np.zeros((len(rows) - 1, len(columns)))
    for r, (row, (line_no, _)) in enumerate(zip(rows[1:], lines[1:]), start=1):
        if len(row) != len(header):
            raise TaskError(f"{source}: row {r} (line {line_no}): {len(row)} fields, the header has {len(header)}")
        for c, col in enumerate(columns):
            spec = cmap[col]
            if spec is None:
                continue
            idx, scale = spec
            where = f"{source}: row {r} (line {line_no}), column {header[idx].strip()}"
            values[r - 1, c] = _parse_cell(row[idx], where) * scale
    return PoseTable(values, tuple(columns), tuple(n for n, _ in lines[1:]), source)


def check_joint_limits(table: PoseTable, lower: np.ndarray, upper: np.ndarray) -> None:
    """Refuse a recorded joint angle outside the URDF limits (a unit slip shows up here)."""
    for r, row in enumerate(table.values, start=1):
        for c, col in enumerate(table.columns):
            v, lo, hi = float(row[c]), float(lower[c]), float(upper[c])
            if not lo <= v <= hi:
                hint = f" (degrees? name the column {col}_deg)" if abs(v) > 2 * math.pi else ""
                raise TaskError(
                    f"{table.source}: row {r} (line {table.lines[r - 1]}), column {col}: {v:.6g} rad is outside "
                    f"the joint limits [{lo:.4f}, {hi:.4f}] rad{hint}"
                )


def read_pose_csv(
    path: Path,
    columns: Sequence[str] = JOINT_COLUMNS,
    optional: Sequence[str] = ("q7", "q8"),
    units: Mapping[str, float] = ANGLE_UNITS,
) -> PoseTable:
    """Read a poses CSV file (see parse_pose_csv)."""
    return parse_pose_csv(_read_csv_text(Path(path)), str(path), columns, optional, units)
