"""Servo zero offsets of the EndoWrist discs from recordings with the instrument straight.

With the wrist straight (pitch = yaw = 0) and the jaw at a known angle (closed: 0), the discs must sit
at a_ref = M (roll, 0, 0, jaw_ref) through the joint-to-disc coupling M (docs/hardware.md "2. The EndoWrist"). A
drive reports raw counts c = zero + a cpr, so the zero of disc k is

    zero_k = mean_i(c_ik) - a_ref_k cpr        (k = pitch disc a5, blade discs a6, a7).

The roll disc a4 keeps its zero: joint 6 rolls the instrument and the roll disc is held at zero. The
error the old zeros would have caused, in joint space, is D (a_old - a_ref) with D = M^-1 and
a_old = (mean c - old zero) / cpr: how far off "straight" the wrist was.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import TaskError

WRIST_DISCS = (1, 2, 3)  # indices of a5, a6, a7 in (a4, a5, a6, a7)
DISC_COLUMNS = ("a5", "a6", "a7")
MIN_RECORDS = 3  # re-straighten between records: the spread is the repeatability of "straight"
MAX_SPREAD_RAD = math.radians(1.0)  # disc SD above this: the instrument was not straight each time
MAX_SHIFT_RAD = math.radians(45.0)  # a larger zero change means a wrong instrument or a slipped disc


class WristZeroFit(NamedTuple):
    """New zero counts of the four drives and what the old ones would have cost."""

    zero_counts: np.ndarray  # (4,) int, a4 unchanged
    shift_counts: np.ndarray  # (4,) new - old
    disc_sd_rad: np.ndarray  # (3,) SD of the recorded a5..a7 over the records
    joint_error_rad: np.ndarray  # (3,) pitch, yaw, jaw error with the old zeros
    n_records: int


def reference_discs(M: np.ndarray, jaw_rad: float) -> np.ndarray:
    """Disc angles a_ref (4,) [rad] of the straight instrument: M (0, 0, 0, jaw)."""
    return np.asarray(M, dtype=float) @ np.array([0.0, 0.0, 0.0, jaw_rad])


def fit_wrist_zero(
    counts: np.ndarray, old_zero: np.ndarray, counts_per_rad: float, M: np.ndarray, jaw_rad: float, source: str
) -> WristZeroFit:
    """Zero counts from recorded raw counts (n, 3) of discs a5..a7 (module docstring)."""
    counts = np.asarray(counts, dtype=float)
    n = len(counts)
    if n < MIN_RECORDS:
        raise TaskError(
            f"{source}: {n} record(s); the servo zero needs at least {MIN_RECORDS}, re-straightening the "
            f"instrument between them"
        )
    old_zero = np.asarray(old_zero, dtype=np.int64)
    a_ref = reference_discs(M, jaw_rad)
    mean = counts.mean(axis=0)
    zero = old_zero.copy()
    zero[list(WRIST_DISCS)] = np.rint(mean - a_ref[list(WRIST_DISCS)] * counts_per_rad).astype(np.int64)
    a_old = np.zeros(4)
    a_old[list(WRIST_DISCS)] = (mean - old_zero[list(WRIST_DISCS)]) / counts_per_rad
    a_old[0] = a_ref[0]
    joint_err = np.linalg.solve(np.asarray(M, dtype=float), a_old - a_ref)[1:]
    return WristZeroFit(
        zero_counts=zero,
        shift_counts=zero - old_zero,
        disc_sd_rad=counts.std(axis=0, ddof=1) / counts_per_rad,
        joint_error_rad=joint_err,
        n_records=n,
    )


def wrist_sanity(fit: WristZeroFit, counts_per_rad: float, max_spread_rad: float, max_shift_rad: float) -> list[str]:
    """Reasons the zeros must not be written (empty when they pass)."""
    problems = []
    k = int(np.argmax(fit.disc_sd_rad))
    if fit.disc_sd_rad[k] > max_spread_rad:
        problems.append(
            f"disc {DISC_COLUMNS[k]} varies by {math.degrees(fit.disc_sd_rad[k]):.2f} deg (SD) between records, "
            f"above {math.degrees(max_spread_rad):.2f} deg: the instrument was not straight the same way each time"
        )
    shift = np.abs(fit.shift_counts[list(WRIST_DISCS)]) / counts_per_rad
    k = int(np.argmax(shift))
    if shift[k] > max_shift_rad:
        problems.append(
            f"disc {DISC_COLUMNS[k]} zero moves {math.degrees(shift[k]):.1f} deg, more than "
            f"{math.degrees(max_shift_rad):.0f} deg: check the instrument is seated and the right one"
        )
    return problems
