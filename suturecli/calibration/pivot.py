"""Pivot calibration of the jaw tip: the tip is held on one fixed point while the wrist and arm move.

With (R_i, p_i) the yaw-link frame of pose i in the base frame, the unknown tip offset t (yaw-link frame,
the robot file's `tool.jaw_tip_offset_m`) and the unknown pivot x (base frame) satisfy R_i t + p_i = x.
Stacking the poses gives the linear least-squares problem

    [R_i  -I] [t; x] = -p_i,   i = 1..n   (3n equations, 6 unknowns).

Eliminating x leaves the normal matrix of t alone, N_t = n (I - Rbar^T Rbar) with Rbar = mean R_i: t is
observable only along directions the orientations turn about, so the smallest eigenvalue of N_t gives
the "weakest-axis rotation" sin^2(theta_w) = lambda_min(N_t) / n (a pure roll about the jaw axis leaves
the tip's component along that axis unknown: theta_w = 0). The residuals carry 3n - 6 degrees of
freedom; the 1-sigma covariance of [t; x] is s^2 (M^T M)^-1 with s^2 = sum |r_i|^2 / (3n - 6).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import TaskError

MIN_POSES = 6
MIN_ROTATION_DEG = 10.0  # weakest-axis rotation below this leaves part of the offset ill-defined
SAME_POSE_M = 1e-5
SAME_POSE_RAD = 1e-5


class PivotFit(NamedTuple):
    """Least-squares tip offset and pivot point with residuals and uncertainty."""

    tip_offset_m: np.ndarray  # (3,) in the yaw-link frame
    pivot_m: np.ndarray  # (3,) in the base frame
    residuals_m: np.ndarray  # (n,) |R_i t + p_i - x|
    rms_m: float
    max_m: float
    worst_pose: int  # 0-based
    rotation_spread_deg: float  # largest rotation between two poses
    weakest_rotation_deg: float  # theta_w of the module docstring
    singular_values: np.ndarray  # of the stacked 3n x 6 matrix, descending
    sigma_tip_m: np.ndarray  # (3,) 1-sigma of the offset components
    sigma_pivot_m: np.ndarray  # (3,)
    n_poses: int


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of the rotation R_a^T R_b [deg]: the norm of its axis-angle vector log3 (accurate at small angles too,
    where acos((trace - 1) / 2) loses half the digits)."""
    return math.degrees(float(np.linalg.norm(pin.log3(R_a.T @ R_b))))


def weakest_rotation_deg(R: np.ndarray) -> float:
    """theta_w with sin^2(theta_w) = lambda_min(I - Rbar^T Rbar) [deg] (module docstring)."""
    Rbar = R.mean(axis=0)
    lam = float(np.linalg.eigvalsh(np.eye(3) - Rbar.T @ Rbar)[0])
    return math.degrees(math.asin(math.sqrt(min(1.0, max(0.0, lam)))))


def distinct_poses(R: np.ndarray, p: np.ndarray) -> int:
    """Number of different yaw-link frames (a pose recorded twice counts once)."""
    kept: list[int] = []
    for i in range(len(R)):
        if not any(
            np.abs(R[i] - R[j]).max() < SAME_POSE_RAD and np.linalg.norm(p[i] - p[j]) < SAME_POSE_M for j in kept
        ):
            kept.append(i)
    return len(kept)


def check_pivot_poses(
    R: np.ndarray, p: np.ndarray, min_poses: int = MIN_POSES, min_rotation_deg: float = MIN_ROTATION_DEG
) -> None:
    """Refuse poses that cannot fix the tip: too few, repeated, or turning about too few axes (exit 2)."""
    n = len(R)
    if n < min_poses:
        raise TaskError(
            f"{n} pose(s) recorded; pivot calibration needs at least {min_poses}, with the tip held on one point"
        )
    k = distinct_poses(R, p)
    if k < min_poses:
        raise TaskError(
            f"only {k} distinct pose(s) among {n} (the others repeat a pose); move the wrist and arm between "
            f"recordings to get at least {min_poses} different orientations"
        )
    theta = weakest_rotation_deg(R)
    if theta < min_rotation_deg:
        raise TaskError(
            f"the jaw orientations turn only {theta:.2f} deg about their weakest axis; tilt the wrist (pitch and "
            f"yaw) and roll the shaft so they vary by at least {min_rotation_deg:g} deg about every axis, "
            f"keeping the tip on the point"
        )


def fit_pivot(R: np.ndarray, p: np.ndarray) -> PivotFit:
    """Solve [R_i -I][t; x] = -p_i in the least-squares sense (call check_pivot_poses first)."""
    n = len(R)
    M = np.zeros((3 * n, 6))
    M[:, :3] = R.reshape(3 * n, 3)
    M[:, 3:] = -np.tile(np.eye(3), (n, 1))
    y = -p.reshape(3 * n)
    sol, _, _, sv = np.linalg.lstsq(M, y, rcond=None)
    t, x = sol[:3], sol[3:]
    r = np.einsum("nij,j->ni", R, t) + p - x[None, :]
    res = np.linalg.norm(r, axis=1)
    s2 = float(res @ res) / max(3 * n - 6, 1)
    cov = s2 * np.linalg.inv(M.T @ M)
    sigma = np.sqrt(np.diag(cov))
    spread = max((rotation_angle_deg(R[i], R[j]) for i in range(n) for j in range(i + 1, n)), default=0.0)
    return PivotFit(
        tip_offset_m=t,
        pivot_m=x,
        residuals_m=res,
        rms_m=float(np.sqrt(np.mean(res**2))),
        max_m=float(res.max()),
        worst_pose=int(np.argmax(res)),
        rotation_spread_deg=spread,
        weakest_rotation_deg=weakest_rotation_deg(R),
        singular_values=sv,
        sigma_tip_m=sigma[:3],
        sigma_pivot_m=sigma[3:],
        n_poses=n,
    )


def pivot_sanity(
    fit: PivotFit, current_offset_m: np.ndarray, max_rms_m: float, max_sigma_m: float, max_change_m: float
) -> list[str]:
    """Reasons the offset must not be written (empty when it passes); the fit is still shown."""
    problems = []
    change = float(np.linalg.norm(fit.tip_offset_m - current_offset_m))
    if change > max_change_m:
        problems.append(
            f"the tip offset moved {change * 1e3:.2f} mm from the robot file's {np.round(current_offset_m, 5).tolist()} m, "
            f"more than {max_change_m * 1e3:.1f} mm: the tip slipped on the point or the instrument is not this one"
        )
    worst_sigma = float(fit.sigma_tip_m.max())
    if fit.rms_m > max_rms_m:
        problems.append(
            f"RMS pivot residual {fit.rms_m * 1e3:.3f} mm is above the bound {max_rms_m * 1e3:.3f} mm: the jaw tip "
            f"did not stay on one point (farthest: pose {fit.worst_pose + 1}, {fit.max_m * 1e3:.3f} mm); record "
            f"again with the tip held in a divot"
        )
    elif worst_sigma > max_sigma_m:
        problems.append(
            f"1-sigma uncertainty of the offset {worst_sigma * 1e3:.3f} mm is above the bound "
            f"{max_sigma_m * 1e3:.3f} mm; turn the instrument more or record more poses"
        )
    return problems
