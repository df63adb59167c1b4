"""What an infeasible task leaves behind: summary.json with `ok: false`, its category and where, and a figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import InfeasibleError
from ..spec.task import LoadedTask

FIGURE = "infeasible.png"


def infeasible_summary(loaded: LoadedTask, exc: InfeasibleError, command: str,
                       extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The summary of a command that could not plan its task (`extra`: the caller's provenance keys)."""
    summary = {"task": loaded.name, "command": command, **exc.record(), "stitches": len(loaded.task.stitches),
               **(extra or {})}
    if command in ("sim", "run"):
        summary["completed"] = False
    return summary


def write_infeasible(folder: Path, loaded: LoadedTask, exc: InfeasibleError, command: str,
                     figures: bool = True, summary_path: Path | None = None,
                     extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write summary.json (to summary_path, default folder/summary.json) and, with figures, infeasible.png.

    The figure is drawn even when the robot file cannot be loaded again (then without the arm).
    """
    from ..files.writers import write_summary

    summary = infeasible_summary(loaded, exc, command, extra)
    if figures:
        from ..figures.infeasible import figure_infeasible

        figure_infeasible(loaded, exc, folder / FIGURE)
        summary["figure"] = FIGURE
    write_summary(summary_path or folder / "summary.json", summary)
    summary["out_dir"] = str(folder)
    return summary
