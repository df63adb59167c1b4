"""A simulated run as the standard summary (evaluate.evaluate_motion), plus its CSV columns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..analysis.evaluation import body_wall, check_acceptance, evaluate_motion, planned_tip_at
from ..analysis.metrics import ToolTrace, trace_tool
from ..model.kinematics import Kinematics, needle_tip_offset
from ..model.robot import JOINT_NAMES
from ..planning.planner import Plan, surface_height
from ..planning.segment import SUTURE, phase_names
from .computed_torque import torque_demand
from .runner import SimLog, SimResult, SimSettings

NEEDLE_COLUMNS = ("needle_fx_N", "needle_fy_N", "needle_fz_N", "needle_force_N", "needle_torque_Nm")


def sim_csv_header() -> list[str]:
    """Columns of sim.csv: joint columns named like plan.csv and run.csv (q1..q8 [rad], qd [rad/s], the
    reference q_d, qd_d, motor torque tau [N m]), the others with units in their names (the tissue's force on
    the needle in the base frame and its magnitude, the magnitude of its torque about the jaw tip), then
    in_body and phase."""
    j = range(1, 9)
    return ["t_s", *(f"q{i}" for i in j), *(f"qd{i}" for i in j), *(f"q_d{i}" for i in j),
            *(f"qd_d{i}" for i in j), *(f"tau{i}" for i in j), "tip_x_m", "tip_y_m", "tip_z_m",
            "tip_error_m", "rcm_error_m", *NEEDLE_COLUMNS, "in_body", "phase"]


@dataclass
class Evaluated:
    summary: dict[str, Any]
    trace: ToolTrace  # every row of the run
    tip_error: np.ndarray  # every row [m]
    in_body: np.ndarray  # every row: some point of the instrument inside the body
    phase: np.ndarray  # every row: phase code of the plan sample it tracks
    entries_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the real needle tip into the tissue [s]
    exits_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # and out of it, during the throws [s]


def evaluate_sim(plan: Plan, settings: SimSettings, result: SimResult, limits: dict[str, float]) -> Evaluated:
    """Summary with the plan's keys (over t >= 0: motion and settle) plus the simulation's own figures."""
    kin = Kinematics(plan.robot)
    log = result.log
    # One trace of every row (the lead-in, then the motion: the rows from m on); the motion's metrics are
    # taken on views of it, not on copies of its rows and a second trace joined to the first.
    trace = trace_tool(kin, log.q, plan.tip_in_jaw, plan.trocar)
    tip_err = np.linalg.norm(trace.tip - planned_tip_at(plan, log.t), axis=1)
    m = int(np.searchsorted(log.t, plan.t[0]))
    moving = slice(m, None)
    if len(log.t) - m >= 2:
        summary = evaluate_motion(plan, kin, log.t[moving], log.q[moving], trace=_rows(trace, moving),
                                  tip_error=tip_err[moving]).summary
    else:  # diverged before the motion began
        summary = {}
    trace_l, tip_err_l = _rows(trace, slice(0, m)), tip_err[:m]
    in_body = body_wall(plan, trace, log.q).in_body
    failures = check_acceptance(summary, limits) if summary else ["the run stopped before the motion began"]
    if result.diverged:
        failures.insert(0, result.diverged)
    failures += [f"collision: {c['link']} touched {c['body']} at t = {c['first_time_s']:.3f} s "
                 f"({c['depth_m'] * 1e3:.1f} mm deep)" for c in result.collisions]
    sim_time = len(log.t) / settings.rate_hz
    sat = log.saturated
    track = np.abs(log.q_d[moving] - log.q[moving]).max(axis=0) if len(log.t) > m else np.full(8, np.nan)
    demand = torque_demand(plan.robot.model, plan.q, plan.qd, plan.qdd, plan.robot.limits.effort,
                           settings.plant.mass_scale, np.asarray(settings.plant.joint_damping))
    j_demand = int(np.argmax(demand))
    out: dict[str, Any] = {
        "task": plan.loaded.name,
        "command": "sim",
        **summary,
        "ok": not failures,
        "failures": failures,
        "pipeline_time_s": plan.pipeline_time_s,
        "waypoints": plan.waypoint_count,
        "control": settings.control,
        "rate_hz": settings.rate_hz,
        "realtime_factor": sim_time / result.wall_time_s if result.wall_time_s > 0 else 0.0,
        "sim_time_s": sim_time,
        "wall_time_s": result.wall_time_s,
        "torque_saturation_fraction": float(sat.any(axis=1).mean()) if len(sat) else 0.0,
        "torque_saturation_joints": [JOINT_NAMES[j] for j in range(8) if len(sat) and sat[:, j].any()],
        **_worst_saturation(sat),
        "tracking_error_max_rad": track.tolist(),
        "plan_torque_demand_ratio": float(demand[j_demand]),  # plant torque the plan needs / effort limit
        "plan_torque_demand_joint": JOINT_NAMES[j_demand],
        "lead_in_s": settings.lead_in_s,
        "lead_in_tip_error_max_m": float(tip_err_l.max()) if len(tip_err_l) else 0.0,
        "lead_in_rcm_error_max_m": float(trace_l.rcm_error.max()) if len(tip_err_l) else 0.0,
        "collisions": result.collisions,
        "completed": result.diverged is None,
        "diverged": result.diverged,
        "manipulability_min": result.p_min,
        "damped_steps": result.damped_steps,
        **tissue_figures(log),
        "tissue_model": settings.tissue.kind,
        "plant": {
            "mass_scale": settings.plant.mass_scale,
            "joint_damping": list(settings.plant.joint_damping),
            "sensor_noise": settings.sensor_noise,
            "seed": settings.seed,
            "payload_kg": settings.plant.payload_kg,
            "friction_nm": settings.plant.friction_nm,
            "start_offset_rad": settings.start_offset.tolist(),
            "needle_radius_scale": settings.needle_radius_scale,
        },
        "kp": settings.kp.tolist(),
        "kd": settings.kd.tolist(),
        "observer_rad_s": settings.observer_rad_s.tolist(),
    }
    if not np.isfinite(out["manipulability_min"]):
        out["manipulability_min"] = None
    phase = plan.phase[result.timeline.plan_index[: len(log.t)]]
    entries, exits = surface_crossings(plan, settings, trace, log.t, phase)
    return Evaluated(out, trace, tip_err, in_body, phase, entries, exits)


def _worst_saturation(sat: np.ndarray) -> dict[str, Any]:
    """The joint whose torque was clipped most often, and in what fraction of the steps."""
    if not len(sat) or not sat.any():
        return {"torque_saturation_worst_joint": None, "torque_saturation_worst_fraction": 0.0}
    share = sat.mean(axis=0)
    j = int(np.argmax(share))
    return {"torque_saturation_worst_joint": JOINT_NAMES[j], "torque_saturation_worst_fraction": float(share[j])}


def surface_crossings(plan: Plan, settings: SimSettings, trace: ToolTrace, t: np.ndarray,
                      phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] at which the real needle's tip (radius x needle_radius_scale) crosses the tissue surface
    during the throws, into the tissue and out of it (linear between rows).

    A throw starts with the tip on the surface at its entry point: one that starts below it enters then.
    """
    needle = plan.loaded.task.needle
    tip_in_jaw = needle_tip_offset(needle.radius * settings.needle_radius_scale, np.radians(needle.grasp_deg))
    h = surface_height(plan.loaded, trace.p_jaw + trace.R_jaw @ tip_in_jaw)
    throw = phase == SUTURE
    pair = throw[:-1] & throw[1:]
    down = np.flatnonzero(pair & (h[:-1] >= 0.0) & (h[1:] < 0.0))
    up = np.flatnonzero(pair & (h[:-1] < 0.0) & (h[1:] >= 0.0))
    starts = np.flatnonzero(throw & ~np.concatenate([[False], throw[:-1]]))

    def at(i: np.ndarray) -> np.ndarray:
        return t[i] + (t[i + 1] - t[i]) * h[i] / (h[i] - h[i + 1])

    entries = np.sort(np.concatenate([at(down), t[starts[h[starts] < 0.0]]]))
    return entries, at(up)


def tissue_figures(log: SimLog) -> dict[str, float]:
    """Peak needle force [N] and torque about the jaw tip [N m] over the whole run, and the swept area [m^2]."""
    if len(log.t) == 0:
        return {"needle_force_max_n": 0.0, "needle_torque_max_nm": 0.0, "tissue_swept_area_m2": 0.0}
    return {"needle_force_max_n": float(np.linalg.norm(log.wrench[:, :3], axis=1).max()),
            "needle_torque_max_nm": float(np.linalg.norm(log.wrench[:, 3:], axis=1).max()),
            "tissue_swept_area_m2": float(log.swept_area[-1])}


def _rows(trace: ToolTrace, rows: slice) -> ToolTrace:
    """The trace of a run of rows (views)."""
    return ToolTrace(*(a[rows] for a in trace))


def sim_csv_columns(result: SimResult, ev: Evaluated) -> tuple[list[np.ndarray], list[list[str]]]:
    """The numeric and text columns of sim.csv, in sim_csv_header's order."""
    log = result.log
    force, torque = log.wrench[:, :3], log.wrench[:, 3:]
    return ([log.t, log.q, log.qd, log.q_d, log.qd_d, log.tau, ev.trace.tip, ev.tip_error, ev.trace.rcm_error,
             force, np.linalg.norm(force, axis=1), np.linalg.norm(torque, axis=1), ev.in_body],
            [phase_names(ev.phase)])
