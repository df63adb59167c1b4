"""The run supervisor: every reason `suture run` stops the robot, checked on each feedback sample."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..spec.task import RunLimits
from .tm_state import TmStatus

# A joint "stops following" when, over at least FOLLOW_WINDOW_S of the path, the plan moved it by more than
# FOLLOW_MIN_RAD (well above the feedback's resolution) and it moved by less than FOLLOW_RATIO of that, while
# another joint the plan moved that much did follow (at least FOLLOW_OK of its command). The plan time comes
# from all the measured joints (ProgressTracker), so the others carry it while one sticks: the stuck joint is
# named before the RCM or tip error it causes reaches its limit. A whole arm that lags (the start of the
# motion, a controller slower than the assumed pace) is no stuck joint: every joint lags alike.
FOLLOW_WINDOW_S = 0.1
FOLLOW_OK = 0.5
# 50 um at the 0.5 m lever of joints 2 and 3: a joint planned to move less over the window is not judged. The
# arm sets off from rest along a quintic, so in its first tenth of a second a slow joint is planned to move a few
# tens of urad, which its servo lag swallows (a run was once stopped at plan t = 0.15 s on joint_1 "commanded
# 0.03 deg/s, measured 0.00"); a joint stuck that slowly moves the shaft by far less than the RCM limit before
# the window sees more. Only the arm joints q1..q6: their command is the trajectory the controller executes; the
# wrist's is what this PC sends in step with the measured arm, so a wrist behind its plan can be a late PC, not
# a stuck joint (a stuck wrist joint stops the run on the tip limit).
FOLLOW_MIN_RAD = 1e-4
FOLLOW_JOINTS = 6
FOLLOW_RATIO = 0.2
RECOVERY_MARGIN_M = 2e-4  # a recovery's errors may grow this far past the smallest seen so far (README)


class Breach(NamedTuple):
    """Why the run stopped: a short cause key and the one-line detail shown to the user."""

    cause: str  # estop robot_error project_stopped servo_fault feedback_stale joint_stuck rcm tracking tip body
    # stream link approach_timeout interrupted
    detail: str


class Feedback(NamedTuple):
    """One supervised sample: measured errors and state flags."""

    tip_error_m: float
    rcm_error_m: float
    feedback_age_s: float  # wall time since the arm feedback last changed [s]
    status: TmStatus
    servo_faults: tuple[bool, bool, bool, bool]
    in_body: bool = True  # some point of the instrument is inside the body (the RCM limit applies)
    tracking_error_rad: float = 0.0  # largest arm joint off the planned path (ProgressTracker.residual)
    t_s: float | None = None  # time of the read [s] (None: no per-joint check)
    plan_s: float | None = None  # plan time of the measured joints [s]
    q: tuple[float, ...] | None = None  # measured joints q1..q8 [rad]
    servo_held: tuple[bool, bool, bool, bool] = (False, False, False, False)  # a drive's command watchdog ran out


class JointFollow:
    """Commanded against measured motion of each joint over a short window of the path (first-cause check)."""

    def __init__(self, plan_t: np.ndarray, plan_q: np.ndarray) -> None:
        self.t = np.asarray(plan_t, dtype=float) - float(plan_t[0])
        self.q = np.asarray(plan_q, dtype=float)
        self._hist: list[tuple[float, float, np.ndarray]] = []  # (t_s, plan_s, q)

    def _planned(self, s: float) -> np.ndarray:
        """Planned joints at plan time s (linear between samples; one bisection, every loop cycle)."""
        j = int(np.clip(np.searchsorted(self.t, s), 1, len(self.t) - 1))
        w = min(max((s - self.t[j - 1]) / max(self.t[j] - self.t[j - 1], 1e-12), 0.0), 1.0)
        return self.q[j - 1] + w * (self.q[j] - self.q[j - 1])

    def check(self, t_s: float, plan_s: float, q: np.ndarray) -> Breach | None:
        """The first joint that stopped following over the window ending now, or None."""
        q = np.asarray(q, dtype=float)
        self._hist.append((t_s, plan_s, q))
        while len(self._hist) > 2 and t_s - self._hist[1][0] >= FOLLOW_WINDOW_S:
            self._hist.pop(0)
        t0, s0, q0 = self._hist[0]
        if t_s - t0 < FOLLOW_WINDOW_S:
            return None
        cmd = (self._planned(plan_s) - self._planned(s0))[:FOLLOW_JOINTS]
        meas = (q - q0)[:FOLLOW_JOINTS]
        moved = np.abs(cmd) > FOLLOW_MIN_RAD
        followed = meas * np.sign(cmd) / np.where(moved, np.abs(cmd), 1.0)  # fraction of its command (moved ones)
        # Stuck: barely moved. A joint thrown far the other way was pushed (a collision, a bump), which the RCM
        # and tip limits judge; naming it stuck would send the operator to the wrong joint's drive.
        stuck = moved & (np.abs(followed) < FOLLOW_RATIO)
        if not stuck.any() or not (moved & (followed >= FOLLOW_OK)).any():
            return None
        j = int(np.argmax(np.where(stuck, np.abs(cmd), 0.0)))
        dt = t_s - t0
        return Breach("joint_stuck", f"joint_{j + 1} stopped following its command: commanded "
                                     f"{np.degrees(cmd[j]) / dt:.2f} deg/s, measured {np.degrees(meas[j]) / dt:.2f} "
                                     f"for {dt:.2f} s")


class Supervisor:
    """Checks each sample against the task's `run.limits` and the robot's own flags."""

    def __init__(self, limits: RunLimits, follow: JointFollow | None = None) -> None:
        self.limits = limits
        self.follow = follow  # the per-joint check on the path (None: not checked)
        self.rcm_limit_m, self.tip_limit_m = limits.rcm_error_m, limits.tip_error_m
        self.rcm_name, self.tip_name = "run.limits.rcm_error_m", "run.limits.tip_error_m"

    def _joint_breach(self, fb: Feedback) -> Breach | None:
        if self.follow is None or fb.t_s is None or fb.plan_s is None or fb.q is None:
            return None
        return self.follow.check(fb.t_s, fb.plan_s, np.asarray(fb.q))

    def _tighten(self, fb: Feedback) -> None:
        """A normal run's limits are fixed (RecoverySupervisor tightens them)."""

    @staticmethod
    def watchdog_breach(fb: Feedback) -> Breach | None:
        """A drive whose command watchdog ran out holds its disc: the wrist no longer follows, so stop now
        rather than when the tip error it causes reaches its limit."""
        held = [i for i, h in enumerate(fb.servo_held) if h]
        if not held:
            return None
        from .servo import DISC_NAMES

        return Breach("servo_fault", "servo watchdog holds " + ", ".join(DISC_NAMES[i] for i in held) + ": this PC "
                                     "sent it no target within its watchdog time (the control PC stalled)")

    @staticmethod
    def status_breach(st: TmStatus) -> Breach | None:
        """What the robot's own status reports, in order of precedence: E-stop, an error, the project stopped."""
        if st.estop:
            return Breach("estop", "robot reports E-stop (Modbus 7208)")
        if st.error:
            return Breach("robot_error", f"robot reports an error, code 0x{st.last_error_code:X} (Modbus 7201/7320)")
        if not st.project_running:
            return Breach("project_stopped", "robot project stopped (Modbus 7202)")
        return None

    def check(self, fb: Feedback, on_path: bool) -> Breach | None:
        """The first breach in this sample, or None.

        The tip limit applies on the planned path; the RCM limit wherever the instrument is in the body on
        the path. Off the path (the approach to the dock pose) the instrument must not be in the body at all.
        """
        lim = self.limits
        breach = self.status_breach(fb.status)
        if breach is not None:
            return breach
        bad = [i for i, f in enumerate(fb.servo_faults) if f]
        if bad:
            from .servo import DISC_NAMES

            return Breach("servo_fault", "servo fault on " + ", ".join(DISC_NAMES[i] for i in bad))
        held = self.watchdog_breach(fb)  # the wrist stopped: its tip error is the consequence, named after this
        if held is not None:
            return held
        if on_path and fb.feedback_age_s > lim.feedback_age_s:
            return Breach(
                "feedback_stale",
                f"arm feedback unchanged for {fb.feedback_age_s * 1e3:.0f} ms > run.limits.feedback_age_s "
                f"{lim.feedback_age_s * 1e3:.0f} ms",
            )
        if not on_path and fb.in_body:
            return Breach("body", "the instrument entered the body while approaching the dock pose")
        stuck = self._joint_breach(fb) if on_path else None
        if stuck is not None:  # the first cause, before the RCM or tip error it makes
            return stuck
        if on_path:
            self._tighten(fb)
        if on_path and fb.in_body and fb.rcm_error_m > self.rcm_limit_m:
            return Breach("rcm", f"RCM error {fb.rcm_error_m * 1e3:.3f} mm > {self.rcm_name} "
                                 f"{self.rcm_limit_m * 1e3:.3f} mm")
        if on_path and fb.tracking_error_rad > lim.tracking_error_rad:
            return Breach(
                "tracking",
                f"arm {fb.tracking_error_rad * 1e3:.2f} mrad off the planned path > run.limits.tracking_error_rad "
                f"{lim.tracking_error_rad * 1e3:.2f} mrad (a joint not following?)",
            )
        if on_path and fb.tip_error_m > self.tip_limit_m:
            return Breach("tip", f"tip error {fb.tip_error_m * 1e3:.3f} mm > {self.tip_name} "
                                 f"{self.tip_limit_m * 1e3:.3f} mm")
        return None


class RecoverySupervisor(Supervisor):
    """A recovery's supervisor: it starts from the errors measured where the run stopped (which may be past
    the run's limits) and allows them to grow at most RECOVERY_MARGIN_M past the smallest seen so far, so
    the limits tighten as the instrument comes back onto the plan, down to the run's own."""

    def __init__(self, limits: RunLimits, start_rcm_m: float, start_tip_m: float,
                 follow: JointFollow | None = None, margin_m: float = RECOVERY_MARGIN_M) -> None:
        super().__init__(limits, follow)
        self.margin_m = margin_m
        self._best_rcm, self._best_tip = start_rcm_m, start_tip_m
        self._tighten_to(start_rcm_m, start_tip_m)

    def _tighten_to(self, rcm: float, tip: float) -> None:
        self._best_rcm, self._best_tip = min(self._best_rcm, rcm), min(self._best_tip, tip)
        self.rcm_limit_m = max(self.limits.rcm_error_m, self._best_rcm + self.margin_m)
        self.tip_limit_m = max(self.limits.tip_error_m, self._best_tip + self.margin_m)
        extra = f"the recovery's limit (smallest so far + {self.margin_m * 1e3:g} mm)"
        self.rcm_name = "run.limits.rcm_error_m" if self.rcm_limit_m == self.limits.rcm_error_m else extra
        self.tip_name = "run.limits.tip_error_m" if self.tip_limit_m == self.limits.tip_error_m else extra

    def _tighten(self, fb: Feedback) -> None:
        self._tighten_to(fb.rcm_error_m if fb.in_body else self._best_rcm, fb.tip_error_m)
