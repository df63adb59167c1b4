"""Smooth joint trajectories on the control-rate grid (docs/method.md "Trajectory")."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np


def time_law(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic u(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivatives in tau.

    Zero velocity and acceleration at both ends, so segments chain with C2 continuity.
    """
    t = np.asarray(tau, dtype=float)
    u = t**3 * (10.0 - 15.0 * t + 6.0 * t * t)
    du = 30.0 * t * t * (1.0 - t) ** 2
    ddu = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    return u, du, ddu


# Peak speed of the quintic over its mean: u'(tau) = 30 tau^2 (1 - tau)^2 is largest at tau = 1/2, where it is
# 30/16 = 15/8; a move of D in T peaks at (15/8) D / T, so a move whose speed must stay under v takes (15/8) D / v.
QUINTIC_PEAK_SPEED = 15.0 / 8.0


def quintic_duration(distance: float | np.ndarray, peak_speed: float | np.ndarray) -> float | np.ndarray:
    """Duration T of a `time_law` move over `distance` that peaks at `peak_speed`: T = (15/8) D / v (elementwise)."""
    return QUINTIC_PEAK_SPEED * distance / peak_speed


TimeLaw = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]  # tau -> (u, u', u'')


def cruise_law(ramp_fraction: float) -> TimeLaw:
    """u(tau) with a constant speed between two smooth ramps, each `ramp_fraction` of the duration.

    The speed ramps up as the quintic smoothstep S(x) = 10x^3 - 15x^4 + 6x^5 of time, so velocity,
    acceleration and jerk are continuous and the ends are at rest (zero speed and acceleration):
    segments chain with C2 continuity as with `time_law`. The cruise speed is 1/(1 - rho) in u per
    unit tau, so a distance D covered in time T peaks at D / (T - 2 rho T / 2) = D / (T (1 - rho)).
    """
    rho = float(ramp_fraction)
    if not 0.0 < rho <= 0.5:
        raise ValueError(f"ramp fraction must be in (0, 0.5], got {rho}")
    V = 1.0 / (1.0 - rho)

    def law(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
        up, down = t < rho, t > 1.0 - rho
        x = np.where(up, t / rho, np.where(down, (1.0 - t) / rho, 1.0))
        S = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
        I = x**4 * (2.5 - 3.0 * x + x * x)  # integral of S from 0 to x
        dS = 30.0 * x * x * (1.0 - x) ** 2
        u = np.where(up, V * rho * I, np.where(down, 1.0 - V * rho * I, V * (t - 0.5 * rho)))
        du = V * S
        ddu = np.where(up, V * dS / rho, np.where(down, -V * dS / rho, 0.0))
        return u, du, ddu

    return law


class Samples(NamedTuple):
    u: np.ndarray  # path parameter of each sample
    q: np.ndarray  # (N, 8) [rad]
    qd: np.ndarray  # [rad/s]
    qdd: np.ndarray  # [rad/s^2]


def sample_segment(u_way: np.ndarray, q_way: np.ndarray, duration_s: float, t_local: np.ndarray,
                   law: TimeLaw = time_law) -> Samples:
    """Sample a segment whose waypoints q_way sit at path parameters u_way, timed by `law` (quintic).

    q(u) is a C2 cubic spline through the waypoints; q(t) = q(u(t/T)), so
    qd = q'(u) u', qdd = q''(u) u'^2 + q'(u) u''.
    """
    from scipy.interpolate import CubicSpline  # here: the emulator and the batch client use this module's constant

    spline = CubicSpline(u_way, q_way, axis=0, bc_type="not-a-knot")
    tau = np.clip(t_local / duration_s, 0.0, 1.0)
    u, du, ddu = law(tau)
    du = du / duration_s
    ddu = ddu / duration_s**2
    q = spline(u)
    dq = spline(u, 1)
    ddq = spline(u, 2)
    qd = dq * du[:, None]
    qdd = ddq * (du * du)[:, None] + dq * ddu[:, None]
    return Samples(u, q, qd, qdd)


def grid_duration(duration_s: float, rate_hz: float) -> float:
    """Duration rounded to a whole number of control periods."""
    return max(1, round(duration_s * rate_hz)) / rate_hz
