"""Backing a stopped run out of the body along the way it came (docs/method.md "7. Execution").

From the measured pose, found on the plan: stopped in a throw, the needle backs out along its own arc to
the throw's first pose and the instrument retracts from there as a plan's retraction does (along the
port's line, wrist closing past the cannula, straight out to the dock pose); stopped in a transfer, the
transfer and the throw before it are retraced first; stopped during the insertion, the insertion is
retraced to the dock pose; stopped during the retraction, the retraction is finished. Every piece starts
and ends at rest (the plan's own geometry, re-timed), so the recovery is smooth from the standing arm.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

from ..model.kinematics import Kinematics, pose_rcm_error
from .docking import retraction
from .planner import Plan, sample_segments
from .segment import RECOVER, JawPath, Segment
from .trajectory import quintic_duration, time_law

MATCH_M = 1e-3  # the measured tip and shaft must be this close to the plan to retrace it
LEAD_IN_SPEED_FRACTION = 0.1
LEAD_IN_MIN_S = 0.5


class Located(NamedTuple):
    """Where on the plan the measured pose is."""

    index: int  # plan sample
    tip_error_m: float  # measured needle tip to the plan's at that sample
    rcm_error_m: float  # measured instrument centre line to the trocar


def locate(plan: Plan, kin: Kinematics, q_meas: np.ndarray) -> Located:
    """The plan sample nearest the measured joints, with the tip and RCM mismatch there."""
    k = int(np.argmin(np.linalg.norm(plan.q - q_meas, axis=1)))
    pose = kin.pose(q_meas)
    tip = pose.p_base_jaw + pose.R_base_jaw @ plan.tip_in_jaw
    return Located(k, float(np.linalg.norm(tip - plan.tip_d[k])), pose_rcm_error(pose, plan.trocar))


def _u_at(plan: Plan, seg_index: int, k: int) -> float:
    """Path parameter of segment seg_index at plan sample k."""
    seg = plan.segments[seg_index]
    t0 = float(plan.t[np.flatnonzero(plan.segment_of == seg_index)[0]])
    return float(seg.law(np.array([(plan.t[k] - t0) / seg.duration_s]))[0][0])


def _back(seg: Segment, u_from: float, label: str) -> Segment:
    """Segment `seg` retraced from path parameter u_from back to 0, rest to rest."""
    n = max(10, math.ceil(len(seg.u) * u_from))
    s = np.linspace(0.0, 1.0, n + 1)
    q = CubicSpline(seg.u, seg.q, axis=0, bc_type="not-a-knot")(u_from * (1.0 - s))
    path: JawPath | None = None
    if seg.jaw_path is not None:
        orig = seg.jaw_path

        def path(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return orig(u_from * (1.0 - np.asarray(v, dtype=float)))

    law = seg.law if u_from >= 1.0 else time_law  # a whole segment keeps its (symmetric) time law
    return Segment("retract", label, seg.stitch, max(LEAD_IN_MIN_S, seg.duration_s * u_from), s, path, q, [], law,
                   seg.line)


def _lead_in(kin: Kinematics, q_from: np.ndarray, q_to: np.ndarray) -> Segment:
    """A slow joint move from the measured pose onto the plan (under 1 mm at the tip by construction)."""
    vmax = kin.robot.limits.velocity
    T = max(LEAD_IN_MIN_S, float(np.max(quintic_duration(np.abs(q_to - q_from), LEAD_IN_SPEED_FRACTION * vmax))))
    s = np.linspace(0.0, 1.0, 11)
    return Segment("retract", "recover (onto the plan)", 0, T, s, None, q_from + s[:, None] * (q_to - q_from), [])


def recovery_plan(plan: Plan, kin: Kinematics, q_meas: np.ndarray, k: int) -> Plan:
    """A plan (phase `recover`) from the measured pose q_meas, found at plan sample k, out to a dock pose."""
    j = int(plan.segment_of[k])
    seg = plan.segments[j]
    u = _u_at(plan, j, k)
    pieces: list[Segment] = [_lead_in(kin, np.asarray(q_meas, dtype=float), plan.q[k])]
    if seg.kind == "retract":  # finish the plan's own retraction
        rest = dataclasses.replace(seg, u=np.linspace(0.0, 1.0, 21), q=_forward(seg, u), law=time_law,
                                   jaw_path=None, duration_s=max(LEAD_IN_MIN_S, seg.duration_s * (1.0 - u)))
        pieces += [rest, *plan.segments[j + 1:]]
    elif seg.kind == "insert":  # retrace the insertion to its dock pose
        pieces.append(_back(seg, u, f"back out ({seg.label})"))
        pieces += [_back(s, 1.0, f"back out ({s.label})") for s in reversed(plan.segments[:j])]
    else:  # a throw, or a transfer: retrace to the throw's first pose, then retract from there
        pieces.append(_back(seg, u, f"back out ({seg.label})"))
        if seg.kind == "transfer":
            pieces.append(_back(plan.segments[j - 1], 1.0, f"back out ({plan.segments[j - 1].label})"))
        start = pieces[-1].q[-1]
        pieces += retraction(kin, plan.loaded, start, seg.stitch if seg.kind == "stitch" else seg.stitch - 1)
    t, q, qd, qdd, tip_d, seg_of, _ = sample_segments(kin, pieces, 1.0 / float(plan.t[1] - plan.t[0]),
                                                      plan.tip_in_jaw)
    phase = np.full(len(t), RECOVER)
    return dataclasses.replace(plan, segments=pieces, t=t, q=q, qd=qd, qdd=qdd, tip_d=tip_d, segment_of=seg_of,
                               phase=phase, waypoint_count=sum(len(s.u) for s in pieces))


def _forward(seg: Segment, u_from: float) -> np.ndarray:
    """Joints of `seg` from path parameter u_from to its end, at 21 waypoints."""
    return CubicSpline(seg.u, seg.q, axis=0, bc_type="not-a-knot")(u_from + np.linspace(0.0, 1.0, 21) * (1.0 - u_from))
