"""Collision checks of whole motions at the control rate, by conservative advancement (model/collision.py).

No pair's distance changes faster than the bound of eq. C1, |d_k'| <= sum_j R_kj |qd_j|. Integrated over the
samples it bounds how much each distance can have shrunk since a checked sample:

    S_ik = sum_j R_kj Q_ij,  Q_ij = sum_{l<i} dt_l max(a_lj, a_(l+1)j),  a_lj = |qd_lj| + |qdd_lj| dt_l / 2  (C2)

A pair at distance d_k (sample i) that must keep c_k is safe at every later sample, and between them,
while S_jk - S_ik < d_k - c_k (C3). Only the sample where the first pair's margin is used up is checked
next: densely near contact, rarely far from it, and never a collision missed between checks. The
smallest distance is refined around the closest checked sample (coarse passes over the samples between
its neighbours, narrowing to every sample near the best).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import InfeasibleError, Where
from ..model.collision import CollisionModel

REFINE_SAMPLES = 16  # coarse samples per pass of the closest approach's neighbourhood


class Closest(NamedTuple):
    """The closest approach of one kind of pair (scene or self) over a motion."""

    distance_m: float
    pair: tuple[str, str]
    index: int  # sample
    point_m: tuple[float, float, float]  # the nearest point on the first body


class Sweep(NamedTuple):
    """A motion's collision result: its closest approaches, the first violation (or None), samples checked."""

    scene: Closest | None
    self_: Closest | None
    violation: tuple[int, int] | None  # (sample, pair) of the first pair closer than it must be
    checked: int


def joint_travel(t: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None) -> np.ndarray:
    """(N, nv) Q of eq. C2: a bound on each joint's travel |dq_j| since the first sample [rad]; the pairs'
    S = Q R^T (each interval's speed bound taken joint by joint, which only enlarges S)."""
    dt = np.diff(t)
    if len(dt) == 0:
        return np.zeros((len(t), qd.shape[1]))
    pad = np.append(dt, dt[-1])[:, None]
    a = np.abs(qd) if qdd is None else np.abs(qd) + 0.5 * np.abs(qdd) * pad
    return np.vstack([np.zeros((1, a.shape[1])), np.cumsum(dt[:, None] * np.maximum(a[:-1], a[1:]), axis=0)])


def _next_check(Q: np.ndarray, R: np.ndarray, i: int, margin: np.ndarray) -> int:
    """The first sample after i where some pair may have used up its margin (eq. C3); len(Q) if none."""
    n = len(Q)
    block = 64
    a = i + 1
    while a < n:
        b = min(n, a + block)
        used = (((Q[a:b] - Q[i]) @ R.T) >= margin).any(axis=1)
        if used.any():
            return a + int(np.argmax(used))
        a, block = b, block * 2
    return n


def _closest(model: CollisionModel, q: np.ndarray, rows: np.ndarray, mask: np.ndarray) -> Closest | None:
    best: tuple[float, int, int] | None = None
    for i in rows:
        d = model.distances(q[i])
        k = int(np.argmin(np.where(mask, d, np.inf)))
        if best is None or d[k] < best[0]:
            best = (float(d[k]), int(i), k)
    if best is None:
        return None
    model.distances(q[best[1]])
    p = model.pairs[best[2]]
    return Closest(best[0], (p.a, p.b), best[1], tuple(float(v) for v in model.nearest_points(best[2])[0]))


def _refine(model: CollisionModel, q: np.ndarray, lo: int, hi: int, start: int, mask: np.ndarray) -> Closest:
    """The closest sample of the pairs in `mask` in [lo, hi]: coarse passes, each REFINE_SAMPLES samples wide
    around the previous one's best, down to every sample."""
    best = _closest(model, q, np.array([start]), mask)
    stride = max(1, (hi - lo) // REFINE_SAMPLES)
    while True:
        found = _closest(model, q, np.arange(lo, hi + 1, stride), mask)
        best = found if found.distance_m < best.distance_m else best
        if stride == 1:
            return best
        lo, hi = max(lo, best.index - stride), min(hi, best.index + stride)
        stride = max(1, stride // (REFINE_SAMPLES // 2))


def sweep(model: CollisionModel, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None = None,
          stop_at_violation: bool = True) -> Sweep:
    """Check a motion (t (N,), q, qd, qdd (N, 8)) by conservative advancement (eq. C2-C3)."""
    Q = joint_travel(t, qd, qdd)
    n = len(t)
    checked: list[int] = []
    best = {True: (np.inf, -1), False: (np.inf, -1)}  # self?: (distance, position in `checked`)
    violation = None
    i = 0
    while i < n:
        d = model.distances(q[i])
        checked.append(i)
        for kind in (True, False):
            sel = model.is_self == kind
            if sel.any() and d[sel].min() < best[kind][0]:
                best[kind] = (float(d[sel].min()), len(checked) - 1)
        margin = d - model.required
        if (margin <= 0.0).any():
            violation = violation or (i, int(np.argmin(margin)))
            if stop_at_violation:
                break
            i += 1
            continue
        i = _next_check(Q, model.levers, i, margin)
    out = {}
    for kind in (True, False):
        pos = best[kind][1]
        if pos < 0:
            out[kind] = None
            continue
        lo = checked[pos - 1] if pos > 0 else checked[pos]
        hi = checked[pos + 1] if pos + 1 < len(checked) else checked[pos]
        out[kind] = _refine(model, q, lo, hi, checked[pos], model.is_self == kind)
    return Sweep(out[False], out[True], violation, len(checked))


def collision_error(model: CollisionModel, result: Sweep, t: np.ndarray, q: np.ndarray, where: Where,
                    what: str) -> InfeasibleError:
    """The infeasibility of a motion's first violation: the two bodies, the time and the place."""
    i, k = result.violation
    d = model.distances(q[i])[k]
    point = model.nearest_points(k)[0]
    p = model.pairs[k]
    need = (f"{p.required_m * 1e3:.0f} mm (environment.clearance_m)" if not p.self_pair else "0 mm (itself)")
    gap = f"{d * 1e3:.1f} mm apart" if d > 0.0 else f"overlapping by {-d * 1e3:.1f} mm"
    remedy = ("move the obstacle, or the trocar and the stitches, so the arm can pass" if not p.self_pair
              else "move the trocar or the stitches: the arm folds onto itself here")
    msg = (f"{what} at t = {t[i]:.3f} s: {p.a} and {p.b} {gap} at {np.round(point, 3).tolist()} m "
           f"(they must keep {need})")
    return InfeasibleError(msg, "collision",
                           where.filled(Where(time_s=float(t[i]), point_m=tuple(float(v) for v in point))),
                           remedy, q[i])


def check_motion(model: CollisionModel, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None,
                 where: Where, what: str) -> Sweep:
    """Sweep a motion; raises InfeasibleError (category `collision`) at its first violation."""
    result = sweep(model, t, q, qd, qdd)
    if result.violation is not None:
        raise collision_error(model, result, t, q, where, what)
    return result
