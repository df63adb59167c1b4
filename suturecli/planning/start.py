"""Find an RCM-respecting starting configuration automatically (no hand-tuned seed per task)."""

from __future__ import annotations

import math

import numpy as np

from ..model.kinematics import ARM_DOF, Kinematics

SEED = 20240611
N_SEEDS = 96


def flange_ik(
    kin: Kinematics, seed: np.ndarray, p_flange_d: np.ndarray, z_d: np.ndarray, iters: int = 40
) -> np.ndarray | None:
    """q1..q5 putting the flange at p_flange_d with its z axis along z_d (5 constraints), or None.

    Damped least squares on the flange frame Jacobian; the roll q6 is left as seeded.
    """
    q = np.array(seed, dtype=float)
    for _ in range(iters):
        oMf, J = kin.flange_jacobian(q)
        R = oMf.rotation
        w = np.cross(R[:, 2], z_d)  # rotation that turns z toward z_d
        # Roll about z is free: keep only the two angular rows normal to z (a square 5x5 system).
        e = np.concatenate([p_flange_d - oMf.translation, R[:, :2].T @ w])
        if float(np.abs(e).max()) < 1e-11:
            return q
        A = np.vstack([J[:3, :ARM_DOF], R[:, :2].T @ J[3:, :ARM_DOF]])
        dq = A.T @ np.linalg.solve(A @ A.T + 1e-8 * np.eye(5), e)
        big = float(np.abs(dq).max())
        if big > 0.5:
            dq *= 0.5 / big
        q[:ARM_DOF] += dq
    return None


def _margin(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    return float(np.min(np.minimum(q[:ARM_DOF] - lower[:ARM_DOF], upper[:ARM_DOF] - q[:ARM_DOF])))


def start_candidates(
    kin: Kinematics, p_tool_d: np.ndarray, trocar: np.ndarray, max_candidates: int = 4
) -> list[np.ndarray]:
    """Distinct arm configurations with P_tool at p_tool_d and the shaft through the trocar.

    The shaft must lie on the line trocar -> P_tool, so the flange pose follows from the tool
    length; flange IK is solved from a fixed set of pseudo-random seeds and the distinct solutions
    are ranked by their joint-limit margin (best first). Deterministic.
    """
    lim = kin.robot.limits
    u = p_tool_d - trocar
    u = u / np.linalg.norm(u)
    length = kin.robot.adapter_length_m + kin.robot.shaft_length_m
    p_flange = p_tool_d - length * u
    found: list[tuple[float, np.ndarray]] = []
    rng = np.random.default_rng(SEED)  # fixed seed: the same task always gives the same start
    for _ in range(N_SEEDS):
        seed = np.zeros(8)
        seed[:ARM_DOF] = rng.uniform(-math.pi, math.pi, ARM_DOF)
        q = flange_ik(kin, seed, p_flange, u)
        if q is None:
            continue
        q[:ARM_DOF] = (q[:ARM_DOF] + math.pi) % (2 * math.pi) - math.pi
        if np.any(q < lim.lower) or np.any(q > lim.upper):
            continue
        if any(np.abs(q[:ARM_DOF] - other[:ARM_DOF]).max() < 1e-3 for _, other in found):
            continue
        found.append((_margin(q, lim.lower, lim.upper), q))
        if len(found) >= max_candidates:
            break
    found.sort(key=lambda mq: -mq[0])
    return [q for _, q in found[:max_candidates]]
