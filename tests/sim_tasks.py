"""Short variants of the default task shared by the simulation tests (a coarse, fast throw, short holds)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from suturecli.spec.resources import default_task_path


def write_short_task(folder: Path, name: str = "short", sim: dict | None = None, duration_s: float = 2.0,
                     **top_level: Any) -> str:
    """The default throw, coarse and (by default) fast: 40 waypoints in `duration_s`, short holds.

    `sim` entries update the task's `sim` section; other keyword arguments replace top-level sections.
    """
    data = yaml.safe_load(default_task_path().read_text())
    data["name"] = name
    data["motion"].update({"waypoints": 40, "stitch_duration_s": duration_s})
    data["sim"] = {"lead_in_s": 0.05, "settle_s": 0.05, **(sim or {})}
    data.update(top_level)
    path = Path(folder) / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)
