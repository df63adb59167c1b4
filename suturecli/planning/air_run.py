"""The air run: the whole sequence rehearsed above the patient, slower (`suture run TASK --air-offset M`).

The trocar, the tissue and the body move M metres along the body's outward normal and every duration is
divided by the speed scale S (insertion and approach speeds times S). The real patient stays where it is,
now with no way in: the instrument keeps `environment.clearance_m` out of it like every other link, so
the offset must exceed how deep the real plan takes the instrument below the wall.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import TaskError
from ..spec.task import LoadedTask, Task, body_normal, patient_box

DEFAULT_SPEED_SCALE = 0.5


def _moved(p: Any, d: np.ndarray) -> list[float]:
    return (np.asarray(p, dtype=float) + d).tolist()


def check_air_options(offset_m: float, speed_scale: float) -> None:
    """One line per bad option (exit 2)."""
    problems = []
    if not 0.0 < offset_m <= 1.0:
        problems.append(f"--air-offset: {offset_m:g} m must be above 0 and at most 1 m (along the body's normal)")
    if not 0.0 < speed_scale <= 1.0:
        problems.append(f"--speed-scale: {speed_scale:g} must be above 0 and at most 1 (1 = the task's own timing)")
    if problems:
        raise TaskError(problems=problems)


def air_task(loaded: LoadedTask, offset_m: float, speed_scale: float) -> LoadedTask:
    """The task moved `offset_m` out along the body normal, its timing slowed by `speed_scale`, the real
    patient kept in place with the instrument barred from it."""
    check_air_options(offset_m, speed_scale)
    task = loaded.task
    d = offset_m * body_normal(task)
    box = patient_box(task)  # the real patient, before its default would follow the moved body
    data = task.model_dump(mode="python", exclude_unset=False)
    data["trocar"] = _moved(task.trocar, d)
    if task.tissue.point is not None:
        data["tissue"]["point"] = _moved(task.tissue.point, d)
    data["stitches"] = [{"entry": _moved(s.entry, d), "exit": _moved(s.exit, d)} for s in task.stitches]
    data["body"]["normal"] = body_normal(task).tolist()
    m = data["motion"]
    m["stitch_duration_s"] = task.motion.stitch_duration_s / speed_scale
    m["transfer_duration_s"] = task.motion.transfer_duration_s / speed_scale
    data["docking"]["speed_m_s"] = task.docking.speed_m_s * speed_scale
    data["run"]["speed_fraction_approach"] = task.run.speed_fraction_approach * speed_scale
    env = data["environment"]
    env["patient"] = {"box": {"center_m": list(box.center_m), "size_m": list(box.size_m)}}
    env["instrument_enters_patient"] = False
    return LoadedTask(task=Task.model_validate(data), name=loaded.name, source=loaded.source)


def required_offset_m(loaded: LoadedTask, depth_below_wall_m: float) -> float:
    """The least offset that keeps the instrument `environment.clearance_m` above the real wall, for a plan
    whose instrument reaches `depth_below_wall_m` below it (plus the patient box's rise above the wall)."""
    task = loaded.task
    box = patient_box(task)
    n = body_normal(task)
    top_above_trocar = float(box.center_m[2] + 0.5 * box.size_m[2] - task.trocar[2])
    return depth_below_wall_m + task.environment.clearance_m + max(top_above_trocar, 0.0) / max(float(n[2]), 1e-6)


def deepest_instrument_m(plan: Any) -> float:
    """How far below the body wall the plan takes the instrument's lowest point [m] (0: it never goes in)."""
    from ..model.kinematics import Kinematics, needle_points_in_jaw
    from .body import NEEDLE_SAMPLES, body_of, lowest_wall_height

    task = plan.loaded.task
    n = task.needle
    needle = needle_points_in_jaw(n.radius, math.radians(n.arc_deg), math.radians(n.grasp_deg), NEEDLE_SAMPLES)
    poses = Kinematics(plan.robot).poses(plan.q[::10])
    low = lowest_wall_height(body_of(task), poses.p_base_P, poses.p_base_tool, poses.p_base_yaw, poses.p_base_jaw,
                             poses.R_base_jaw, needle)
    return max(0.0, -float(low.min()))


def plan_air_run(loaded: LoadedTask, offset_m: float, speed_scale: float) -> Any:
    """The air run's plan; TaskError (exit 2) when the offset would leave the instrument in the real patient.

    How deep the instrument goes below the moved wall is how deep the real task would take it below the real
    one (the same set-up, moved), so it is measured on the air plan before its collision check (which bars
    the instrument from the real patient by the clearance); InfeasibleError when it cannot be planned."""
    from .planner import plan_collisions, plan_task

    plan = plan_task(air_task(loaded, offset_m, speed_scale), collisions=False)
    depth = deepest_instrument_m(plan)
    need = required_offset_m(loaded, depth)
    if offset_m < need:
        raise TaskError(f"--air-offset: {offset_m:g} m is too little: the task takes the instrument "
                        f"{depth * 1e3:.0f} mm below the body wall, so the rehearsal needs that plus "
                        f"environment.clearance_m to stay out of the patient; use at least --air-offset "
                        f"{math.ceil(need * 100) / 100:g}")
    plan.clearance = plan_collisions(plan)
    return plan
