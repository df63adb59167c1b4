"""Shared pydantic types and the one-line rendering of validation errors."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BeforeValidator, ValidationError


def _real(value: Any) -> float:
    # pydantic's lax float accepts "1.5" and True; a task file should not.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number, got {type(value).__name__} {value!r}")  # noqa: TRY004 (pydantic wants ValueError)
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value}")
    return value


def _vec3(value: Any) -> tuple[float, float, float]:
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"expected a list [x, y, z] of 3 numbers, got {type(value).__name__}")  # noqa: TRY004
    if len(value) != 3:
        raise ValueError(f"expected 3 numbers [x, y, z], got {len(value)}")
    out = []
    for i, v in enumerate(value):
        try:
            out.append(_real(v))
        except ValueError as exc:
            raise ValueError(f"element {i}: {exc}") from None
    return (out[0], out[1], out[2])


Real = Annotated[float, BeforeValidator(_real)]
Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_vec3)]


def _loc(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, str) and "[" in item:  # a union member's label, e.g. "function-before[...]"
            continue
        if isinstance(item, int):
            parts.append(f"[{item}]")
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts) or "(top level)"


def format_validation_error(exc: ValidationError) -> str:
    """First error as `dotted.location: message`, plus how many more there are, on one line."""
    errors = exc.errors(include_url=False)
    # For a union (scalar or list), report the member whose shape matches what was written.
    first = next((e for e in errors if not (e["type"] == "value_error" and "got list" in e["msg"])), errors[0])
    msg = first["msg"]
    msg = msg.removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        msg = "unknown key (not allowed here)"
    elif first["type"] == "missing":
        msg = "required key is missing"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{_loc(tuple(first['loc']))}: {msg}{more}"
