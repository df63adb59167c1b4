"""The approach from wherever the arm is to the dock pose, outside the body (docs/method.md "3. The surgical sequence").

`suture run` moves there by joint PTP moves (straight lines in joint space, which is how the TM's "JPP"
PTP interpolates). A direct move can sweep the instrument through the body far from the port (a
laceration of the wall), so each candidate route is sampled and checked against the body model:
direct; withdrawn along the instrument's own axis first; through a pose further out on the port's
line; or both. The first route whose every sample keeps the whole instrument outside the body with
a margin, and every link clear of the scene and of itself (planning/collision.py), wins; if none does,
nothing moves.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np

from ..errors import InfeasibleError, Where
from ..model.collision import CollisionModel
from ..model.kinematics import ARM_DOF, Kinematics, needle_points, pose_rcm_error
from ..spec.task import LoadedTask
from .body import NEEDLE_SAMPLES, Body, BodyMonitor, body_of, instrument_in_body, lowest_wall_height
from .collision import collision_error, ptp_sweep
from .line import line_through, solve_on_line
from .start import flange_ik

SAMPLE_RAD = 0.01  # joint-space resolution of the route check (largest joint change between samples)
MARGIN_M = 0.005  # instrument points near the port stay this far above the wall while approaching
WITHDRAW_M = (0.05, 0.10, 0.15, 0.20)  # tried withdrawals along the instrument's own axis
PREDOCK_M = (0.05, 0.10, 0.15)  # tried detours out along the port's line


class InstrumentState(NamedTuple):
    """Where the instrument is relative to the body at one pose."""

    in_body: bool
    rcm_error_m: float  # distance from the trocar to the instrument's centre line
    lowest_m: float  # height above the wall of the lowest instrument point [m]


class Route(NamedTuple):
    """Joint poses to pass through in order, ending at the dock pose.

    Consecutive poses differ either in the wrist only (q6..q8: the disc servos move, the arm holds) or in
    the arm only (q1..q6 by one PTP move, the wrist holds), never both.
    """

    poses: list[np.ndarray]  # each (8,)
    description: str

    def legs(self) -> list[tuple[str, np.ndarray]]:
        """("wrist" | "arm", target pose) for each move of the route (moves that change nothing dropped)."""
        out = []
        for a, b in itertools.pairwise(self.poses):
            if np.abs(b - a).max() < 1e-12:
                continue
            out.append(("arm" if np.abs(b[6:] - a[6:]).max() < 1e-12 else "wrist", b))
        return out


def _needle(loaded: LoadedTask) -> np.ndarray:
    return needle_points(loaded.task.needle, NEEDLE_SAMPLES)


def _traced(kin: Kinematics, Q: np.ndarray) -> tuple[np.ndarray, ...]:
    poses = kin.poses(np.atleast_2d(Q))
    return poses.p_base_P, poses.p_base_tool, poses.p_base_yaw, poses.p_base_jaw, poses.R_base_jaw


def instrument_state(kin: Kinematics, loaded: LoadedTask, q: np.ndarray) -> InstrumentState:
    """In the body or not, RCM error and lowest point of the instrument at joints q."""
    monitor = BodyMonitor(loaded.task)
    pose = kin.pose(np.asarray(q, dtype=float))
    return InstrumentState(monitor.in_body(pose), pose_rcm_error(pose, monitor.body.trocar), monitor.lowest(pose))


def ptp_path(q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """Samples of the straight joint-space move q_from -> q_to, at most SAMPLE_RAD apart in any joint."""
    n = max(2, math.ceil(float(np.abs(q_to - q_from).max()) / SAMPLE_RAD) + 1)
    s = np.linspace(0.0, 1.0, n)[:, None]
    return q_from + s * (q_to - q_from)


def route_clear(kin: Kinematics, loaded: LoadedTask, body: Body, poses: list[np.ndarray]) -> float:
    """Smallest clearance of the instrument above the wall near the port along a PTP route [m]
    (negative: the route enters the body)."""
    needle = _needle(loaded)
    worst = math.inf
    for a, b in itertools.pairwise(poses):
        pts = _traced(kin, ptp_path(a, b))
        inside = instrument_in_body(body, *pts, needle)
        if inside.any():
            return -1.0
        # Points over the body (within its radius along the wall) keep a margin above the wall.
        near = _over_body(body, pts[3])
        if near.any():
            worst = min(worst, float(lowest_wall_height(body, *(p[near] for p in pts), needle).min()))
    return worst


def route_collision(model: CollisionModel, route: Route) -> InfeasibleError | None:
    """The first collision along a route's PTP moves (a link and the scene, or the arm and itself), or None."""
    for n, (a, b) in enumerate(itertools.pairwise(route.poses)):
        if np.abs(b - a).max() < 1e-12:
            continue
        path = ptp_path(a, b)
        result = ptp_sweep(model, path)
        if result.violation is not None:
            return collision_error(model, result, np.linspace(0.0, 1.0, len(path)), path, Where(segment="approach"),
                                   f"approach ({route.description}), move {n + 1}", timed=False)
    return None


def _over_body(body: Body, p_jaw: np.ndarray) -> np.ndarray:
    rel = p_jaw - body.trocar
    h = rel @ body.normal
    return np.einsum("ij,ij->i", rel, rel) - h * h <= (body.radius_m + 0.05) ** 2


def withdrawn(kin: Kinematics, q: np.ndarray, distance_m: float) -> np.ndarray | None:
    """q with the instrument drawn back `distance_m` along its own axis (flange IK; orientation kept), or None."""
    pose = kin.pose(q)
    u = pose.p_base_tool - pose.p_base_P
    u = u / np.linalg.norm(u)
    oMf, _ = kin.flange_jacobian(q)
    out = flange_ik(kin, q, oMf.translation - distance_m * u, u)
    if out is None:
        return None
    lim = kin.robot.limits
    return out if np.all(out >= lim.lower) and np.all(out <= lim.upper) else None


def predock(kin: Kinematics, loaded: LoadedTask, q_dock: np.ndarray, distance_m: float) -> np.ndarray | None:
    """The dock pose moved `distance_m` further out along the port's line (shaft on the line), or None."""
    pose = kin.pose(q_dock)
    line = line_through(np.asarray(loaded.task.trocar, dtype=float), pose.p_base_tool - pose.p_base_P)
    depth = float((pose.p_base_tool - line.trocar) @ line.u)
    q = np.array(q_dock, dtype=float)
    try:
        for d in np.linspace(depth, depth - distance_m, 11)[1:]:
            q = solve_on_line(kin, q, line, float(d))
    except InfeasibleError:
        return None
    lim = kin.robot.limits
    return q if np.all(q[:ARM_DOF] >= lim.lower[:ARM_DOF]) and np.all(q[:ARM_DOF] <= lim.upper[:ARM_DOF]) else None


def _with_wrist(q: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    out = np.array(q, dtype=float)
    out[6:] = wrist
    return out


def safe_route(kin: Kinematics, loaded: LoadedTask, q_now: np.ndarray, q_dock: np.ndarray) -> Route:
    """The first route from q_now to q_dock that keeps the instrument outside the body (with a margin).

    The wrist moves to the dock pose's angles (q7, q8; the arm's q6 rolls with the arm) either at once or
    after a withdrawal, and the arm moves by PTP with the wrist held. Raises InfeasibleError (nothing
    moves) when no candidate is safe.
    """
    body = body_of(loaded.task)
    q_now, q_dock = np.asarray(q_now, dtype=float), np.asarray(q_dock, dtype=float)
    wrist_now, wrist_dock = q_now[6:], q_dock[6:]
    outs = [(w, withdrawn(kin, q_now, w)) for w in WITHDRAW_M]
    outs = [(w, q) for w, q in outs if q is not None]
    pres = [(v, predock(kin, loaded, q_dock, v)) for v in PREDOCK_M]
    pres = [(v, q) for v, q in pres if q is not None]
    wristed = _with_wrist(q_now, wrist_dock)
    candidates: list[Route] = [Route([q_now, wristed, q_dock], "direct")]
    candidates += [Route([q_now, wristed, _with_wrist(qp, wrist_dock), q_dock],
                         f"through the port's line {v * 1e3:.0f} mm further out") for v, qp in pres]
    for w, qw in outs:
        # withdraw with the wrist as it is, then set the wrist, then go
        steps = [q_now, _with_wrist(qw, wrist_now), _with_wrist(qw, wrist_dock)]
        candidates.append(Route([*steps, q_dock], f"withdraw {w * 1e3:.0f} mm along the instrument first"))
        candidates += [Route([*steps, _with_wrist(qp, wrist_dock), q_dock],
                             f"withdraw {w * 1e3:.0f} mm, then the port's line {v * 1e3:.0f} mm further out")
                       for v, qp in pres]
    margin = min(MARGIN_M, 0.5 * loaded.task.docking.standoff_m)  # the dock pose itself keeps standoff_m
    collisions = CollisionModel(kin.robot, loaded.task)
    blocked: InfeasibleError | None = None
    for route in candidates:
        if route_clear(kin, loaded, body, route.poses) >= margin:
            hit = route_collision(collisions, route)
            if hit is None:
                return route
            blocked = blocked or hit
    if blocked is not None:  # routes that keep out of the body, each blocked by the scene or the arm itself
        raise blocked
    raise InfeasibleError(
        "no safe approach to the dock pose: every route tried from the robot's current pose (direct, "
        "withdrawn along the instrument, through the port's line) passes through the body", "docking",
        Where(segment="approach"),
        "free-drive the arm so the instrument points away from the patient and run again", q_now)
