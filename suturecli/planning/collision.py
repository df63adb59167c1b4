"""Collision checks of whole motions at the control rate, by conservative advancement (model/collision.py).

No pair's distance changes faster than the bound of eq. C1, |d_k'| <= sum_j R_kj |qd_j|. Integrated over the
samples it bounds how much each distance can have shrunk since a checked sample:

    S_ik = sum_j R_kj Q_ij,  Q_ij = sum_{l<i} dt_l max(a_lj, a_(l+1)j),  a_lj = |qd_lj| + |qdd_lj| dt_l / 2  (C2)

A pair at distance d_k (sample i) that must keep c_k is safe at every later sample j while
S_jk - S_ik < d_k - c_k (C3). Each pair keeps its own next check, the first sample where its own margin may
be used up (per-pair adaptive checking on a bound of eq. C1's form: Schwarzer, Saha & Latombe, IEEE T-RO
21(3), 2005): densely near contact, rarely far from it, and no sample's collision missed between a pair's
checks. A pair is also computed at another pair's check once at most BATCH of its interval is left, so that
one placement update serves several pairs. The smallest distance is refined around the closest checked
local minima (coarse passes over the samples between the pair's neighbouring checks, narrowing to every
sample near the best).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import InfeasibleError, Where
from ..model.collision import CollisionModel

REFINE_SAMPLES = 16  # coarse samples per pass of the closest approach's neighbourhood
REFINE_CANDIDATES = 4  # closest checked local minima refined, of the scene pairs and of the self pairs
COARSE = 32  # samples per block of the two-level search for a pair's next check
BATCH = 0.25  # a pair is computed with another's check once at most this share of its interval is left
TRAVEL_CHUNK = 2048  # samples per pass of joint_travel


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
    S = Q R^T (each interval's speed bound taken joint by joint, which only enlarges S). Computed TRAVEL_CHUNK
    samples at a time: the temporaries stay small and warm instead of megabytes of fresh pages each."""
    n, nv = qd.shape
    if n < 2:
        return np.zeros((n, nv))
    dt = np.diff(t)
    half_dt = 0.5 * np.append(dt, dt[-1])
    Q = np.empty((nv, n))  # joint by joint: every pass below runs along one joint's samples
    Q[:, 0] = 0.0
    for s in range(0, n - 1, TRAVEL_CHUNK):
        e = min(s + TRAVEL_CHUNK, n - 1)
        a = np.abs(qd[s:e + 1].T, order="C")
        if qdd is not None:  # a_lj of eq. C2
            acc = np.abs(qdd[s:e + 1].T, order="C")
            acc *= half_dt[s:e + 1]
            a += acc
        step = np.maximum(a[:, :-1], a[:, 1:])
        step *= dt[s:e]
        out = Q[:, s + 1:e + 1]
        np.cumsum(step, axis=1, out=out)
        out += Q[:, s:s + 1]
    return Q.T


class _Advance:
    """The next check of eq. C3 for each pair: the first sample j > i with S_jk >= S_ik + margin_k.

    S_k is nondecreasing (R >= 0, Q cumulative), so the first such sample is found in two levels without S of
    every pair at every sample (pairs x samples, far more than is ever read): the first of every COARSE-th
    sample where S_k reaches the level (one search for all pairs, each pair's row lifted above the one before),
    then the samples of the block before it. Rounding (1e-16 of S, far below coal's tolerance) can only make
    the coarse search stop a block early, and then the block's first sample is checked.
    """

    def __init__(self, Q: np.ndarray, R: np.ndarray) -> None:
        self.Q, self.R, self.n = Q, R, len(Q)
        self.at = np.unique(np.r_[np.arange(0, self.n, COARSE), self.n - 1])  # the coarse samples
        coarse = np.einsum("kj,nj->kn", R, Q[self.at])  # (pairs, coarse samples); no BLAS threads to wait on
        self.lift = np.concatenate([[0.0], np.cumsum(coarse[:, -1] + 1.0)[:-1]])
        self.flat = (coarse + self.lift[:, None]).ravel()  # increasing: each row above the last of the one before
        self.start = np.arange(len(R)) * len(self.at)
        self.block = np.arange(1, COARSE + 1)

    def next_check(self, i: int, pairs: np.ndarray, margin: np.ndarray) -> np.ndarray:
        """Each pair's next sample to check after sample i, where its margin d_k - c_k was found (n: none).
        A margin <= 0 (a violation, checking on) gives i + 1."""
        R = self.R[pairs]
        level = R @ self.Q[i] + margin
        c = np.searchsorted(self.flat, level + self.lift[pairs]) - self.start[pairs]  # len(at): never reached
        lo = self.at[np.minimum(c, len(self.at) - 1) - 1]  # the block (lo, at[c]] where S_k reaches the level
        rows = np.minimum(lo[:, None] + self.block, self.n - 1)
        reached = np.einsum("pbj,pj->pb", self.Q[rows], R) >= level[:, None]
        out = rows[np.arange(len(rows)), np.argmax(reached, axis=1)]  # its first sample there (or the block's)
        out[c >= len(self.at)] = self.n
        out[margin <= 0.0] = i + 1
        return np.maximum(out, i + 1)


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


class _Checks:
    """Each pair's checked samples and distances, in order, for the closest approach."""

    def __init__(self, npairs: int) -> None:
        self.rows: list[list[int]] = [[] for _ in range(npairs)]
        self.d: list[list[float]] = [[] for _ in range(npairs)]

    def add(self, i: int, pairs: list[int], d: list[float]) -> None:
        for k, dk in zip(pairs, d):
            if not self.rows[k] or self.rows[k][-1] != i:
                self.rows[k].append(i)
                self.d[k].append(dk)

    def candidates(self, pairs: np.ndarray, count: int, n: int) -> list[tuple[float, int, int, int, int]]:
        """The `count` smallest local minima of the pairs' checked distances, (d, pair, sample, and its
        neighbouring checks lo, hi; after the last check: the last of the n samples): where a closer approach
        between checks can hide. Pairs in order of their smallest checked distance, until that is above the
        count-th candidate found."""
        found: list[tuple[float, int, int, int, int]] = []
        for k in sorted(pairs.tolist(), key=lambda k: min(self.d[k], default=np.inf)):
            d, rows = self.d[k], self.rows[k]
            if not d or (len(found) >= count and min(d) >= found[count - 1][0]):
                break
            for p, dp in enumerate(d):
                if (p == 0 or dp <= d[p - 1]) and (p + 1 == len(d) or dp <= d[p + 1]):
                    hi = rows[p + 1] if p + 1 < len(d) else n - 1
                    found.append((dp, k, rows[p], rows[max(p - 1, 0)], hi))
            found.sort()
            del found[count:]
        return found


def _closest_approach(model: CollisionModel, q: np.ndarray, checks: _Checks, pairs: np.ndarray) -> Closest | None:
    """The smallest distance of the pairs: each of the REFINE_CANDIDATES closest checked local minima refined
    between its neighbouring checks (_refine), the closest of them."""
    out: Closest | None = None
    for _, k, i, lo, hi in checks.candidates(pairs, REFINE_CANDIDATES, len(q)):
        found = _refine(model, q, lo, hi, i, k)
        out = found if out is None or found.distance_m < out.distance_m else out
    return out


def sweep(model: CollisionModel, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray | None = None,
          stop_at_violation: bool = True) -> Sweep:
    """Check a motion (t (N,), q, qd, qdd (N, 8)) by conservative advancement, pair by pair (eq. C2-C3).

    Guarantee: pair k checked at sample i with margin m = d_k - c_k > 0 is next checked at the first sample j
    with S_jk - S_ik >= m, or earlier; by eq. C1-C2 no sample between i and j is closer than c_k. The first sample
    where any pair is closer than it must be is therefore always checked, and there all pairs are computed, so
    `violation` is the one a check of every pair at every sample finds.
    """
    n, npairs = len(t), len(model.pairs)
    if n == 0 or npairs == 0:
        return Sweep(None, None, None, 0)
    advance = _Advance(joint_travel(t, qd, qdd), model.levers)
    due = np.zeros(npairs, dtype=np.int64)  # each pair's next check
    early = np.zeros(npairs)  # and the sample from which it is computed with another pair's check
    checks = _Checks(npairs)
    violation = None
    checked = 0
    while True:
        i = int(due.min())
        if i >= n:
            break
        pairs = np.flatnonzero(early <= i)  # due now, or nearly: one placement update for all of them
        ks = pairs.tolist()
        d = model.pair_distances(q[i], ks)
        checks.add(i, ks, d)
        checked += 1
        margin = np.subtract(d, model.required[pairs])
        if violation is None and margin.min() <= 0.0:
            full = model.distances(q[i])  # every pair here, for the one closest to its limit
            violation = (i, int(np.argmin(full - model.required)))
            checks.add(i, list(range(npairs)), full.tolist())
            if stop_at_violation:
                break
        due[pairs] = nxt = advance.next_check(i, pairs, margin)
        early[pairs] = np.where(nxt < n, nxt - BATCH * (nxt - i), n)  # a pair clear to the end stays out
    return Sweep(_closest_approach(model, q, checks, np.flatnonzero(~model.is_self)),
                 _closest_approach(model, q, checks, np.flatnonzero(model.is_self)), violation, checked)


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
