"""ports.csv and summary.json of a port map: fixed row order, numbers as Python repr (byte-stable)."""

from __future__ import annotations

import csv
import io
from collections import Counter
from pathlib import Path
from typing import Any

from ..analysis.margins import SCORE_FORMULA
from ..workflows.provenance import loaded_robot, provenance_fields
from .mapping import PortRow, PortsResult

CSV_COLUMNS = (
    "x_m", "y_m", "z_m", "feasible", "reason", "joint_limit_margin_min_rad", "manipulability_min",
    "wrist_margin_min_rad", "insertion_depth_max_m",
    # beyond the fixed columns
    "u_m", "v_m", "score", "joint_limit_margin_joint", "duration_s", "tip_error_max_m", "rcm_error_max_m", "message",
)


def _num(value: Any) -> str:
    return "" if value is None else repr(float(value))


def port_values(row: PortRow) -> dict[str, Any]:
    """The margins and figures of a feasible row (empty for the others)."""
    if not row.feasible or row.summary is None:
        return {}
    s = row.summary
    return {**s["port"], "duration_s": s["duration_s"], "tip_error_max_m": s["tip_error_max_m"],
            "rcm_error_max_m": s["rcm_error_max_m"]}


def ports_csv_text(rows: list[PortRow]) -> str:
    """ports.csv: one row per candidate in grid order (v, then u ascending)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for row in rows:
        c, m = row.candidate, port_values(row)
        w.writerow([
            *(_num(x) for x in c.point_m), "1" if row.feasible else "0", row.reason,
            *(_num(m.get(k)) for k in ("joint_limit_margin_min_rad", "manipulability_min", "wrist_margin_min_rad",
                                       "insertion_depth_max_m")),
            _num(c.u_m), _num(c.v_m), _num(m.get("score")), m.get("joint_limit_margin_joint", ""),
            *(_num(m.get(k)) for k in ("duration_s", "tip_error_max_m", "rcm_error_max_m")),
            "" if row.feasible else row.message,
        ])
    return buf.getvalue()


def best_row(rows: list[PortRow]) -> PortRow | None:
    """The feasible candidate with the highest score (the first in grid order on a tie), or None."""
    best: PortRow | None = None
    for row in rows:
        if row.feasible and (best is None or port_values(row)["score"] > port_values(best)["score"]):
            best = row
    return best


def task_row(rows: list[PortRow]) -> PortRow:
    """The candidate at the grid's centre: the task's own trocar."""
    return next(r for r in rows if r.candidate.i == 0 and r.candidate.j == 0)


def _point(row: PortRow | None) -> list[float] | None:
    return None if row is None else list(row.candidate.point_m)


def ports_summary(result: PortsResult) -> dict[str, Any]:
    """summary.json: the best port, counts (overall and per reason), the grid and the task's own trocar."""
    rows = result.rows
    best, own = best_row(rows), task_row(rows)
    reasons = Counter(r.reason for r in rows if not r.feasible)
    b = result.basis
    return {
        "task": result.loaded.name,
        "command": "ports",
        "ok": best is not None,
        "best_trocar_m": _point(best),
        "best_uv_m": None if best is None else [best.candidate.u_m, best.candidate.v_m],
        "best": port_values(best) if best is not None else None,
        "score_definition": SCORE_FORMULA,
        "candidates": len(rows),
        "feasible": sum(r.feasible for r in rows),
        "infeasible": len(rows) - sum(r.feasible for r in rows),
        "reasons": dict(sorted(reasons.items())),
        "task_trocar_m": _point(own),
        "task_trocar_feasible": own.feasible,
        "task_trocar_reason": own.reason,
        "task_trocar": port_values(own) or None,
        "grid": {
            "shape": "square grid within the radius",
            "radius_m": result.options.radius_m,
            "step_m": result.options.step_m,
            "origin_m": b.origin.tolist(),
            "wall_normal": b.n.tolist(),
            "u_axis": b.u.tolist(),
            "v_axis": b.v.tolist(),
        },
        "where": result.where,
        "wall_s": result.wall_s,
        **provenance_fields(result.task_path, loaded_robot(result.loaded), result.started_utc),
    }


def write_ports(result: PortsResult, folder: Path) -> dict[str, Any]:
    """Write ports.csv and summary.json into folder; returns the summary."""
    from ..files.writers import write_summary, write_text_atomic

    write_text_atomic(folder / "ports.csv", ports_csv_text(result.rows))
    summary = ports_summary(result)
    write_summary(folder / "summary.json", summary)
    return summary


def write_port_map(result: PortsResult, folder: Path) -> dict[str, Any]:
    """ports.csv, summary.json and ports.png of a port map in folder; returns the summary."""
    from ..figures.port_map import ports_figure

    summary = write_ports(result, folder)
    scores = [port_values(r)["score"] if r.feasible else None for r in result.rows]
    ports_figure(result, scores, task_row(result.rows), best_row(result.rows), folder / "ports.png")
    return summary
