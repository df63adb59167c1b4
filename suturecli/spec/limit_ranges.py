"""The plausible range of every limit key and sweep value, and the unit slip a value outside it points to.

One table for the task schema (`run.limits.*`, `acceptance.*`, `sim.acceptance.*`), the sweep values
(`sweep.parameters.*`) and their documentation (`suture schema`, README "Task files"). A limit read in
the wrong unit is not a stricter or looser limit, it switches the check off (a 0.5 m RCM stop) or makes
every run fail: such a value is refused (exit 2) with the key, the value as read and the likely slip.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple


class Range(NamedTuple):
    """A closed plausible interval [lo, hi] in the key's SI unit, and why it is where it is."""

    lo: float
    hi: float
    unit: str  # "m", "rad", "s", "deg" or "" (a ratio)
    why: str


_TIGHT = 0.0  # a limit tighter than any measurement still means "fail" (a deliberate test): allowed
LIMIT_RANGES: dict[str, Range] = {
    "run.limits.rcm_error_m": Range(1e-5, 5e-3, "m", "the shaft must stay within millimetres of the trocar"),
    "run.limits.tip_error_m": Range(1e-5, 1e-2, "m", "a needle tip centimetres off is already a wrong bite"),
    "run.limits.tracking_error_rad": Range(1e-5, 0.05, "rad", "3 deg of an arm joint is centimetres at the tip"),
    "run.limits.feedback_age_s": Range(0.005, 1.0, "s", "a second without feedback at speed is centimetres"),
    "run.limits.accept_rcm_error_m": Range(1e-6, 5e-3, "m", "as run.limits.rcm_error_m"),
    "run.limits.accept_tip_error_m": Range(1e-6, 1e-2, "m", "as run.limits.tip_error_m"),
    "acceptance.tip_error_m": Range(_TIGHT, 1e-4, "m", "a plan is exact to microns; 0.1 mm is a coarse plan"),
    "acceptance.rcm_error_m": Range(_TIGHT, 1e-4, "m", "as acceptance.tip_error_m"),
    "acceptance.entry_exit_error_m": Range(_TIGHT, 1e-3, "m", "the needle must cross at the marked points"),
    "acceptance.bite_depth_error_m": Range(_TIGHT, 1e-3, "m", "the bite depth is a few millimetres"),
    "acceptance.min_insertion_m": Range(0.0, 0.3, "m", "the instrument is 0.4 m long"),
    "acceptance.min_chord_m": Range(0.0, 0.05, "m", "a throw spans millimetres"),
    "acceptance.min_success": Range(0.0, 1.0, "", "a probability (`suture robust`); 95 is a percentage: 0.95"),
    "sim.acceptance.tip_error_m": Range(_TIGHT, 5e-3, "m", "a simulated tip millimetres off fails the stitch"),
    "sim.acceptance.rcm_error_m": Range(_TIGHT, 5e-3, "m", "as sim.acceptance.tip_error_m"),
    "sweep.parameters.tissue_tilt_x_deg": Range(-80.0, 80.0, "deg", "the needle must reach the tilted surface"),
    "sweep.parameters.tissue_tilt_y_deg": Range(-80.0, 80.0, "deg", "as tissue_tilt_x_deg"),
    "sweep.parameters.stitch_rotation_deg": Range(-360.0, 360.0, "deg", "one turn either way"),
    "sweep.parameters.stitch_dx_m": Range(-0.1, 0.1, "m", "the body's tissue is within centimetres"),
    "sweep.parameters.stitch_dy_m": Range(-0.1, 0.1, "m", "as stitch_dx_m"),
    "sweep.parameters.trocar_dx_m": Range(-0.1, 0.1, "m", "a port moves by centimetres"),
    "sweep.parameters.trocar_dy_m": Range(-0.1, 0.1, "m", "as trocar_dx_m"),
    "sweep.parameters.trocar_dz_m": Range(-0.1, 0.1, "m", "as trocar_dx_m"),
    "sweep.parameters.needle_radius_m": Range(0.002, 0.05, "m", "suture needles are 2-50 mm in radius"),
}

_UNIT_WORDS = {"m": "metres", "rad": "radians", "s": "seconds", "deg": "degrees"}
# How a value in the key's unit reads in the unit people think in, and the slips to try (name, factor).
_SHOWN = {"m": ("mm", 1e3), "rad": ("deg", 180.0 / math.pi), "s": ("ms", 1e3)}
_RANGE_SHOWN = {**_SHOWN, "rad": ("mrad", 1e3)}
_SLIPS = {
    "m": (("millimetres", 1e-3), ("micrometres", 1e-6), ("centimetres", 1e-2)),
    "rad": (("milliradians", 1e-3), ("degrees", math.pi / 180.0)),
    "s": (("milliseconds", 1e-3),),
    "deg": (("radians", 180.0 / math.pi),),
}


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def range_text(key: str) -> str:
    """The plausible range of `key` as people read it, e.g. "0.01 to 5 mm"."""
    r = LIMIT_RANGES[key]
    if r.unit in _RANGE_SHOWN:
        name, k = _RANGE_SHOWN[r.unit]
        return f"{_fmt(r.lo * k)} to {_fmt(r.hi * k)} {name}"
    return f"{_fmt(r.lo)} to {_fmt(r.hi)}" + (f" {r.unit}" if r.unit else "")


def described(key: str, text: str) -> str:
    """A schema description with the key's plausible range appended (`suture schema`)."""
    return f"{text}; plausible {range_text(key)}"


def implausible(key: str, value: float) -> str | None:
    """None if `value` is within the range of `key`; else what it reads as and the likely slip, e.g.
    "0.5 read in metres is 500 mm; millimetres? 0.0005 (plausible 0.01 to 5 mm)"."""
    r = LIMIT_RANGES[key]
    if r.lo <= value <= r.hi:
        return None
    read = f"{_fmt(value)} read in {_UNIT_WORDS.get(r.unit, r.unit)}" if r.unit else _fmt(value)
    if r.unit in _SHOWN:
        name, k = _SHOWN[r.unit]
        read += f" is {_fmt(value * k)} {name}"
    for word, factor in _SLIPS.get(r.unit, ()):
        if r.lo <= value * factor <= r.hi:
            return f"{read}; {word}? {_fmt(value * factor)} (plausible {range_text(key)})"
    return f"{read}, outside the plausible {range_text(key)} ({r.why})"


def range_checker(prefix: str) -> Any:
    """A pydantic `field_validator("*")` body for the section at `prefix` (e.g. "run.limits"): each of its
    keys in the table is checked; the error lands on the key, so it prints as `prefix.key: message`."""

    def check(cls: Any, value: Any, info: Any) -> Any:
        key = f"{prefix}.{info.field_name}"
        if key in LIMIT_RANGES and isinstance(value, (int, float)) and not isinstance(value, bool):
            problem = implausible(key, float(value))
            if problem is not None:
                raise ValueError(problem)
        return value

    return check


def sweep_axis_problem(name: str, axis: Any) -> str | None:
    """The first implausible value of a sweep axis (a list of values or a range with min and max)."""
    key = f"sweep.parameters.{name}"
    if key not in LIMIT_RANGES:
        return None
    values = list(axis) if isinstance(axis, list) else [axis.min, axis.max]
    for v in values:
        problem = implausible(key, float(v))
        if problem is not None:
            return problem
    return None


def markdown_table() -> str:
    """The table of ranges for README "Task files" (kept in step by tests/test_limit_ranges.py)."""
    rows = ["| key | plausible range | why |", "|---|---|---|"]
    rows += [f"| `{key}` | {range_text(key)} | {r.why} |" for key, r in LIMIT_RANGES.items()]
    return "\n".join(rows)
