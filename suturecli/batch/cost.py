"""How long a batch job will take, estimated from its task before it runs, so the longest start first.

With jobs handed out in the order given, a long task listed last starts when the others are done and
runs alone at the end (three short throws and a three-throw task ran 1.45x faster on two workers than on
one, not 1.6x). Longest first (Graham's LPT rule) keeps the workers busy to within one short job of each
other. The estimate only has to rank the jobs of one batch, so it is cheap: no planning, only the task.

Planned duration (docs/method.md "3. The surgical sequence"), dock to dock: the throws and the transfers between them at their
set durations, the needle's back-out before the retraction (a transfer), and per docking move (insertion
and retraction) the travel along the port's line at `docking.speed_m_s` with its speed ramps and the wrist
opening or closing (timed by the jaw and needle points at that speed, `planning.docking`). The line runs
from the dock pose (`docking.standoff_m` outside the wall, plus the instrument's distal length) through
the trocar to the throw; its length is taken as the straight distance from the trocar to the throw's
entry point. Work: the planner solves every waypoint (the throws', the transfers', the line's every
WAYPOINT_SPACING_M) and writes every sample; `suture sim` then steps every sample at `sim.rate_hz` with
the lead-in and settle holds, about a hundred times the plan's work per sample.
"""

from __future__ import annotations

import math

import yaml
from pydantic import ValidationError

from ..planning.trajectory import QUINTIC_PEAK_SPEED
from ..spec.task import Task
from .records import Job

RAMP_S = 1.0  # speed ramp at each end of a move along the line (planning.docking.RAMP_S) [s]
WAYPOINT_SPACING_M = 0.002  # line waypoints (planning.docking.WAYPOINT_SPACING_M) [m]
DISTAL_M = 0.0193 + 0.01  # wrist pitch axis to jaw tip, plus a margin for the needle below it at the dock [m]
WRIST_MIN_S = 1.0  # shortest wrist opening or closing (planning.docking.WRIST_MIN_S) [s]
# Rough costs on one core (the 2-core machine of benchmarks/batch_throughput.py), only their ratios matter.
SECONDS_PER_WAYPOINT = 2e-4  # IK, wrist solver and tip compensation of one waypoint
SECONDS_PER_PLAN_SAMPLE = 2e-6  # sampling, metrics and CSV of one control-rate sample
SECONDS_PER_SIM_STEP = 1.4e-4  # one simulated step with its share of evaluation, CSV and figures
SECONDS_FIXED = 1.0  # start-up and figures of any job


def _docking_s(task: Task, entry: list[float]) -> tuple[float, int]:
    """(duration [s], waypoints) of one docking move (insertion or retraction) to the throw at `entry`."""
    d = task.docking
    length = math.dist(task.trocar, entry) + d.standoff_m + DISTAL_M
    half = length / 2.0  # two moves along the line, one each side of the wrist's opening
    line_s = 2.0 * (half / d.speed_m_s + min(RAMP_S, half / d.speed_m_s))
    # the needle's far side sweeps about a quarter turn about the wrist as it opens, at the docking speed
    wrist_s = max(WRIST_MIN_S, QUINTIC_PEAK_SPEED * (DISTAL_M + 2.0 * task.needle.radius) * (math.pi / 2.0) / d.speed_m_s)
    return line_s + wrist_s, 2 * math.ceil(half / WAYPOINT_SPACING_M) + 11


def planned_duration_s(task: Task) -> float:
    """Estimated duration of the task's plan, dock to dock [s]."""
    return _duration_and_waypoints(task)[0]


def _duration_and_waypoints(task: Task) -> tuple[float, int]:
    m = task.motion
    throws = len(task.stitches)
    ins_s, ins_w = _docking_s(task, task.stitches[0].entry)
    ret_s, ret_w = _docking_s(task, task.stitches[-1].entry)
    duration = throws * m.stitch_duration_s + throws * m.transfer_duration_s + ins_s + ret_s  # transfers + back-out
    waypoints = throws * m.waypoints + throws * m.transfer_waypoints + ins_w + ret_w
    return duration, waypoints


def job_cost_s(task: Task, command: str) -> float:
    """Estimated wall time of `suture <command>` on the task, on one core [s] (a ranking, not a promise)."""
    duration, waypoints = _duration_and_waypoints(task)
    sim = task.sim
    rate = sim.rate_hz if command == "sim" else task.motion.rate_hz  # `suture sim` plans at its own rate
    cost = SECONDS_FIXED + waypoints * SECONDS_PER_WAYPOINT + duration * rate * SECONDS_PER_PLAN_SAMPLE
    if command == "sim":
        cost += (duration + sim.lead_in_s + sim.settle_s) * sim.rate_hz * SECONDS_PER_SIM_STEP
    return cost


def task_text_cost_s(task_text: str, command: str) -> float:
    """job_cost_s of a job's task YAML (validated when the job was made); 0 if it does not parse as a task."""
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        task = Task.model_validate(yaml.load(task_text, Loader=loader))  # a safe loader (C if available)
    except (yaml.YAMLError, ValidationError):
        return 0.0
    return job_cost_s(task, command)


def longest_first(jobs: list[Job]) -> list[tuple[Job, float]]:
    """The jobs with their estimated costs [s], the costliest first (ties keep the input order)."""
    costed = [(job, task_text_cost_s(job.task_text, job.command)) for job in jobs]
    return sorted(costed, key=lambda jc: -jc[1])
