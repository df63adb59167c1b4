"""Remedies that are checked: before an infeasible plan suggests a change, the planner tries it.

A small, bounded search over the parameter the remedy names (at most MAX_REPLANS re-plans): the remedy is
printed with a value that makes the task feasible, or replaced by which constraint binds and what was
tried. Categories searched: `wrist_limit` and `joint_limit` (needle.grasp_deg, then the trocar moved along
the body wall), `speed` (the duration the message asks for, then half as long again). A speed failure that
is a branch flip (a joint turning by about a full turn between two waypoints) is reported as that by the
planner and not searched: no duration fixes it. Other categories keep the remedy the planner computed
from the geometry (reach, docking, tissue, convergence name the number to change).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from pydantic import ValidationError

from ..errors import InfeasibleError, SutureError
from ..model.kinematics import Kinematics
from ..spec.task import LoadedTask, Task, body_normal
from .planner import Plan, plan_task

MAX_REPLANS = 8
GRASP_TRIES_DEG = (100.0, 120.0, 160.0)  # around the default 140 deg
TROCAR_STEP_M = 0.02  # along the body wall, both ways on both wall axes


def _with(loaded: LoadedTask, edit: Any) -> LoadedTask | None:
    """The task with `edit(data)` applied to its mapping, None if the result does not validate."""
    data = loaded.task.model_dump(mode="python")
    edit(data)
    try:
        task = Task.model_validate(data)
    except (ValidationError, SutureError):
        return None
    return LoadedTask(task=task, name=loaded.name, source=loaded.source)


def _wall_axes(task: Task) -> tuple[np.ndarray, np.ndarray]:
    n = body_normal(task)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _candidates(loaded: LoadedTask, exc: InfeasibleError) -> list[tuple[str, LoadedTask | None]]:
    """(remedy text, task with it) to try, in order, for the failure's category."""
    task = loaded.task
    out: list[tuple[str, LoadedTask | None]] = []
    if exc.category in ("wrist_limit", "joint_limit"):
        for g in GRASP_TRIES_DEG:
            if abs(g - task.needle.grasp_deg) > 1.0:
                out.append((f"set needle.grasp_deg to {g:g}",
                            _with(loaded, lambda d, g=g: d["needle"].__setitem__("grasp_deg", g))))
        u, v = _wall_axes(task)
        for axis in (u, -u, v, -v):
            p = np.asarray(task.trocar) + TROCAR_STEP_M * axis
            out.append((f"move the trocar to {np.round(p, 4).tolist()} m ({TROCAR_STEP_M * 1e3:g} mm along the wall)",
                        _with(loaded, lambda d, p=p: d.__setitem__("trocar", tuple(float(x) for x in p)))))
    elif exc.category == "speed" and exc.remedy and exc.remedy.startswith("set motion."):
        key, _, rest = exc.remedy.removeprefix("set motion.").partition(" to at least ")
        need = float(rest.split()[0])
        for factor in (1.0, 1.5):
            value = round(need * factor, 2)
            out.append((f"set motion.{key} to {value:g} s",
                        _with(loaded, lambda d, value=value: d["motion"].__setitem__(key, value))))
    return out[:MAX_REPLANS]


def _binding(exc: InfeasibleError) -> str:
    """The constraint the failure hit, in a few words."""
    words = {"wrist_limit": "the wrist's travel (+-80 deg) binds", "joint_limit": "an arm joint's limit binds",
             "speed": "the joint speed limit binds"}
    return words.get(exc.category, f"the {exc.category} constraint binds")


def checked(loaded: LoadedTask, exc: InfeasibleError, kin: Kinematics | None = None) -> InfeasibleError:
    """`exc` with its remedy replaced by one that was tried and works, or by which constraint binds and
    what was tried; the search's figures (re-plans, seconds) in `exc.remedy_search`."""
    candidates = _candidates(loaded, exc)
    if not candidates:
        return exc
    start = time.perf_counter()
    tried: list[str] = []
    found: str | None = None
    for text, variant in candidates:
        if variant is None:
            continue
        tried.append(text)
        try:
            plan_task(variant, kin)
        except InfeasibleError:
            continue
        found = text
        break
    seconds = time.perf_counter() - start
    exc.remedy_search = {"replans": len(tried), "time_s": round(seconds, 3), "tried": tried, "found": found}
    if found is not None:
        remedy = f"{found} (checked: the task plans with it)"
    else:
        what = "; ".join(tried) if len(tried) <= 2 else f"{tried[0]} ... {tried[-1]} ({len(tried)} changes)"
        remedy = f"no simple change fixes it: {_binding(exc)}; tried {what}, none feasible"
    return _with_remedy(exc, remedy)


def _with_remedy(exc: InfeasibleError, remedy: str) -> InfeasibleError:
    new = InfeasibleError(exc.message, exc.category, exc.where, remedy, exc.q)
    new.remedy_search = getattr(exc, "remedy_search", None)
    return new


def unchecked(exc: InfeasibleError) -> InfeasibleError:
    """`exc` without a remedy that was not tried (batch variants and port candidates do not search)."""
    if not _candidates_possible(exc):
        return exc
    return _with_remedy(exc, None)  # type: ignore[arg-type]


def _candidates_possible(exc: InfeasibleError) -> bool:
    return exc.category in ("wrist_limit", "joint_limit") or (
        exc.category == "speed" and bool(exc.remedy) and str(exc.remedy).startswith("set motion."))


def plan_checked(loaded: LoadedTask, kin: Kinematics | None = None, search: bool = True) -> Plan:
    """plan_task, with an infeasible plan's remedy checked (`search`) or, without the search, dropped."""
    try:
        return plan_task(loaded, kin)
    except InfeasibleError as exc:
        raise (checked(loaded, exc, kin) if search else unchecked(exc)) from None

