"""Emulated joint dynamics: TM joints and disc drives following their commands (`suture emulate --arm servo`).

Each axis is a position loop with velocity feed-forward, stepped once per control cycle:

    a = w^2 (x_ref - x) + 2 zeta w (v_ref - x'),   |a| <= a_max,   |x'| <= v_max,   w = 2 pi bandwidth_hz

so the tracking error e = x_ref - x obeys e'' + 2 zeta w e' + w^2 e = x_ref'' while no limit is active. For
zeta = 1 its impulse response t exp(-w t) is never negative, hence |e| <= max|x_ref''| / w^2. Semi-implicit
Euler (velocity first) keeps the discrete loop stable for w cycle_s <= 0.5 (robot.py checks it).
"""

from __future__ import annotations

import numpy as np


class ServoLoop:
    """Axes (n,) tracking a reference position and velocity through a damped, limited position loop.

    An axis whose reference stands still and whose error is under `settle_x` (and speed under
    w settle_x) is put exactly on the reference: a critically damped loop only approaches its target,
    and a record that never stops changing would hide when the motion ended.
    """

    def __init__(
        self,
        x0: np.ndarray,
        bandwidth_hz: float,
        damping_ratio: float,
        accel_limit: np.ndarray | float,
        speed_limit: np.ndarray | float,
        settle_x: float,
    ) -> None:
        self.x = np.array(x0, dtype=float)
        self.xd = np.zeros_like(self.x)
        self.w = 2.0 * np.pi * float(bandwidth_hz)
        self.zeta = float(damping_ratio)
        self.a_max = np.broadcast_to(np.asarray(accel_limit, dtype=float), self.x.shape).copy()
        self.v_max = np.broadcast_to(np.asarray(speed_limit, dtype=float), self.x.shape).copy()
        self.settle_x = float(settle_x)
        self.stuck_at = np.full(self.x.shape, np.nan)  # a stuck axis stays at this value (nan: follows)

    def reset(self, x: np.ndarray) -> None:
        """Put the axes at x, at rest (free-drive); a stuck axis stays stuck at its new place."""
        self.x = np.array(x, dtype=float)
        self.xd = np.zeros_like(self.x)
        self.stuck_at = np.where(np.isnan(self.stuck_at), np.nan, self.x)

    def stick(self, axis: int) -> None:
        """Axis `axis` stops following its reference: it stays where it is from now on."""
        self.stuck_at[axis] = self.x[axis]
        self.xd[axis] = 0.0

    def step(self, x_ref: np.ndarray, v_ref: np.ndarray, dt: float) -> None:
        """Advance one control cycle of dt [s] toward the reference (x_ref, v_ref)."""
        if not self.xd.any() and not v_ref.any() and np.array_equal(self.x, x_ref):
            return  # at rest on a standing reference (the common idle case: nothing to integrate)
        a = self.w * self.w * (x_ref - self.x) + 2.0 * self.zeta * self.w * (v_ref - self.xd)
        a = np.minimum(np.maximum(a, -self.a_max), self.a_max)
        xd = np.minimum(np.maximum(self.xd + a * dt, -self.v_max), self.v_max)
        x = self.x + xd * dt
        if not v_ref.any():
            settled = (np.abs(x_ref - x) < self.settle_x) & (np.abs(xd) < self.w * self.settle_x)
            if settled.any():
                x, xd = np.where(settled, x_ref, x), np.where(settled, 0.0, xd)
        if self._stuck:
            stuck = ~np.isnan(self.stuck_at)
            x, xd = np.where(stuck, self.stuck_at, x), np.where(stuck, 0.0, xd)
        self.x, self.xd = x, xd

    @property
    def _stuck(self) -> bool:
        return not np.isnan(self.stuck_at).all()


def brake_reference(x_ref: np.ndarray, v_ref: np.ndarray, a_max: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One cycle of a reference braking to rest at a_max: (x_ref, v_ref) after dt [s]."""
    v_new = v_ref - np.sign(v_ref) * np.minimum(np.abs(v_ref), a_max * dt)
    return x_ref + 0.5 * (v_ref + v_new) * dt, v_new


def rate_limited_reference(
    x_ref: np.ndarray, target: np.ndarray, v_max: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One cycle of a reference moving straight to `target` at up to v_max: (x_ref, v_ref) after dt [s]."""
    step = np.minimum(np.maximum(target - x_ref, -v_max * dt), v_max * dt)
    return x_ref + step, step / dt


def profile_reference(
    x_ref: np.ndarray, v_ref: np.ndarray, target: np.ndarray, v_max: float, a_max: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One cycle of a drive's profile generator: to `target` at up to v_max and a_max, braking in time.

    The speed aimed for is the braking curve v = sqrt(2 a_max |e|) (capped at v_max) toward the target;
    the reference reaches it at a_max and lands on the target when the next step would pass it.
    """
    e = target - x_ref
    v_aim = np.sign(e) * np.minimum(v_max, np.sqrt(2.0 * a_max * np.abs(e)))
    v_new = v_ref + np.minimum(np.maximum(v_aim - v_ref, -a_max * dt), a_max * dt)
    x_new = x_ref + 0.5 * (v_ref + v_new) * dt
    land = (np.sign(target - x_new) != np.sign(e)) | (np.abs(target - x_new) < 0.5 * a_max * dt * dt)
    land &= np.abs(v_new) <= 2.0 * a_max * dt
    return np.where(land, target, x_new), np.where(land, 0.0, v_new)
