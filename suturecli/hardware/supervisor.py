"""The run supervisor: every reason `suture run` stops the robot, checked on each feedback sample."""

from __future__ import annotations

from typing import NamedTuple

from ..spec.task import RunLimits
from .tm_state import TmStatus


class Breach(NamedTuple):
    """Why the run stopped: a short cause key and the one-line detail shown to the user."""

    cause: str  # estop robot_error project_stopped servo_fault feedback_stale rcm tracking tip body stream link
    # approach_timeout interrupted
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


class Supervisor:
    """Checks each sample against the task's `run.limits` and the robot's own flags."""

    def __init__(self, limits: RunLimits) -> None:
        self.limits = limits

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
        if on_path and fb.feedback_age_s > lim.feedback_age_s:
            return Breach(
                "feedback_stale",
                f"arm feedback unchanged for {fb.feedback_age_s * 1e3:.0f} ms > run.limits.feedback_age_s "
                f"{lim.feedback_age_s * 1e3:.0f} ms",
            )
        if not on_path and fb.in_body:
            return Breach("body", "the instrument entered the body while approaching the dock pose")
        if on_path and fb.in_body and fb.rcm_error_m > lim.rcm_error_m:
            return Breach(
                "rcm", f"RCM error {fb.rcm_error_m * 1e3:.3f} mm > run.limits.rcm_error_m {lim.rcm_error_m * 1e3:.3f} mm"
            )
        if on_path and fb.tracking_error_rad > lim.tracking_error_rad:
            return Breach(
                "tracking",
                f"arm {fb.tracking_error_rad * 1e3:.2f} mrad off the planned path > run.limits.tracking_error_rad "
                f"{lim.tracking_error_rad * 1e3:.2f} mrad (a joint not following?)",
            )
        if on_path and fb.tip_error_m > lim.tip_error_m:
            return Breach(
                "tip", f"tip error {fb.tip_error_m * 1e3:.3f} mm > run.limits.tip_error_m {lim.tip_error_m * 1e3:.3f} mm"
            )
        return None
