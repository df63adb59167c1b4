"""Evaluate a joint motion (planned, simulated or measured) against its plan: one summary format."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..model.kinematics import Kinematics, needle_points
from ..model.robot import JOINT_NAMES
from ..planning.body import NEEDLE_SAMPLES, body_of, insertion_depth, instrument_in_body
from ..planning.planner import Plan, surface_height
from ..planning.segment import PHASES
from .metrics import ThrowMetrics, ToolTrace, error_stats, joint_limit_margin, throw_metrics, trace_tool, worst_throw

WRIST_STRAIGHT_RAD = 0.01  # |q7|, |q8| at most this while the wrist is inside the cannula


def segment_starts(plan: Plan) -> np.ndarray:
    """Start time of every segment [s]."""
    return np.concatenate([[0.0], np.cumsum([s.duration_s for s in plan.segments])[:-1]])


def planned_tip_at(plan: Plan, t: np.ndarray) -> np.ndarray:
    """Planned needle tip at times t (clamped to the plan's span), linear between plan samples."""
    tc = np.clip(t, plan.t[0], plan.t[-1])
    return np.stack([np.interp(tc, plan.t, plan.tip_d[:, k]) for k in range(3)], axis=1)


def segment_at(plan: Plan, t: np.ndarray) -> np.ndarray:
    """Index of the segment each time belongs to (the last one past the end)."""
    return np.clip(np.searchsorted(segment_starts(plan), t, side="right") - 1, 0, len(plan.segments) - 1)


class Evaluation(NamedTuple):
    """A motion's summary metrics and its per-sample traces."""

    summary: dict[str, Any]
    trace: ToolTrace
    tip_error: np.ndarray  # (N,) [m]
    in_body: np.ndarray  # (N,) bool: some point of the instrument inside the body


def evaluate_motion(
    plan: Plan, kin: Kinematics, t: np.ndarray, q: np.ndarray, tip_d: np.ndarray | None = None,
    trace: ToolTrace | None = None, tip_error: np.ndarray | None = None,
) -> Evaluation:
    """Summary metrics, the tool trace, the tip error and the in-body flag of joints q (N, 8) sampled at t.

    The RCM metrics (and `body_wall_error_max_m`) cover the samples with the instrument in the body. trace
    and tip_error: those of q when the caller has them already (computed here otherwise; tip_d, the planned
    tip at t, defaults to the plan's).
    """
    if trace is None:
        trace = trace_tool(kin, q, plan.tip_in_jaw, plan.trocar)
    if tip_error is None:
        tip_d = planned_tip_at(plan, t) if tip_d is None else tip_d
        tip_error = np.linalg.norm(trace.tip - tip_d, axis=1)
    seg = segment_at(plan, t)
    throws: list[ThrowMetrics] = []
    for si, s in enumerate(plan.segments):
        if s.kind != "stitch":
            continue
        mask = seg == si
        if not mask.any():
            continue
        st = plan.loaded.task.stitches[s.stitch]
        tip = trace.tip[mask]
        throws.append(
            throw_metrics(tip, surface_height(plan.loaded, tip), plan.arcs[s.stitch], np.asarray(st.entry),
                          np.asarray(st.exit))
        )
    lim = plan.robot.limits
    margin, jm = joint_limit_margin(q, lim.lower, lim.upper)
    tip_max, tip_rms = error_stats(tip_error)
    body = body_wall(plan, trace, q)
    rcm_max, rcm_rms = error_stats(trace.rcm_error[body.in_body]) if body.in_body.any() else (0.0, 0.0)
    comp = [len(e) for s in plan.segments for e in s.comp_errors]
    summary: dict[str, Any] = {
        "tip_error_max_m": tip_max,
        "tip_error_rms_m": tip_rms,
        "rcm_error_max_m": rcm_max,
        "rcm_error_rms_m": rcm_rms,
        "body_wall_error_max_m": rcm_max,
        "insertion_depth_max_m": float(body.depth.max()),
        "wrist_in_cannula_max_rad": body.wrist_in_cannula,
        "starts_outside_body": not bool(body.in_body[0]),
        "ends_outside_body": not bool(body.in_body[-1]),
        **(worst_throw(throws) if throws else {}),
        "compensation_iterations_max": max(comp) if comp else 0,
        "joint_limit_margin_min_rad": margin,
        "joint_limit_margin_joint": JOINT_NAMES[jm],
        "stitches": len(plan.loaded.task.stitches),
        "duration_s": float(t[-1] - t[0]),
        "samples": len(t),
        "phase_durations_s": phase_durations(plan),
        "throws": [m._asdict() for m in throws],
    }
    return Evaluation(summary, trace, tip_error, body.in_body)


class BodyWall(NamedTuple):
    """Where a motion is relative to the body wall, per sample."""

    in_body: np.ndarray  # (N,) any point of the instrument inside the body
    depth: np.ndarray  # (N,) wrist-pitch axis past the trocar along the shaft [m]
    wrist_in_cannula: float  # largest |q7|, |q8| while the wrist is less than docking.cannula_m past the trocar [rad]


def body_wall(plan: Plan, trace: ToolTrace, q: np.ndarray) -> BodyWall:
    """The body-wall checks of docs/method.md "3. The surgical sequence" on a traced motion."""
    task = plan.loaded.task
    needle = needle_points(task.needle, NEEDLE_SAMPLES)
    in_body = instrument_in_body(body_of(task), trace.p_P, trace.p_tool, trace.p_yaw, trace.p_jaw, trace.R_jaw,
                                 needle)
    depth = insertion_depth(plan.trocar, trace.p_P, trace.p_tool)
    shallow = depth < task.docking.cannula_m
    bend = float(np.abs(q[shallow, 6:8]).max()) if shallow.any() else 0.0
    return BodyWall(in_body, depth, bend)


def phase_durations(plan: Plan) -> dict[str, float]:
    """Planned time in each phase of the sequence [s]."""
    out = {name: 0.0 for name in PHASES[1:5]}
    for s in plan.segments:
        out[PHASES[s.phase]] += s.duration_s
    return out


def check_acceptance(summary: dict[str, Any], limits: dict[str, float]) -> list[str]:
    """Names and values of every summary figure outside its limit (empty: ok).

    limits keys: tip_error_m, rcm_error_m and optionally entry_exit_error_m, bite_depth_error_m, and
    starts_outside_body / ends_outside_body (true: the motion must start / end with the whole instrument
    outside the body, as every plan, simulation and completed run does).
    """
    bad = []
    if limits.get("starts_outside_body") and not summary.get("starts_outside_body", True):
        bad.append("the motion starts with the instrument inside the body")
    if limits.get("ends_outside_body") and not summary.get("ends_outside_body", True):
        bad.append("the motion ends with the instrument inside the body")
    if summary.get("wrist_in_cannula_max_rad", 0.0) > WRIST_STRAIGHT_RAD:
        bad.append(f"wrist bent {summary['wrist_in_cannula_max_rad']:.3g} rad inside the cannula > {WRIST_STRAIGHT_RAD:g} rad")
    if summary["tip_error_max_m"] > limits["tip_error_m"]:
        bad.append(f"tip error {summary['tip_error_max_m']:.3g} m > {limits['tip_error_m']:.3g} m")
    if summary["rcm_error_max_m"] > limits["rcm_error_m"]:
        bad.append(f"RCM error {summary['rcm_error_max_m']:.3g} m > {limits['rcm_error_m']:.3g} m")
    ee = limits.get("entry_exit_error_m")
    if ee is not None and "entry_error_m" in summary:
        worst = max(summary["entry_error_m"], summary["exit_error_m"])
        if worst > ee:
            bad.append(f"entry/exit error {worst:.3g} m > {ee:.3g} m")
    bd = limits.get("bite_depth_error_m")
    if bd is not None and "bite_depth_m" in summary:
        err = abs(summary["bite_depth_m"] - summary["bite_depth_planned_m"])
        if err > bd:
            bad.append(f"bite depth off by {err:.3g} m > {bd:.3g} m")
    return bad
