"""Computed-torque control (eq. 12-18) and the stability of its discrete closed loop.

tau = D(q) a_q + C(q, qd) qd + G(q) with a_q = qdd_d + Kd e_dot + Kp e (eq. 14-17), evaluated by
Pinocchio's recursive Newton-Euler algorithm as rnea(q, qd, a_q); with a perfect model the joint
error obeys e_ddot + Kd e_dot + Kp e = 0 (eq. 18).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import TaskError
from ..model.robot import JOINT_NAMES


def gain_vector(value: float | list[float], name: str) -> np.ndarray:
    """A gain given as a scalar or one value per joint, as an (8,) array."""
    v = np.broadcast_to(np.asarray(value, dtype=float), (8,)).copy()
    if not np.all(np.isfinite(v)) or np.any(v <= 0.0):
        raise TaskError(f"{name}: every gain must be a finite number > 0, got {np.asarray(value).tolist()}")
    return v


def computed_torque(
    model: Any,
    data: Any,
    q: np.ndarray,
    qd: np.ndarray,
    q_d: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
) -> np.ndarray:
    """Joint torques [N m] of eq. 14-17 at the measured state (q, qd), unclipped."""
    a_q = qdd_d + kd * (qd_d - qd) + kp * (q_d - q)
    return pin.rnea(model, data, q, qd, a_q).copy()


def error_matrix(kp: float, kd: float, dt: float) -> np.ndarray:
    """One control period of the error (e, e_dot) under the plant's semi-implicit Euler.

    a = -Kp e - Kd e_dot held over dt, then e_dot' = e_dot + a dt and e' = e + e_dot' dt: the
    discrete form of eq. 18 that PyBullet actually runs.
    """
    return np.array([[1.0 - kp * dt * dt, dt * (1.0 - kd * dt)], [-kp * dt, 1.0 - kd * dt]])


def spectral_radius(kp: float, kd: float, dt: float) -> float:
    """Largest |eigenvalue| of error_matrix: below 1 means the sampled loop is stable."""
    return float(np.max(np.abs(np.linalg.eigvals(error_matrix(kp, kd, dt)))))


def check_gains(kp: np.ndarray, kd: np.ndarray, rate_hz: float, extra_damping: np.ndarray | None = None) -> None:
    """Refuse gains the discrete loop at rate_hz cannot hold (Jury: Kd dt < 2, Kp dt^2 + 2 Kd dt < 4).

    extra_damping [1/s] per joint is the plant's uncompensated viscous damping divided by the joint's
    inertia: it acts like extra Kd the controller does not know about, so it counts against the rate.
    Raises TaskError naming the gain or the rate and the value.
    """
    dt = 1.0 / rate_hz
    extra = np.zeros(8) if extra_damping is None else extra_damping
    radii = [spectral_radius(float(kp[j]), float(kd[j] + extra[j]), dt) for j in range(8)]
    j = int(np.argmax(radii))
    if radii[j] < 1.0:
        return
    name, kd_eff = JOINT_NAMES[j], float(kd[j] + extra[j])
    kp_dt2, kd_dt = float(kp[j]) * dt * dt, kd_eff * dt
    detail = (f"Kd dt = {kd_dt:.3g} (must be < 2), Kp dt^2 + 2 Kd dt = {kp_dt2 + 2 * kd_dt:.3g} (must be < 4), "
              f"spectral radius {radii[j]:.4g} >= 1")
    need = _rate_needed(float(kp[j]), kd_eff)
    if extra[j] > 0.0 and spectral_radius(float(kp[j]), float(kd[j]), dt) < 1.0:
        raise TaskError(
            f"sim.rate_hz: {rate_hz:g} Hz cannot support sim.plant.joint_damping on {name} (it adds "
            f"{extra[j]:.4g} /s to Kd, unknown to the controller): {detail}; use at least {need:.0f} Hz"
        )
    # Name the gain that dominates the violated condition.
    key, value = ("sim.kd", kd[j]) if kd_dt >= 2.0 or 2.0 * kd_dt >= kp_dt2 else ("sim.kp", kp[j])
    raise TaskError(
        f"{key}: {value:g} on {name} makes the computed-torque loop unstable at sim.rate_hz {rate_hz:g} Hz: "
        f"{detail}; lower the gains or use at least {need:.0f} Hz"
    )


def _rate_needed(kp: float, kd: float) -> float:
    """Smallest rate [Hz] at which the loop is stable, with a 10 % margin."""
    # Kp dt^2 + 2 Kd dt < 4 is the binding condition (it implies Kd dt < 2): dt below its positive root.
    dt = (-2.0 * kd + math.sqrt(4.0 * kd * kd + 16.0 * kp)) / (2.0 * kp)
    return 1.1 / dt


def check_outer_gains(k1: float, k2: float, rate_hz: float) -> None:
    """The eq. 7 outer loop, e' = (1 - k dt) e per period, needs k dt < 2 (and < 1 to avoid ringing)."""
    dt = 1.0 / rate_hz
    for key, k in (("gains.k1", k1), ("gains.k2", k2)):
        if k * dt >= 1.0:
            raise TaskError(
                f"{key}: {k:g} /s is too high for sim.rate_hz {rate_hz:g} Hz (k dt = {k * dt:.3g}, must be < 1 "
                f"for the sampled RCM loop); use at least {1.1 * k:.0f} Hz"
            )


def torque_demand(model: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, effort: np.ndarray,
                  mass_scale: float = 1.0, damping: np.ndarray | None = None, stride: int = 10) -> np.ndarray:
    """Largest |tau| / effort limit per joint that the plan needs from the plant (every stride-th sample).

    tau = mass_scale rnea(q, qd, qdd) + damping qd: the plant's own inverse dynamics (its masses and
    inertias are the model's times mass_scale) plus its viscous damping. Above 1 no controller can
    track the plan on that joint.
    """
    data = model.createData()
    d = np.zeros(8) if damping is None else damping
    worst = np.zeros(8)
    for i in range(0, len(q), stride):
        tau = mass_scale * pin.rnea(model, data, q[i], qd[i], qdd[i]) + d * qd[i]
        worst = np.maximum(worst, np.abs(tau) / effort)
    return worst
