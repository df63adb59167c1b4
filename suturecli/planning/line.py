"""The shaft on a fixed line through the trocar: docking, insertion and retraction (docs/method.md "3. The surgical sequence").

While the instrument moves along the port's axis the RCM task of eq. 1-7 degenerates: when P_tool
passes the trocar, lambda -> 1 and J_RCM -> J_tool, so |det J| ~ (1 - lambda)^3 -> 0. Along a line the
right tasks are instead P_tool at its depth on the line (3 rows) and P on the line (the two
components of its offset normal to the line): a square 5x5 system in q1..q5 that is as well
conditioned as the arm itself wherever the trocar is. The planner solves it by Newton's method
(`solve_on_line`), the online controller uses the same system as a rate law (`line_rates`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import InfeasibleError, Where
from ..model.geometry import plane_basis
from ..model.kinematics import ARM_DOF, Kinematics

MAX_JOINT_STEP_RAD = 0.2


class Line(NamedTuple):
    """A line through the trocar: unit direction u (into the body) and two unit normals."""

    trocar: np.ndarray  # (3,)
    u: np.ndarray  # (3,)
    normals: np.ndarray  # (2, 3), rows orthogonal to u and to each other

    def point(self, depth: float) -> np.ndarray:
        """The point `depth` metres past the trocar along u."""
        return self.trocar + depth * self.u


def line_through(trocar: np.ndarray, direction: np.ndarray) -> Line:
    """The line through the trocar along `direction`, with a fixed normal basis."""
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    # the helper is the base axis least aligned with u
    return Line(np.asarray(trocar, dtype=float), u, np.stack(plane_basis(u, np.eye(3)[int(np.argmin(np.abs(u)))])))


class LineSystem(NamedTuple):
    """The 5x5 line task at one configuration."""

    A: np.ndarray  # (5, 5) [J_tool; N^T J_P]
    e_tool: np.ndarray  # (3,) P_tool_d - P_tool [m]
    e_line: np.ndarray  # (2,) N^T (trocar - P): P's offset from the line [m]


def line_system(kin: Kinematics, q: np.ndarray, line: Line, p_tool_d: np.ndarray) -> LineSystem:
    """Jacobian and errors of the line task: P_tool at p_tool_d (on the line) and P on the line."""
    P, T, J_P, J_T = kin.point_jacobians(q)
    A = np.vstack([J_T, line.normals @ J_P])
    return LineSystem(A, p_tool_d - T, line.normals @ (line.trocar - P))


def line_rates(kin: Kinematics, q: np.ndarray, line: Line, p_tool_d: np.ndarray, v_tool_d: np.ndarray,
               k1: float, k2: float) -> np.ndarray:
    """q1..q5 rates driving P_tool to p_tool_d (with feedforward v_tool_d, gain k1) and P onto the line (k2).

    The line analogue of eq. 7: qdot = A^-1 [v_d + k1 e_tool; k2 e_line].
    """
    st = line_system(kin, q, line, p_tool_d)
    return np.linalg.solve(st.A, np.concatenate([v_tool_d + k1 * st.e_tool, k2 * st.e_line]))


def solve_on_line(kin: Kinematics, q0: np.ndarray, line: Line, depth: float, tol: float = 1e-12,
                  max_iter: int = 40, where: str = "") -> np.ndarray:
    """q1..q5 with P_tool `depth` past the trocar on the line and the shaft along it; q6..q8 kept.

    Newton's method on the 5x5 line system from q0 (a nearby solution). Raises InfeasibleError when it
    does not converge (out of reach, or a singular arm pose).
    """
    q = np.array(q0, dtype=float)
    target = line.point(depth)
    err = math.inf
    singular = False
    for _ in range(max_iter):
        st = line_system(kin, q, line, target)
        err = max(float(np.abs(st.e_tool).max()), float(np.abs(st.e_line).max()))
        if err < tol:
            return q
        try:
            dq = np.linalg.solve(st.A, np.concatenate([st.e_tool, st.e_line]))
        except np.linalg.LinAlgError:
            singular = True
            break
        big = float(np.abs(dq).max())
        if big > MAX_JOINT_STEP_RAD:
            dq *= MAX_JOINT_STEP_RAD / big
        q[:ARM_DOF] += dq
    raise InfeasibleError(
        f"{where}the shaft cannot reach {depth * 1e3:.1f} mm along the port's axis "
        f"{np.round(line.u, 3).tolist()} (residual {err:.1e} m): " + ("a singular arm pose" if singular else "out of reach"),
        "singular" if singular else "reach", Where(point_m=tuple(float(v) for v in target)), q=q)
