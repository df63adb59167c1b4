"""Terminal rendering of summaries (rich tables): each metric with its limit and whether it passes."""

from __future__ import annotations

import math
from typing import Any

# (summary key, label, scale to the shown unit, unit, key of its limit in summary["limits"])
ROWS: list[tuple[str, str, float, str, str | None]] = [
    ("tip_error_max_m", "tip error max", 1e3, "mm", "tip_error_m"),
    ("tip_error_rms_m", "tip error rms", 1e3, "mm", None),
    ("rcm_error_max_m", "RCM error max (in the body)", 1e3, "mm", "rcm_error_m"),
    ("rcm_error_rms_m", "RCM error rms (in the body)", 1e3, "mm", None),
    ("entry_error_m", "entry error", 1e3, "mm", "entry_exit_error_m"),
    ("exit_error_m", "exit error", 1e3, "mm", "entry_exit_error_m"),
    ("bite_depth_m", "bite depth", 1e3, "mm", None),
    ("bite_depth_planned_m", "bite depth planned", 1e3, "mm", None),
    ("compensation_iterations_max", "compensation iterations", 1.0, "", None),
    ("needle_force_max_n", "needle force max", 1.0, "N", None),
    ("needle_torque_max_nm", "needle torque max", 1.0, "N m", None),
    ("tissue_swept_area_m2", "tissue swept area", 1e6, "mm^2", None),
    ("realtime_factor", "real-time factor", 1.0, "x", None),
    ("completed", "completed", 1.0, "", None),
    ("pipeline_time_s", "pipeline time", 1.0, "s", None),
]


def _fmt(value: Any, scale: float = 1.0) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value * scale:.3g}" if math.isfinite(value) else str(value)
    if isinstance(value, int):
        return str(value)
    return "-" if value is None else str(value)


def _verdict(ok: bool) -> str:
    return "[green]pass[/green]" if ok else "[red]FAIL[/red]"


def _rows(summary: dict[str, Any]) -> list[tuple[str, str, str, str, str]]:
    """(metric, value, limit, unit, pass/fail) of every figure the summary has."""
    limits = summary.get("limits") or {}
    out = []
    for key, label, scale, unit, limit_key in ROWS:
        if key not in summary or summary[key] is None:
            continue
        value, limit = summary[key], limits.get(limit_key) if limit_key else None
        if isinstance(limit, (int, float)) and not isinstance(limit, bool) and isinstance(value, (int, float)):
            out.append((label, _fmt(value, scale), _fmt(float(limit), scale), unit, _verdict(value <= limit)))
        else:
            out.append((label, _fmt(value, scale), "", unit, ""))
        if key == "bite_depth_planned_m" and "bite_depth_error_m" in limits and "bite_depth_m" in summary:
            err = abs(summary["bite_depth_m"] - value)
            out.append(("bite depth error", _fmt(err, 1e3), _fmt(limits["bite_depth_error_m"], 1e3), "mm",
                        _verdict(err <= limits["bite_depth_error_m"])))
    if "joint_limit_margin_min_rad" in summary:
        m = summary["joint_limit_margin_min_rad"]
        out.append((f"joint-limit margin (least: {summary.get('joint_limit_margin_joint', '?')})",
                    _fmt(math.degrees(m)), "0", "deg", _verdict(m >= 0.0)))
    for key, label in (("clearance", "clearance to the scene"), ("self_clearance", "clearance to itself")):
        if summary.get(f"{key}_min_m") is not None:
            a, b = summary.get(f"{key}_pair") or ("?", "?")
            out.append((f"{label} ({a} - {b})", _fmt(summary[f"{key}_min_m"], 1e3), "", "mm", ""))
    if "torque_saturation_fraction" in summary:
        worst = summary.get("torque_saturation_worst_joint")
        share = f", worst {worst} {summary.get('torque_saturation_worst_fraction', 0.0) * 100:.1f} %" if worst else ""
        out.append((f"torque saturation (any joint{share})", _fmt(summary["torque_saturation_fraction"], 100.0), "",
                    "% of steps", ""))
    for key, label in (("starts_outside_body", "starts outside the body"), ("ends_outside_body",
                                                                            "ends outside the body")):
        if key in summary and limits.get(key):
            out.append((label, _fmt(summary[key]), "yes", "", _verdict(bool(summary[key]))))
    return out


def print_summary(summary: dict[str, Any], title: str) -> None:
    """A table of the summary on stdout: each metric, its limit and pass/fail, then the status."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("limit", justify="right")
    table.add_column("unit")
    table.add_column("")
    for row in _rows(summary):
        table.add_row(*row)
    status = "[green]ok[/green]" if summary.get("ok") else "[red]outside limits[/red]"
    table.add_row("status", status, "", "", "")
    if "out_dir" in summary:
        table.caption = f"written to {summary['out_dir']}"
    Console().print(table)
