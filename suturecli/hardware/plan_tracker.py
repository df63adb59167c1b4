"""Where along the plan the robot is, from its measured arm joints (to keep the servos and the stream in step)."""

from __future__ import annotations

import numpy as np

OBSERVABLE_RAD_S = 2e-3  # below this planned arm speed, 10 ms of motion is lost in the feedback's resolution
BEHIND_S, AHEAD_S = 0.05, 0.10  # search window around the predicted plan time [s]
REACH_S = 1.0  # the farthest the window grows ahead of the prediction, before the pace is fitted [s]
RATE_WINDOW_S = 1.0  # the progress rate is fitted over this much of the joint-based estimates [s]
TIE_RAD = 1e-5  # plan samples within this of the nearest one are indistinguishable from it


class ProgressTracker:
    """Plan time of the measured arm joints q1..q6: predicted from the last estimate at the controller's pace,
    then corrected by the plan sample nearest the measured joints within a short window around the prediction.

    The controller runs its trajectory at a steady pace (plan seconds per wall second: 1 on the robot, the
    speed factor on an emulator), fitted from the joint-based estimates. Where the planned arm moves too
    slowly for its joints to tell progress (near the rest points between segments, or the arm holding on
    the port's line while the wrist opens), the estimate follows that pace alone: the nearest sample there
    can lie well ahead of the arm, which would let the stream and the wrist run ahead of it.
    """

    def __init__(self, t: np.ndarray, q_arm: np.ndarray) -> None:
        self.t = np.asarray(t, dtype=float)
        self.q = np.asarray(q_arm, dtype=float)
        dt = np.diff(self.t)
        speed = np.abs(np.diff(self.q, axis=0)).max(axis=1) / np.where(dt > 0, dt, 1.0)
        self.speed = np.concatenate([speed, speed[-1:]]) if len(speed) else np.zeros(1)
        self.dt = float(np.median(dt)) if len(dt) else 1.0
        self.residual = 0.0  # off-path joint error of the last update [rad]
        self.pace = 1.0  # plan seconds per wall second
        self.fitted = False  # whether pace has been fitted from the joints yet
        self.left_start = False  # whether the arm has been found where the plan moves observably
        self._last: tuple[float, float] | None = None  # (wall, s)
        self._fits: list[tuple[float, float]] = []  # joint-based (wall, s) of the last RATE_WINDOW_S

    def _index(self, s: float) -> int:
        return int(np.clip(round((s - self.t[0]) / self.dt), 0, len(self.t) - 1))

    def update(self, q_meas: np.ndarray, wall_s: float) -> float:
        """Plan time [s] of the measured arm joints q_meas (6,) read at wall time wall_s.

        The path leaves its first pose from rest, so its first 0.1 s lie within 25 µrad of it,
        closer than an arm that an approach left settling beside it: until the arm is found where the plan moves
        observably, its nearest sample is no measure of progress (70 ms into the plan was seen, and the stream's
        look-ahead and the wrist went that far ahead of the arm), and the estimate follows the pace from the start.
        """
        if self._last is None:
            pred = float(self.t[0])
        else:
            w0, s0 = self._last
            pred = min(s0 + self.pace * (wall_s - w0), float(self.t[-1]))
        k, ties = self._nearest(q_meas, pred)
        if self.speed[k] < OBSERVABLE_RAD_S:
            s = pred if len(ties) > 1 or not self.left_start else self._refine(k, q_meas)
        else:
            self.left_start = True
            s = self._refine(k, q_meas)
            if len(ties) == 1:
                self._fit(wall_s, s)
        self.residual = self._off_path(s, q_meas)
        self._last = (wall_s, s)
        return s

    def _nearest(self, q_meas: np.ndarray, pred: float) -> tuple[int, np.ndarray]:
        """The plan sample nearest q_meas in the window around the prediction, and the samples tied with it.

        Samples the joints cannot tell apart (the arm at rest, or barely moving) are ties: the one nearest the
        prediction wins, so a resting arm's estimate moves at the controller's pace. Until the pace is fitted
        (it is taken as 1 until then), the window grows ahead while its last sample is the nearest or tied with
        it, up to REACH_S past the prediction: on a controller faster than 1x (an emulator) a late sample puts the
        arm beyond it, and it is found where it is, not called off the path at the window's edge (where the plan
        barely moves, as it leaves its first pose, the window's last samples are all tied with the nearest). Once
        the pace is fitted the prediction holds and the window stays as it is, and it never grows behind: an arm
        that fell behind is what the tracking and follow checks are for.
        """
        k_pred, last = self._index(pred), len(self.t) - 1
        lo, hi, hi_max = self._index(pred - BEHIND_S), self._index(pred + AHEAD_S), self._index(pred + REACH_S)
        while True:
            d = np.linalg.norm(self.q[lo : hi + 1] - q_meas, axis=1)
            ties = np.flatnonzero(d <= d.min() + TIE_RAD)
            k = lo + int(ties[np.argmin(np.abs(lo + ties - k_pred))])
            if self.fitted or lo + int(ties[-1]) < hi or hi >= min(hi_max, last):
                return k, ties
            lo, hi = hi - 1, self._index(self.t[hi] + AHEAD_S)

    def _fit(self, wall_s: float, s: float) -> None:
        self._fits = [(w, v) for w, v in self._fits if wall_s - w < RATE_WINDOW_S] + [(wall_s, s)]
        (w0, s0), (w1, s1) = self._fits[0], self._fits[-1]
        if w1 - w0 > 0.1:
            self.pace, self.fitted = max((s1 - s0) / (w1 - w0), 0.0), True

    def _off_path(self, s: float, q_meas: np.ndarray) -> float:
        """Largest joint difference [rad] between the measured joints and the plan at s (0 on the plan)."""
        j = int(np.clip(np.searchsorted(self.t, s), 1, len(self.t) - 1))
        w = (s - self.t[j - 1]) / max(self.t[j] - self.t[j - 1], 1e-12)
        return float(np.abs(q_meas - (self.q[j - 1] + w * (self.q[j] - self.q[j - 1]))).max())

    def _refine(self, k: int, q_meas: np.ndarray) -> float:
        # Project onto the two plan segments around sample k, keep the nearer foot point.
        best_s, best_d = float(self.t[k]), np.inf
        for a in (k - 1, k):
            if a < 0 or a + 1 >= len(self.t):
                continue
            seg = self.q[a + 1] - self.q[a]
            L2 = float(seg @ seg)
            u = 0.0 if L2 == 0.0 else float(np.clip((q_meas - self.q[a]) @ seg / L2, 0.0, 1.0))
            dist = float(np.linalg.norm(self.q[a] + u * seg - q_meas))
            if dist < best_d:
                best_d, best_s = dist, float(self.t[a] + u * (self.t[a + 1] - self.t[a]))
        return best_s

    def rate(self) -> float:
        """Plan seconds per wall second (the controller's pace, 1.0 until fitted)."""
        return self.pace


class DiscLag:
    """How late the disc drives follow their targets [s], estimated from commanded and measured discs.

    Each sample, while the discs move, the lag L in [0, MAX_LAG_S] that best explains the measured angles as
    the targets commanded L earlier is found on a 1 ms grid and averaged (exponentially, over ~0.5 s).
    Commanding the discs that much ahead keeps the wrist in step with the arm whatever the drives' tuning.
    """

    MAX_LAG_S = 0.04
    MOVING_RAD = 1e-3  # the targets must have moved this much over the window for the lag to be observable

    def __init__(self) -> None:
        self.lag_s = 0.0
        self._t: list[float] = []
        self._c: list[np.ndarray] = []

    def commanded(self, t: float, discs: np.ndarray) -> None:
        """Record the targets sent at time t [s]."""
        self._t.append(t)
        self._c.append(np.asarray(discs, dtype=float))
        while self._t and t - self._t[0] > 2 * self.MAX_LAG_S:
            self._t.pop(0)
            self._c.pop(0)

    def measured(self, t: float, discs: np.ndarray) -> float:
        """Update with the discs measured at time t; returns the current lag estimate [s]."""
        if len(self._t) < 4 or t - self._t[0] < self.MAX_LAG_S:
            return self.lag_s
        T, C = np.array(self._t), np.array(self._c)
        if float(np.abs(C[-1] - C[0]).max()) < self.MOVING_RAD:
            return self.lag_s
        lags = np.arange(0.0, self.MAX_LAG_S + 1e-9, 0.001)
        past = np.stack([np.interp(t - lags, T, C[:, k]) for k in range(C.shape[1])], axis=1)
        best = float(lags[int(np.argmin(np.abs(past - discs).max(axis=1)))])
        self.lag_s += 0.05 * (best - self.lag_s)
        return self.lag_s
