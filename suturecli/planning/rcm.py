"""RCM-constrained damped-least-squares control of q1..q5 (eq. 1-7, 19-23).

Full-rank form (docs/method.md "2. Planning a throw", the full-rank RCM task): the unknowns are q1..q5 plus lambda, the position of the
RCM point along the shaft, so J is a square 6x6 matrix and p = sqrt(det(J J^T)) = |det J| is
positive away from singular poses. The lambda-dot column is (P_tool - P) [m]; joint columns in m/rad.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from ..errors import InfeasibleError, Where
from ..model.kinematics import ARM_DOF, Kinematics

MAX_STEP_M = 0.004  # largest tool move per iteration of solve_rcm_position
MAX_JOINT_STEP_RAD = 0.2  # largest joint move per iteration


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
    ws = _workspace(kin)
    lam = _newton_system(ws, q, p_tool_d, trocar)
    return RcmState(ws.rhs[:3].copy(), ws.rhs[3:].copy(), lam, ws.J.copy())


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


def dls_step(J: np.ndarray, rhs: np.ndarray, sigma0: float, p_s: float) -> tuple[np.ndarray, float, float]:
    """(J^+_sigma rhs, p, sigma) with one LU factorisation: p = |det J| from its pivots (eq. 21-23).

    Same result as damping_factor + dls_solve, about three times cheaper (the hot path of the
    planner and of the online controller).
    """
    lu, _, x, info = dgesv(J, rhs)
    p = 0.0 if info > 0 else abs(float(lu.diagonal().prod()))
    if p < p_s:
        sigma = sigma0 * (1.0 - p / p_s)
        if sigma > 0.0 or info > 0:
            x = J.T @ np.linalg.solve(J @ J.T + sigma * np.eye(J.shape[0]), rhs)
        return x, p, sigma
    return x, p, 0.0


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
    rhs = np.concatenate([v_tool_d + k1 * st.e_tool, k2 * st.e_rcm])
    x, p, sigma = dls_step(st.J, rhs, sigma0, p_s)
    return RcmStep(x[:ARM_DOF], float(x[ARM_DOF]), p, sigma, st)


class RcmSolution(NamedTuple):
    q: np.ndarray  # (8,) with q1..q5 solved, q6..q8 as given
    lam: float  # trocar projection on the shaft at the solution
    steps: int  # Newton steps taken


class _Workspace:
    """Preallocated buffers and frame ids for the hot loop of solve_rcm_position."""

    def __init__(self, kin: Kinematics) -> None:
        self.kin, self.model, self.data = kin, kin.model, kin.data
        self.f_P, self.f_tool = kin.robot.frame_ids["instrument_base"], kin.robot.frame_ids["shaft_end"]
        self.J = np.zeros((6, ARM_DOF + 1))
        self.rhs = np.zeros(6)


def _workspace(kin: Kinematics) -> _Workspace:
    # kept on the Kinematics object: its lifetime, its data, no global cache
    ws = getattr(kin, "_rcm_workspace", None)
    if ws is None:
        ws = _Workspace(kin)
        kin._rcm_workspace = ws  # type: ignore[attr-defined]
    return ws


def _shaft_residual(ws: _Workspace, q: np.ndarray, d: list[float], c: list[float]) -> tuple[float, float]:
    """(max-norm residual of eq. 4-5, lambda) at q by forward kinematics only (scalar maths: 3-vectors
    are cheaper as Python floats than as numpy arrays)."""
    pin.forwardKinematics(ws.model, ws.data, q)
    P = pin.updateFramePlacement(ws.model, ws.data, ws.f_P).translation.tolist()
    T = pin.updateFramePlacement(ws.model, ws.data, ws.f_tool).translation.tolist()
    a = [T[0] - P[0], T[1] - P[1], T[2] - P[2]]
    w = [c[0] - P[0], c[1] - P[1], c[2] - P[2]]
    lam = (w[0] * a[0] + w[1] * a[1] + w[2] * a[2]) / (a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    err = max(abs(d[i] - T[i]) for i in range(3))
    err = max(err, max(abs(w[i] - lam * a[i]) for i in range(3)))
    return err, lam


def _newton_system(ws: _Workspace, q: np.ndarray, d: np.ndarray, c: np.ndarray) -> float:
    """Fill ws.J (eq. 6, full rank) and ws.rhs = [e_tool; e_RCM] (eq. 4-5) at q; returns lambda."""
    J, rhs = ws.J, ws.rhs
    P, T, J_P, J_T = ws.kin.point_jacobians(q)
    axis = T - P
    lam = float((c - P) @ axis) / float(axis @ axis)
    J[:3, :ARM_DOF] = J_T
    J[3:, :ARM_DOF] = J_P
    J[3:, :ARM_DOF] += lam * (J_T - J_P)
    J[3:, ARM_DOF] = axis
    rhs[:3] = d - T
    rhs[3:] = c - P - lam * axis
    return lam


def solve_rcm_position(
    kin: Kinematics,
    q0: np.ndarray,
    p_tool_d: np.ndarray,
    trocar: np.ndarray,
    sigma0: float,
    p_s: float,
    tol: float = 1e-12,
    max_iter: int = 60,
    where: str = "",
) -> RcmSolution:
    """Drive q1..q5 to P_tool = p_tool_d with the shaft through the trocar.

    Repeated eq. 7 steps with unit gain per step (k dt = 1: a damped Gauss-Newton iteration, the
    same J and J^+_sigma as rcm_step) from q0; q6..q8 are returned unchanged. The first step is
    taken unconditionally (callers pass a guess, never a solution), and convergence is tested by
    forward kinematics only. On return kin.data holds the forward kinematics of the solution.
    Raises InfeasibleError when it does not converge.
    """
    ws = _workspace(kin)
    q = np.array(q0, dtype=float)
    d_list, c_list = p_tool_d.tolist(), trocar.tolist()
    err = math.inf
    for steps in range(1, max_iter + 1):
        _newton_system(ws, q, p_tool_d, trocar)
        rhs = ws.rhs
        # Far from the solution the lever about the trocar makes the map strongly nonlinear: take
        # the tool error in steps of at most MAX_STEP_M so each linearisation stays valid.
        n_tool = math.sqrt(float(rhs[:3] @ rhs[:3]))
        if n_tool > MAX_STEP_M:
            rhs[:3] *= MAX_STEP_M / n_tool
        dq = dls_step(ws.J, rhs, sigma0, p_s)[0][:ARM_DOF]
        big = float(np.abs(dq).max())
        if big > MAX_JOINT_STEP_RAD:  # near a singularity: stay on the branch we are on
            dq *= MAX_JOINT_STEP_RAD / big
        q[:ARM_DOF] += dq
        err, lam = _shaft_residual(ws, q, d_list, c_list)
        if err < tol:
            return RcmSolution(q, lam, steps)
    p, _ = damping_factor(ws.J, sigma0, p_s)
    beyond = float(np.linalg.norm(p_tool_d - trocar)) - kin.robot.shaft_length_m
    if p < p_s:
        why, category = f"singular: p = |det J| = {p:.1e} is below damping.p_s = {p_s:g} (eq. 22)", "singular"
    elif beyond > 0.0:
        why, category = f"{beyond * 1e3:.0f} mm farther from the trocar than the shaft is long", "reach"
    else:
        why, category = "the arm cannot put it there", "reach"
    raise InfeasibleError(
        f"{where}shaft_end target {np.round(p_tool_d, 4).tolist()} m is out of reach with the shaft through the "
        f"trocar (residual {err:.2e} m after {max_iter} iterations): {why}", category,
        Where(point_m=tuple(float(v) for v in p_tool_d)), q=q)
