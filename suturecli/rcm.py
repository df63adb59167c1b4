"""RCM-constrained damped-least-squares control of q1..q5 (eq. 1-7, 19-23).

Full-rank form (DESIGN.md step 3 "Trap"): the unknowns are q1..q5 plus lambda, the position of the
RCM point along the shaft, so J is a square 6x6 matrix and p = sqrt(det(J J^T)) = |det J| is
positive away from singular poses. The lambda-dot column is (P_tool - P) [m]; joint columns in m/rad.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .errors import InfeasibleError
from .kinematics import ARM_DOF, Kinematics

MAX_STEP_M = 0.004  # largest tool move per iteration of solve_rcm_position


class RcmState(NamedTuple):
    """Errors and Jacobian of the RCM task at one configuration."""

    e_tool: np.ndarray  # eq. 4 [m]
    e_rcm: np.ndarray  # eq. 5 [m]
    lam: float  # projection of the trocar on the shaft, P_RCM = P + lam (P_tool - P) (eq. 2)
    J: np.ndarray  # 6x6 [J_tool 0; J_RCM (P_tool - P)] (eq. 6)


class RcmStep(NamedTuple):
    qdot: np.ndarray  # (5,) joint rates for q1..q5 [rad/s]
    lam_dot: float
    p: float  # manipulability of eq. 22
    sigma: float  # damping of eq. 23
    state: RcmState


def rcm_state(kin: Kinematics, q: np.ndarray, p_tool_d: np.ndarray, trocar: np.ndarray) -> RcmState:
    """Errors (eq. 4-5) and stacked Jacobian (eq. 3, 6) with lambda as the trocar's projection.

    lambda = (P_trocar - P).(P_tool - P)/|P_tool - P|^2 (eq. 1 equals this only at zero error), and
    J_RCM = (1 - lambda) J_P + lambda J_tool.
    """
    p_P, p_tool, J_P, J_tool = kin.point_jacobians(q)
    axis = p_tool - p_P
    lam = float((trocar - p_P) @ axis / (axis @ axis))
    p_rcm = p_P + lam * axis
    J = np.zeros((6, ARM_DOF + 1))
    J[:3, :ARM_DOF] = J_tool
    J[3:, :ARM_DOF] = (1.0 - lam) * J_P + lam * J_tool
    J[3:, ARM_DOF] = axis
    return RcmState(p_tool_d - p_tool, trocar - p_rcm, lam, J)


def damping_factor(J: np.ndarray, sigma0: float, p_s: float) -> tuple[float, float]:
    """(p, sigma): p = sqrt(det(J J^T)) (eq. 22); sigma = sigma0 (1 - p/p_s) if p < p_s else 0 (eq. 23)."""
    p = float(abs(np.linalg.det(J)))  # J square: sqrt(det(J J^T)) = |det J|
    sigma = sigma0 * (1.0 - p / p_s) if p < p_s else 0.0
    return p, sigma


def dls_solve(J: np.ndarray, rhs: np.ndarray, sigma: float) -> np.ndarray:
    """J^+_sigma rhs with J^+_sigma = J^T (J J^T + sigma I)^-1 (eq. 21); plain inverse when sigma = 0."""
    if sigma == 0.0:
        return np.linalg.solve(J, rhs)
    return J.T @ np.linalg.solve(J @ J.T + sigma * np.eye(J.shape[0]), rhs)


def rcm_step(
    kin: Kinematics,
    q: np.ndarray,
    p_tool_d: np.ndarray,
    v_tool_d: np.ndarray,
    trocar: np.ndarray,
    k1: float,
    k2: float,
    sigma0: float,
    p_s: float,
) -> RcmStep:
    """qdot = J^+_sigma [v_d + k1 e_tool; k2 e_RCM] (eq. 7 with the feedforward of eq. 20)."""
    st = rcm_state(kin, q, p_tool_d, trocar)
    p, sigma = damping_factor(st.J, sigma0, p_s)
    rhs = np.concatenate([v_tool_d + k1 * st.e_tool, k2 * st.e_rcm])
    x = dls_solve(st.J, rhs, sigma)
    return RcmStep(x[:ARM_DOF], float(x[ARM_DOF]), p, sigma, st)


def solve_rcm_position(
    kin: Kinematics,
    q0: np.ndarray,
    p_tool_d: np.ndarray,
    trocar: np.ndarray,
    sigma0: float,
    p_s: float,
    tol: float = 1e-12,
    max_iter: int = 60,
) -> tuple[np.ndarray, RcmStep]:
    """Drive q1..q5 to P_tool = p_tool_d with the shaft through the trocar.

    Repeated eq. 7 steps with unit gain per step (k dt = 1: a damped Gauss-Newton iteration) from q0;
    q6..q8 are returned unchanged. Raises InfeasibleError when it does not converge (out of reach).
    """
    q = np.array(q0, dtype=float)
    err = math.inf
    for _ in range(max_iter):
        st = rcm_state(kin, q, p_tool_d, trocar)
        err = max(float(np.abs(st.e_tool).max()), float(np.abs(st.e_rcm).max()))
        if err < tol:
            p, sigma = damping_factor(st.J, sigma0, p_s)
            return q, RcmStep(np.zeros(ARM_DOF), 0.0, p, sigma, st)
        # Far from the solution the lever about the trocar makes the map strongly nonlinear: take
        # the tool error in steps of at most MAX_STEP_M so each linearisation stays valid.
        e_tool = st.e_tool
        n_tool = float(np.linalg.norm(e_tool))
        if n_tool > MAX_STEP_M:
            e_tool = e_tool * (MAX_STEP_M / n_tool)
        p, sigma = damping_factor(st.J, sigma0, p_s)
        x = dls_solve(st.J, np.concatenate([e_tool, st.e_rcm]), sigma)
        q[:ARM_DOF] += x[:ARM_DOF]
    raise InfeasibleError(
        f"shaft_end target {np.round(p_tool_d, 4).tolist()} m is out of reach with the shaft through the "
        f"trocar (residual {err:.2e} m after {max_iter} iterations)"
    )
