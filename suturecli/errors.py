"""One exception root for suturecli; each class carries the CLI exit code (docs/method.md "6. Exit codes and infeasibility").

Exit codes: 0 done and within the task's acceptance limits; 1 well-formed but infeasible, or outside the
limits (its summary.json and figures are still written); 2 malformed input or usage; 3 hardware or safety
stop.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

EXIT_OK = 0
EXIT_LIMITS = 1
EXIT_BAD_INPUT = 2
EXIT_HARDWARE = 3

# Why a well-formed task cannot be done (summary.json `infeasible_category`, the `category` column of a
# batch's summary.csv). The names are stable: scripts and `suture ports` sort candidates by them.
INFEASIBLE_CATEGORIES: dict[str, str] = {
    "reach": "a point the arm cannot reach with the shaft through the trocar",
    "wrist_limit": "the EndoWrist (wrist pitch, wrist yaw or its disc servos) beyond its travel",
    "joint_limit": "an arm joint (q1..q6) beyond its position limit",
    "singular": "a singular pose: the arm or wrist cannot realise the motion there",
    "speed": "a joint or disc faster than its speed limit",
    "docking": "no way in or out through the port: docking, insertion depth, the port's line, no safe approach",
    "tissue": "the needle would enter the tissue outside a throw",
    "collision": "a link would come closer than environment.clearance_m to the table, the patient or an obstacle, "
                 "or touch another link",
    "convergence": "the tip compensation (eq. 37-38) did not reach its tolerance",
    "geometry": "a sweep variant whose geometry is impossible (e.g. a chord longer than the needle's diameter)",
}


class SutureError(Exception):
    """Base of every expected failure; the CLI prints its message, one line per problem."""

    exit_code: int = EXIT_LIMITS

    def lines(self) -> list[str]:
        """The message as the lines the CLI prints (one per problem)."""
        return [" ".join(str(self).split())]


class TaskError(SutureError):
    """A malformed or self-contradictory task, robot file or option (exit 2).

    `problems` holds every problem found (each `location: message`); the message joins them.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str = "", problems: list[str] | None = None) -> None:
        self.problems = list(problems) if problems else [message]
        super().__init__("\n".join(self.problems))

    def lines(self) -> list[str]:
        return [" ".join(p.split()) for p in self.problems]


@dataclass
class Where:
    """Where a plan failed, as far as it is known: segment label, throw (1-based), waypoint, times [s]."""

    segment: str | None = None
    stitch: int | None = None
    waypoint: int | None = None
    waypoints: int | None = None
    time_s: float | None = None  # plan time (from the first dock pose)
    segment_time_s: float | None = None  # time since the segment began
    point_m: tuple[float, float, float] | None = None  # the base-frame point that could not be reached or held

    def filled(self, other: Where) -> Where:
        """This location with its unknown fields taken from `other` (the inner, more precise one wins)."""
        return Where(**{f.name: getattr(self, f.name) if getattr(self, f.name) is not None else getattr(other, f.name)
                        for f in fields(self)})

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class InfeasibleError(SutureError):
    """A well-formed task the robot cannot perform (exit 1), with a `category` and `where` it failed.

    `q` (8,) is the last joint configuration the planner had when it failed (for the figure), or None;
    `remedy` what would fix it, when there is a known one.
    """

    exit_code = EXIT_LIMITS

    def __init__(self, message: str, category: str, where: Where | None = None, remedy: str | None = None,
                 q: Any = None) -> None:
        if category not in INFEASIBLE_CATEGORIES:
            raise ValueError(f"unknown infeasibility category {category!r}")
        super().__init__(f"{message}; {remedy}" if remedy else message)
        self.message = message
        self.category = category
        self.where = where or Where()
        self.remedy = remedy
        self.q = q
        self.remedy_search: dict[str, Any] | None = None  # planning.remedies: what was tried, how long it took

    def locate(self, **where: Any) -> InfeasibleError:
        """Add what an outer caller knows (segment, stitch, times, ...) where the raiser did not; returns self."""
        self.where = self.where.filled(Where(**where))
        return self

    def lines(self) -> list[str]:
        return [" ".join(f"infeasible ({self.category}): {self}".split())]

    def record(self) -> dict[str, Any]:
        """The summary.json keys of an infeasible result."""
        record = {"ok": False, "infeasible": True, "infeasible_category": self.category,
                  "infeasible_message": self.message, "infeasible_remedy": self.remedy,
                  "infeasible_where": self.where.as_dict(), "failures": [self.lines()[0]]}
        if self.remedy_search is not None:
            record["infeasible_remedy_search"] = self.remedy_search
        return record


class LimitsExceeded(SutureError):
    """The command ran, but its results are outside the task's acceptance limits (exit 1)."""

    exit_code = EXIT_LIMITS


class DivergenceError(SutureError):
    """A simulation that blew up (NaN, a joint leaving its limits); output so far is kept (exit 1)."""

    exit_code = EXIT_LIMITS


class HardwareError(SutureError):
    """A robot, servo or network failure, or a safety stop (exit 3)."""

    exit_code = EXIT_HARDWARE


class OutputError(SutureError):
    """A result file that could not be written (a full disk, a read-only folder); exit 1.

    The files written before it are kept and an earlier file of the same name is left as it was.
    """

    exit_code = EXIT_LIMITS


class LogWriteError(HardwareError):
    """run.csv could not be written during a run (exit 3): the run stops the robot; the rows before are kept."""
