"""How far the robot reaches, and the cheap reach checks that say which part of a task is too far and by how much.

The flange's distance from the shoulder (the joint_2 origin) depends on q3..q5 only: q1 and q2 turn
everything beyond them about axes through the shoulder, and q6 rolls the flange about its own origin. Its
largest value is the arm's reach; the instrument then adds the adapter and the shaft along its own axis.
The shaft passes through the trocar and the wrist-pitch axis lies at most one shaft length past it, so

    |trocar - shoulder| <= arm reach + adapter + shaft,    |P_tool - trocar| <= shaft length,

and the jaw tip is within the wrist's length (pitch axis to jaw tip) of P_tool.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize

from ..errors import InfeasibleError, Where
from ..model.kinematics import Kinematics
from ..spec.task import LoadedTask

SHOULDER_JOINT = 2  # Pinocchio joint index of joint_2
_STARTS = 12


class Reach(NamedTuple):
    """The robot's reach figures [m]."""

    shoulder: np.ndarray  # (3,) joint_2 origin in the base frame
    arm_m: float  # farthest flange from the shoulder
    adapter_m: float  # flange to P (start of the shaft)
    shaft_m: float  # P to P_tool
    wrist_m: float  # P_tool to jaw tip, wrist straight


def _flange_distance(kin: Kinematics, q345: np.ndarray, shoulder: np.ndarray) -> float:
    q = np.zeros(8)
    q[2:5] = q345
    pin.forwardKinematics(kin.model, kin.data, q)
    p = pin.updateFramePlacement(kin.model, kin.data, kin.robot.frame_ids["flange"]).translation
    return float(np.linalg.norm(p - shoulder))


def robot_reach(kin: Kinematics) -> Reach:
    """The reach figures of kin's robot (computed once per Kinematics: a few hundred forward kinematics)."""
    cached = getattr(kin, "_reach", None)
    if cached is not None:
        return cached
    q0 = np.zeros(8)
    pin.forwardKinematics(kin.model, kin.data, q0)
    shoulder = kin.data.oMi[SHOULDER_JOINT].translation.copy()
    pose = kin.pose(q0)
    lim = kin.robot.limits
    bounds = list(zip(lim.lower[2:5], lim.upper[2:5]))
    rng = np.random.default_rng(0)
    best = 0.0
    for _ in range(_STARTS):
        x0 = np.array([rng.uniform(lo, hi) for lo, hi in bounds])
        # Powell: derivative-free and bounded; 30x cheaper here than L-BFGS-B's finite-difference gradients
        res = minimize(lambda x: -_flange_distance(kin, x, shoulder), x0, bounds=bounds, method="Powell")
        best = max(best, -float(res.fun))
    reach = Reach(shoulder, best, kin.robot.adapter_length_m, kin.robot.shaft_length_m,
                  float(np.linalg.norm(pose.p_base_jaw - pose.p_base_tool)))
    kin._reach = reach  # type: ignore[attr-defined]  # the Kinematics object's lifetime, no global cache
    return reach


def check_reach(kin: Kinematics, loaded: LoadedTask, needle_centres: list[np.ndarray]) -> None:
    """Refuse a task whose trocar or throws are out of the robot's reach before any solving (category reach).

    needle_centres: the centre c of each throw's needle circle (eq. 26); the grasp stays within the
    needle radius of it.
    """
    task = loaded.task
    rch = robot_reach(kin)
    trocar = np.asarray(task.trocar, dtype=float)
    d_trocar = float(np.linalg.norm(trocar - rch.shoulder))
    limit = rch.arm_m + rch.adapter_m + rch.shaft_m
    if d_trocar > limit:
        raise InfeasibleError(
            f"trocar: {d_trocar:.3f} m from the arm's shoulder (joint_2); the arm reaches {rch.arm_m:.3f} m and the "
            f"instrument adds {rch.adapter_m + rch.shaft_m:.3f} m, so the shaft cannot pass through it "
            f"({(d_trocar - limit) * 1e3:.0f} mm too far)", "reach",
            Where(segment="set-up (before the first waypoint)", point_m=_tup(trocar)),
            "move the trocar (or the robot) closer")
    r = task.needle.radius
    for i, c in enumerate(needle_centres):
        # the grasp lies on the needle circle, P_tool within the wrist's length of the grasp
        gap = float(np.linalg.norm(c - trocar)) - r - rch.wrist_m
        if gap > rch.shaft_m:
            raise InfeasibleError(
                f"stitches[{i}]: its needle is {gap + rch.wrist_m:.3f} m from the trocar, but the instrument reaches "
                f"{rch.shaft_m + rch.wrist_m:.3f} m past it (shaft plus wrist; {(gap - rch.shaft_m) * 1e3:.0f} mm "
                f"short)", "reach", Where(segment=f"stitch {i + 1}", stitch=i + 1, point_m=_tup(c)),
                f"move the trocar to within {rch.shaft_m - 0.05:.2f} m of the stitch")


def start_shortfall(kin: Kinematics, p_tool_d: np.ndarray, trocar: np.ndarray) -> str:
    """Why no arm configuration puts P_tool at p_tool_d with the shaft through the trocar, in numbers."""
    rch = robot_reach(kin)
    u = p_tool_d - trocar
    u = u / np.linalg.norm(u)
    flange = p_tool_d - (rch.adapter_m + rch.shaft_m) * u
    d = float(np.linalg.norm(flange - rch.shoulder))
    if d > rch.arm_m:
        return (f"the flange would have to be {d:.3f} m from the arm's shoulder (joint_2), {(d - rch.arm_m) * 1e3:.0f} mm "
                f"beyond its reach of {rch.arm_m:.3f} m")
    return (f"the flange would be {d:.3f} m from the shoulder (within the arm's {rch.arm_m:.3f} m), but no "
            f"configuration inside the joint limits points the shaft along the trocar line")


def _tup(p: np.ndarray) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def reach_summary(kin: Kinematics) -> dict[str, float]:
    """The reach figures in the units of the README's workspace table [m, deg]."""
    rch = robot_reach(kin)
    return {"arm_reach_m": rch.arm_m, "tool_length_m": rch.adapter_m + rch.shaft_m + rch.wrist_m,
            "shoulder_height_m": float(rch.shoulder[2]), "shaft_m": rch.shaft_m,
            "max_trocar_distance_m": rch.arm_m + rch.adapter_m + rch.shaft_m,
            "wrist_limit_deg": math.degrees(float(kin.robot.limits.upper[6]))}
