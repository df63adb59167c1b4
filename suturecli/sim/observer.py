"""Joint-space disturbance observer on computed torque: the load and the model error, estimated and cancelled.

Computed torque (eq. 12-18) linearises the robot only as far as the model is right. Whatever it misses
(the needle-tissue wrench, unmodelled joint damping and friction, wrong masses) enters each joint as an
acceleration disturbance d: the plant does q_ddot = a + d instead of the commanded a, and the error obeys
e_ddot + Kd e_dot + Kp e = -d instead of eq. 18. For the light distal joints Kp M is small (q5: ~20 N m/rad
at Kp = 900), so a newton at the jaw would bend the tip by millimetres.

The observer measures d one period late, from the joint speeds the plant reports, and low-pass filters it:

    nu_k    = (qd_k - qd_{k-1}) / dt - a_{k-1}               (D1: measured minus commanded acceleration)
    d^_k    = d^_{k-1} + g (nu_k - d^_{k-1}),  g = 1 - exp(-w_o dt)   (D2: first-order filter, bandwidth w_o)
    a_k     = qdd_d + Kd e_dot + Kp e - d^_k                  (D3: the commanded acceleration, eq. 17 minus d^)
    tau_k   = rnea(q, qd, a_k)                                (D4: eq. 12-16)

With semi-implicit Euler (the plant's integrator) the speed difference over one period is exactly the
acceleration the plant made in it, so nu is d itself, one period late, and q_ddot follows a below w_o as
if the model were exact: e_ddot + Kd e_dot + Kp e = -(1 - Q) d with Q = w_o / (s + w_o). A constant
load leaves no error; a load that steps by d0 leaves a transient of about d0 / (e w_o w_n^2) instead of
d0 / w_n^2. The speeds are the plant's own (the simulated sensor adds noise to the angles only); noise on
the angles enters a through Kp e and drops out of nu, which compares the plant with that same a.

Anti-windup: when the torque is clipped at the effort limit, a_{k-1} in (D1) is the acceleration the
clipped torque gives in the model, aba(q, qd, clip(tau)), so saturation is not mistaken for a load.
`check_observer` refuses a bandwidth the sampled loop cannot hold before anything runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import TaskError
from ..model.robot import JOINT_NAMES

ObservedTorque = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
TorqueLaw = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (x_d, x, qdd_d) -> tau


def observer_gain(bandwidth_rad_s: np.ndarray, dt: float) -> np.ndarray:
    """Per-period filter gain g of (D2) for bandwidths w_o [rad/s] (0: the observer is off on that joint)."""
    return 1.0 - np.exp(-np.asarray(bandwidth_rad_s, dtype=float) * dt)


def make_torque_law(model: Any, kp: np.ndarray, kd: np.ndarray, gain: np.ndarray | None, dt: float,
                    effort: np.ndarray | None) -> TorqueLaw:
    """tau(x_d, x, qdd_d) of eq. 17 with (D1)-(D4), as a closure holding the observer's state.

    Args:
        model: the controller's Pinocchio model (the nominal one).
        kp, kd: (8,) gains of eq. 17 [1/s^2], [1/s].
        gain: (8,) g of (D2), observer_gain; None or 0 on a joint turns the observer off there.
        dt: control period [s].
        effort: (8,) torque limits [N m] the plant clips at; None: no limits (then no anti-windup).

    The returned function takes the reference x_d = [q_d; qd_d], the measured x = [q; qd] (16,) and the
    feedforward qdd_d (8,), and returns the unclipped torque (a new array). `law.applied` is the torque
    clipped at the effort limits, as a list of floats (what the plant gets); `law.estimate` is a view of d^.

    One period is one matrix product and one rnea: with z = [x_d - x; qd; qdd_d; d^_{k-1}; a_{k-1}; qd_{k-1}]
    (preallocated), [d^_k; a_k] = M z holds (D1)-(D3) and eq. 17 at once; d^_k and a_k (the model's
    acceleration of the clipped torque when it clips) are kept in z for the next period.
    """
    data = model.createData()
    rnea, aba, dot = pin.rnea, pin.aba, np.dot
    g = np.zeros(8) if gain is None else np.asarray(gain, dtype=float)
    if effort is None and np.any(g):
        raise ValueError("the disturbance observer needs the effort limits (anti-windup)")
    c_v, eye = g / dt, np.eye(8)
    # z: e (0:16) | qd (16:24) | qdd_d (24:32) | d^_{k-1} (32:40) | a_{k-1} (40:48) | qd_{k-1} (48:56)
    W = np.hstack([np.zeros((8, 16)), np.diag(c_v), np.zeros((8, 8)), np.diag(1.0 - g), np.diag(-g), np.diag(-c_v)])
    A = np.hstack([np.diag(kp), np.diag(kd), np.zeros((8, 8)), eye, np.zeros((8, 24))]) - W  # (D3): eq. 17 - d^
    M = np.ascontiguousarray(np.vstack([W, A]))  # (D2), (D3)
    z = np.zeros(56)
    e, zqd, zqdd, state, a_prev, qd_prev = z[:16], z[16:24], z[24:32], z[32:48], z[40:48], z[48:]
    out = np.zeros(16)
    a_cmd = out[8:]
    subtract = np.subtract
    clipped = effort is not None
    hi = np.asarray(effort, dtype=float).tolist() if clipped else []
    lo = [-v for v in hi]
    applied: list[float] = [0.0] * 8
    primed = [False]

    def law(x_d: np.ndarray, x: np.ndarray, qdd_d: np.ndarray) -> np.ndarray:
        q, qd = x[:8], x[8:]
        subtract(x_d, x, out=e)
        zqd[:] = qd
        zqdd[:] = qdd_d
        if not primed[0]:  # the first period has no measurement yet: d^ stays 0
            qd_prev[:] = qd
            primed[0] = True
        dot(M, z, out=out)
        tau = rnea(model, data, q, qd, a_cmd)  # (D4)
        state[:] = out  # d^_k, a_k for the next period
        qd_prev[:] = qd
        t = tau.tolist()
        if clipped:
            c = [l if v < l else h if v > h else v for v, l, h in zip(t, lo, hi)]  # noqa: FURB136 (hot path)
            if c != t:  # clipped: what the applied torque does (anti-windup)
                a_prev[:] = aba(model, data, q, qd, np.array(c))
            t = c
        applied[:] = t
        return tau

    law.applied = applied  # type: ignore[attr-defined]
    law.estimate = z[32:40]  # type: ignore[attr-defined]
    return law


def make_observed_torque(model: Any, gain: np.ndarray, dt: float, effort: np.ndarray) -> ObservedTorque:
    """tau(q, qd, a) of (D1)-(D4) for a given eq. 17 acceleration a: `make_torque_law` with Kp = Kd = 0.

    The returned function takes the measured q, qd and the acceleration a of eq. 17 (qdd_d + Kd e_dot +
    Kp e), and returns the unclipped torque; `torque.estimate` is a view of d^ (rad/s^2, per joint).
    """
    zero = np.zeros(8)
    law = make_torque_law(model, zero, zero, gain, dt, effort)
    x_d, x = np.zeros(16), np.zeros(16)

    def torque(q: np.ndarray, qd: np.ndarray, a: np.ndarray) -> np.ndarray:
        x[:8], x[8:] = q, qd
        return law(x_d, x, a)

    torque.estimate = law.estimate  # type: ignore[attr-defined]
    return torque


def observer_matrix(kp: float, kd: float, gain: float, dt: float, kappa: float = 1.0, beta: float = 0.0) -> np.ndarray:
    """One control period of a joint under (D1)-(D4) and the plant's semi-implicit Euler, as a 5x5 matrix.

    State z_k = (e_k, e_dot_k, a_{k-1}, e_dot_{k-1}, d^_{k-1}) of the regulation error (reference at rest).
    The plant makes kappa a - beta e_dot of a commanded a: kappa = 1 / sim.plant.mass_scale (the plant's
    inertia over the model's), beta the joint damping over the joint inertia [1/s] (`plant_damping_rate`).
    """

    def period(z: np.ndarray) -> np.ndarray:
        x, v, a_prev, v_prev, d_prev = z
        d = d_prev + gain * ((v - v_prev) / dt - a_prev - d_prev)  # (D1), (D2)
        a = -kp * x - kd * v - d  # (D3)
        v_next = v + dt * (kappa * a - beta * v)
        return np.array([x + dt * v_next, v_next, a, v, d])

    return np.column_stack([period(col) for col in np.eye(5)])  # the period is linear: its matrix by columns


def observer_radius(kp: float, kd: float, gain: float, dt: float, kappa: float, beta: float) -> float:
    """Largest |eigenvalue| of observer_matrix: below 1 means the sampled loop is stable."""
    return float(np.max(np.abs(np.linalg.eigvals(observer_matrix(kp, kd, gain, dt, kappa, beta)))))


def check_observer(kp: np.ndarray, kd: np.ndarray, bandwidth_rad_s: np.ndarray, rate_hz: float,
                   mass_scale: float = 1.0, extra_damping: np.ndarray | None = None) -> None:
    """Refuse observer bandwidths the sampled loop cannot hold on the nominal plant or on the task's plant.

    The plant's masses (mass_scale) and its joint damping (extra_damping [1/s] per joint, as in
    `check_gains`) enter through kappa and beta of observer_matrix. Raises TaskError naming the joint,
    the value and a cap on the bandwidths that holds every joint.
    """
    dt = 1.0 / rate_hz
    extra = np.zeros(8) if extra_damping is None else np.asarray(extra_damping, dtype=float)
    gains = observer_gain(bandwidth_rad_s, dt)
    plants = ((1.0, 0.0), (1.0 / mass_scale, None))  # (kappa, beta): the model itself, the task's plant

    def worst(j: int, g: float) -> float:
        return max(observer_radius(float(kp[j]), float(kd[j]), g, dt, kappa, extra[j] if beta is None else beta)
                   for kappa, beta in plants)

    radii = [worst(j, float(gains[j])) if gains[j] > 0.0 else 0.0 for j in range(8)]
    j = int(np.argmax(radii))
    if radii[j] < 1.0:
        return
    # Suggest a cap on every joint's bandwidth that holds them all. The radius is not monotonic in the
    # bandwidth (a plant much heavier than the model is unstable at low bandwidths and stable at high
    # ones), so the cap is searched on a grid, each joint checked at min(cap, its own bandwidth).
    requested = np.asarray(bandwidth_rad_s, dtype=float)
    on = np.flatnonzero(gains > 0.0)

    def holds(cap: float) -> bool:
        return all(worst(i, float(observer_gain(min(cap, requested[i]), dt))) < 1.0 for i in on)

    caps = [w for w in np.geomspace(1.0, float(requested.max()), 60)[::-1] if holds(w)][:1]
    hint = f"use at most {math.floor(caps[0]):d} rad/s" if caps else "turn it off (0)"
    raise TaskError(
        f"sim.observer_rad_s: {requested[j]:g} on {JOINT_NAMES[j]} makes the loop unstable at sim.rate_hz "
        f"{rate_hz:g} Hz with this plant (mass_scale {mass_scale:g}, joint damping {extra[j]:.4g} /s): spectral "
        f"radius {radii[j]:.4g} >= 1; {hint}"
    )
