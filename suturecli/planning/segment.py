"""Segments of a plan and the surgical phases they belong to (docs/method.md "3. The surgical sequence").

A plan is a chain of segments, each solved at its waypoints and sampled at rest at both ends, so the
chain is C2 at every boundary: the insertion (dock pose -> wrist opening -> first stitch), the throws and
the transfers between them, and the retraction (needle out -> wrist closing -> dock pose).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .line import Line
from .trajectory import TimeLaw, time_law

JawPath = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # u (N,) -> G (N,3), R_d (N,3,3)

# The `phase` column of plan.csv, sim.csv and run.csv; "approach" and "recover" occur in run.csv only.
PHASES = ("dock", "insert", "suture", "transfer", "retract", "approach", "recover")
DOCK, INSERT, SUTURE, TRANSFER, RETRACT, APPROACH, RECOVER = range(len(PHASES))
PHASE_OF_KIND = {"insert": INSERT, "stitch": SUTURE, "transfer": TRANSFER, "retract": RETRACT}


@dataclass
class Segment:
    """One piece of the surgical sequence, solved at its waypoints.

    kind: "insert" | "stitch" | "transfer" | "retract". `jaw_path` gives the jaw target at path
    parameters u (None: the segment is defined in joint space, its jaw follows the joints). `line` is set
    while the shaft moves along, or holds on, a fixed line through the trocar (the line task of
    `planning.line` applies there instead of eq. 1-7).
    """

    kind: str
    label: str
    stitch: int  # index of the throw it belongs to or leads to
    duration_s: float
    u: np.ndarray  # waypoint path parameters in [0, 1]
    jaw_path: JawPath | None
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 8)))
    comp_errors: list[np.ndarray] = field(default_factory=list)
    law: TimeLaw = time_law
    line: Line | None = None

    @property
    def phase(self) -> int:
        """Index into PHASES."""
        return PHASE_OF_KIND[self.kind]


def phase_names(codes: np.ndarray) -> list[str]:
    """The phase names of an array of phase codes."""
    return [PHASES[int(c)] for c in codes]
