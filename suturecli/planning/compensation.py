"""Tip compensation by recursion (eq. 37-38), with the earlier corrections accumulated.

As printed, eq. 38 restarts from the target each time (x(k+1) = x_circle + e(k)), which drops the
earlier corrections; here cmd_{k+1} = cmd_k + e_k (docs/method.md "Tip compensation").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..errors import InfeasibleError


class Compensated(NamedTuple):
    q: np.ndarray  # joints reaching the target
    errors: np.ndarray  # |e_k| of every iteration [m] (the paper's Fig. 13)
    iterations: int  # iterations until |e_k| < tol


def compensate_tip(
    solve: Callable[[np.ndarray], np.ndarray],
    tip_of: Callable[[np.ndarray], np.ndarray],
    target: np.ndarray,
    tol: float,
    max_iterations: int,
    where: str = "",
) -> Compensated:
    """Iterate cmd_0 = target, e_k = target - tip(solve(cmd_k)), cmd_{k+1} = cmd_k + e_k (eq. 37-38).

    The scalar form for one target; `waypoints.SegmentSolver` runs the same recursion over a whole
    segment (iterations 3.. batched) and is what the planner uses.

    `solve(cmd)` places P_tool at cmd with the shaft through the trocar and the wrist at R_d (steps
    3-4); `tip_of(q)` is the full 8-joint forward kinematics of the jaw tip.
    """
    cmd = np.array(target, dtype=float)
    errors = []
    for k in range(1, max_iterations + 1):
        q = solve(cmd)
        e = target - tip_of(q)
        err = float(np.linalg.norm(e))
        errors.append(err)
        if err < tol:
            return Compensated(q, np.array(errors), k)
        cmd = cmd + e
    raise not_converged(where, errors[-1], max_iterations)


def not_converged(where: str, last_error_m: float, max_iterations: int) -> InfeasibleError:
    """The error for a waypoint whose compensation did not reach its tolerance."""
    return InfeasibleError(
        f"{where}tip compensation did not converge: {last_error_m:.2e} m after {max_iterations} iterations "
        f"(compensation.max_iterations)", "convergence",
        remedy="raise compensation.max_iterations or compensation.tol_m, or move the stitch away from a singular pose")
