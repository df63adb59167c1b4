"""Collision checks of whole motions at the control rate, by conservative advancement (model/collision.py).

No pair's distance changes faster than the bound of eq. C1, |d_k'| <= sum_j R_kj |qd_j|. Integrated over the
samples it bounds how much each distance can have shrunk since a checked sample:

    S_ik = sum_j R_kj Q_ij,  Q_ij = sum_{l<i} dt_l max(a_lj, a_(l+1)j),  a_lj = |qd_lj| + |qdd_lj| dt_l / 2  (C2)

A pair at distance d_k (sample i) that must keep c_k is safe at every later sample j while
S_jk - S_ik < d_k - c_k (C3). Only the sample where the first pair's margin may be used up is checked
next: densely near contact, rarely far from it, and no sample's collision missed between checks. The
smallest distance is refined, for the pair that has it, around the closest checked sample (coarse passes over the samples between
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
    other_m: tuple[float, float, float]  # and on the second


class Sweep(NamedTuple):
    """A motion's collision result: its closest approaches, the first violation (or None), samples checked."""

    scene: Closest | None
    self_: Closest | None
    violation: tuple[int, int] | None  # (sample, pair) of the first pair closer than it must be
    checked: int


def joint_travel(t: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None) -> np.ndarray:
    """(N, nv) Q of eq. C2: a bound on each joint's travel |dq_j| since the first sample [rad]; the pairs'
    S = Q R^T (each interval's speed bound taken joint by joint, which only enlarges S).

    Built in one (N, nv) array plus one temporary: a 20-throw plan has 224 000 samples.
    """
    dt = np.diff(t)
    if len(dt) == 0:
        return np.zeros((len(t), qd.shape[1]))
    a = np.abs(qd)
    if qdd is not None:
        half = np.abs(qdd)
        half *= 0.5
        half *= np.append(dt, dt[-1])[:, None]
        a += half
        del half
    Q = np.empty_like(a)
    Q[0] = 0.0
    np.maximum(a[:-1], a[1:], out=Q[1:])
    Q[1:] *= dt[:, None]
    np.cumsum(Q[1:], axis=0, out=Q[1:])
    return Q


def pair_groups(model: CollisionModel) -> tuple[np.ndarray, np.ndarray]:
    """(group of each pair, (groups, nv) levers): pairs with the same levers share one bound S."""
    rows, index = np.unique(np.round(model.levers, 9), axis=0, return_inverse=True)
    return index.ravel(), rows


class _Bounds:
    """S of eq. C2 per group, each row raised above the one before, so that the next sample of every group
    (eq. C3) is one search over the rows laid end to end.

    S is held for BLOCK samples at a time, the search going on block by block: the whole (groups, N) S of a
    20-throw plan is over 100 MB. The numbers are those of the whole S; one block serves the searches from
    every sample in it (a product per search would cost more than the sweep's distances).
    """

    BLOCK = 4096  # samples of S held

    def __init__(self, Q: np.ndarray, R: np.ndarray) -> None:
        self.Q, self.R, self.n = Q, R, len(Q)
        self.base = np.concatenate([[0.0], np.cumsum((self.R @ self.Q[-1:].T)[:, 0] + 1.0)[:-1]])
        self._start, self._S = 0, np.empty((len(R), 0))

    def _hold(self, start: int) -> None:
        """Hold the block of S from sample start."""
        S = self.R @ self.Q[start:start + self.BLOCK].T
        S += self.base[:, None]
        self._start, self._S = start, S

    def next_check(self, i: int, group_margin: np.ndarray) -> int:
        """The first sample after i where some group of pairs may have used up its margin; n if none."""
        if not self._start <= i < self._start + self._S.shape[1]:
            self._hold(i)
        target = self._S[:, i - self._start] + group_margin
        while True:
            width = self._S.shape[1]
            pos = np.searchsorted(self._S.ravel(), target, side="left") - np.arange(len(target)) * width
            if (pos < width).any() or self._start + width >= self.n:
                return self._start + int(pos.min())
            self._hold(self._start + width)  # no group's margin runs out in this block: on to the next


def _closest(model: CollisionModel, q: np.ndarray, rows: np.ndarray, k: int) -> Closest:
    """The sample of `rows` where pair k is closest."""
    best: tuple[float, int] | None = None
    for i in rows:
        d = model.pair_distance(q[i], k)
        if best is None or d < best[0]:
            best = (d, int(i))
    model.pair_distance(q[best[1]], k)
    p = model.pairs[k]
    a, b = model.nearest_points(k)
    return Closest(best[0], (p.a, p.b), best[1], tuple(float(v) for v in a), tuple(float(v) for v in b))


def _refine(model: CollisionModel, q: np.ndarray, lo: int, hi: int, start: int, k: int) -> Closest:
    """The closest sample of pair k (the closest at the checked samples) in [lo, hi]: coarse passes, each
    REFINE_SAMPLES samples wide around the previous one's best, down to every sample."""
    best = _closest(model, q, np.array([start]), k)
    stride = max(1, (hi - lo) // REFINE_SAMPLES)
    while True:
        found = _closest(model, q, np.arange(lo, hi + 1, stride), k)
        best = found if found.distance_m < best.distance_m else best
        if stride == 1:
            return best
        lo, hi = max(lo, best.index - stride), min(hi, best.index + stride)
        stride = max(1, stride // (REFINE_SAMPLES // 2))


def sweep(model: CollisionModel, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None = None,
          stop_at_violation: bool = True) -> Sweep:
    """Check a motion (t (N,), q, qd, qdd (N, 8)) by conservative advancement (eq. C2-C3)."""
    group, R = pair_groups(model)
    bounds = _Bounds(joint_travel(t, qd, qdd), R)
    order = np.argsort(group, kind="stable")  # pairs by group, for each group's smallest margin
    starts = np.flatnonzero(np.r_[True, np.diff(group[order]) != 0])
    kinds = {kind: np.flatnonzero(model.is_self == kind) for kind in (True, False)}
    n = len(t)
    checked: list[int] = []
    best = {True: (np.inf, -1, -1), False: (np.inf, -1, -1)}  # self?: (distance, position in `checked`, pair)
    violation = None
    i = 0
    while i < n:
        d = model.distances(q[i])
        checked.append(i)
        for kind, idx in kinds.items():
            if len(idx):
                k = int(idx[np.argmin(d[idx])])
                if d[k] < best[kind][0]:
                    best[kind] = (float(d[k]), len(checked) - 1, k)
        margin = d - model.required
        if (margin <= 0.0).any():
            violation = violation or (i, int(np.argmin(margin)))
            if stop_at_violation:
                break
            i += 1
            continue
        i = max(bounds.next_check(i, np.minimum.reduceat(margin[order], starts)), i + 1)
    out = {}
    for kind in (True, False):
        _, pos, k = best[kind]
        if pos < 0:
            out[kind] = None
            continue
        lo = checked[pos - 1] if pos > 0 else checked[pos]
        hi = checked[pos + 1] if pos + 1 < len(checked) else checked[pos]
        out[kind] = _refine(model, q, lo, hi, checked[pos], k)
    return Sweep(out[False], out[True], violation, len(checked))


def collision_error(model: CollisionModel, result: Sweep, t: np.ndarray, q: np.ndarray, where: Where,
                    what: str, timed: bool = True) -> InfeasibleError:
    """The infeasibility of a motion's first violation: the two bodies, the time (or, `timed` false, how far
    along the motion) and the place."""
    i, k = result.violation
    d = model.distances(q[i])[k]
    point = model.nearest_points(k)[0]
    p = model.pairs[k]
    need = (f"{p.required_m * 1e3:.0f} mm (environment.clearance_m)" if not p.self_pair else "0 mm (itself)")
    gap = f"{d * 1e3:.1f} mm apart" if d > 0.0 else f"overlapping by {-d * 1e3:.1f} mm"
    remedy = ("move the obstacle, or the trocar and the stitches, so the arm can pass" if not p.self_pair
              else "move the trocar or the stitches: the arm folds onto itself here")
    when = f"at t = {t[i]:.3f} s" if timed else f"{(t[i] - t[0]) / max(t[-1] - t[0], 1e-12):.0%} of the way"
    msg = f"{what} {when}: {p.a} and {p.b} {gap} at {np.round(point, 3).tolist()} m (they must keep {need})"
    found = Where(time_s=float(t[i]) if timed else None, point_m=tuple(float(v) for v in point))
    return InfeasibleError(msg, "collision", where.filled(found), remedy, q[i])


def ptp_sweep(model: CollisionModel, path: np.ndarray) -> Sweep:
    """A straight joint-space move's samples (M, 8) checked, with the path parameter s in [0, 1] as time (the
    bound of eq. C2 then holds per unit of s, whatever the move's speed)."""
    s = np.linspace(0.0, 1.0, len(path))
    return sweep(model, s, path, np.tile(path[-1] - path[0], (len(path), 1)))


def clearance_summary(result: Sweep | None, t: np.ndarray) -> dict:
    """summary.json keys of a motion's closest approaches: to the scene (`clearance_min_m`, `clearance_pair`,
    `clearance_time_s`) and of the robot to itself (`self_clearance_min_m`, `self_clearance_pair`)."""
    if result is None:
        return {}
    out: dict = {}
    for prefix, c in (("clearance", result.scene), ("self_clearance", result.self_)):
        out[f"{prefix}_min_m"] = None if c is None else c.distance_m
        out[f"{prefix}_pair"] = None if c is None else list(c.pair)
        if prefix == "clearance":
            out["clearance_time_s"] = None if c is None else float(t[c.index])
            out["clearance_point_m"] = None if c is None else list(c.point_m)
    return out
