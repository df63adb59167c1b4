"""Shared pydantic types and the rendering of validation errors: every problem, one `dotted.location: message`
line each, that names the real mistake (a typo's near miss, the unit a number was read in)."""

from __future__ import annotations

import difflib
import math
import re
import types
import typing
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ValidationError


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

_SUFFIX_UNITS = (("_m", "m"), ("_s", "s"), ("_deg", "deg"), ("_hz", "Hz"), ("_rad", "rad"), ("_kg", "kg"),
                 ("_nm", "N m"), ("_m2", "m^2"), ("radius", "m"))
UNIT_WORDS = {"m": "metres", "s": "seconds", "deg": "degrees", "rad": "radians", "Hz": "hertz", "kg": "kilograms"}
_UPPER = {"less_than_equal": ("le", "at most"), "less_than": ("lt", "below")}
_LOWER = ("greater_than", "greater_than_equal")


def _is_label(item: Any) -> bool:
    return isinstance(item, str) and "[" in item  # a union member's label, e.g. "function-before[...]"


def location(loc: tuple[Any, ...]) -> str:
    """A pydantic location as `dotted.key[0].name` (union member labels dropped)."""
    parts: list[str] = []
    for item in loc:
        if _is_label(item):
            continue
        if isinstance(item, int):
            parts.append(f"[{item}]")
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts) or "(top level)"


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models an annotation can hold (through Optional, unions, lists and Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    origin = typing.get_origin(annotation)
    if origin is None and not isinstance(annotation, types.UnionType):
        return []
    return [m for arg in typing.get_args(annotation) for m in _models_in(arg)]


def _model_at(model: type[BaseModel] | None, path: tuple[Any, ...]) -> type[BaseModel] | None:
    """The model whose keys sit at `path` (field names; list indices and union labels are skipped)."""
    for item in path:
        if model is None:
            return None
        if isinstance(item, int) or _is_label(item):
            continue
        field = model.model_fields.get(str(item))
        if field is None:
            return None
        found = _models_in(field.annotation)
        model = found[0] if found else None
    return model


def _field_at(model: type[BaseModel] | None, loc: tuple[Any, ...]) -> tuple[str, str]:
    """(key name, unit) of the field at loc, the unit from its description `[unit]` or its name."""
    names = [x for x in loc if isinstance(x, str) and not _is_label(x)]
    if not names:
        return "", ""
    key = names[-1]
    parent = _model_at(model, tuple(names[:-1]))
    field = parent.model_fields.get(key) if parent is not None else None
    found = re.search(r"\[([^\]]+)\]", field.description or "") if field is not None else None
    if found:
        return key, found.group(1)
    return key, next((u for suffix, u in _SUFFIX_UNITS if key.endswith(suffix)), "")


def _branch_choice(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """For a field that is a union (a number or a list of them), keep the errors of the member whose
    shape matches what was written; the other member's "got a list" errors name no real mistake."""
    groups: dict[tuple[Any, ...], dict[str, list[dict[str, Any]]]] = {}
    plain: list[tuple[int, dict[str, Any]]] = []
    for i, e in enumerate(errors):
        loc = tuple(e["loc"])
        cut = next((k for k, item in enumerate(loc) if _is_label(item)), None)
        if cut is None:
            plain.append((i, e))
            continue
        groups.setdefault(loc[:cut], {}).setdefault(str(loc[cut]), []).append(e)
    kept = [e for _, e in plain]
    for branches in groups.values():
        def wrong_shape(errs: list[dict[str, Any]]) -> bool:
            return any(e["type"] == "list_type" or (e["type"] == "value_error" and "got list" in e["msg"]) for e in errs)

        fitting = [errs for errs in branches.values() if not wrong_shape(errs)]
        kept.extend(fitting[0] if fitting else next(iter(branches.values()))[:1])
    order = {id(e): i for i, e in enumerate(errors)}
    return sorted(kept, key=lambda e: order[id(e)])


def _millimetres_hint(key: str, unit: str, value: float, ok: typing.Callable[[float], bool]) -> str:
    if unit == "m" and value > 0 and ok(value / 1000.0):
        return f"; millimetres? {value:g} mm = {value / 1000.0:g} m"
    return ""


def _bound_message(e: dict[str, Any], key: str, unit: str) -> str | None:
    """A bound violation as what was read, in which unit, against which limit (with a unit hint)."""
    value, ctx = e.get("input"), e.get("ctx") or {}
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    u = f" {unit}" if unit else ""
    if e["type"] in _UPPER:
        name, words = _UPPER[e["type"]]
        bound = float(ctx[name])
        ok = (lambda v: v <= bound) if name == "le" else (lambda v: v < bound)
        read = f"{value:g} read in {UNIT_WORDS.get(unit, unit)}" if unit else f"{value:g}"
        return f"{read} must be {words} {bound:g}{u}" + _millimetres_hint(key, unit, float(value), ok)
    if e["type"] in _LOWER:
        return f"{e['msg']} (got {value:g}{u})"
    return None


def _message(e: dict[str, Any], model: type[BaseModel] | None) -> str:
    key, unit = _field_at(model, tuple(e["loc"]))
    if e["type"] == "extra_forbidden":
        return "unknown key (not allowed here)"
    if e["type"] == "missing":
        return "required key is missing"
    bound = _bound_message(e, key, unit)
    return bound if bound is not None else e["msg"].removeprefix("Value error, ")


def _unknown_key(e: dict[str, Any], model: type[BaseModel] | None, missing: set[str]) -> tuple[str, str | None]:
    """Message for an unknown key: its near miss among the keys allowed there, preferring a required key
    that is missing (then that key's own `missing` error is the same mistake, reported once)."""
    loc = tuple(e["loc"])
    parent = _model_at(model, loc[:-1]) if model is not None else None
    if parent is None:
        return "unknown key (not allowed here)", None
    allowed = list(parent.model_fields)
    wrong = str(loc[-1])
    near_missing = difflib.get_close_matches(wrong, [k for k in allowed if k in missing], n=1, cutoff=0.6)
    if near_missing:
        return f"unknown key; did you mean {near_missing[0]}? (required, and missing)", near_missing[0]
    near = difflib.get_close_matches(wrong, allowed, n=1, cutoff=0.6)
    if near:
        return f"unknown key; did you mean {near[0]}?", None
    return f"unknown key (allowed here: {', '.join(allowed)})", None


def validation_problems(exc: ValidationError, model: type[BaseModel] | None = None) -> list[str]:
    """Every error of exc as `dotted.location: message`, in file order where pydantic keeps it.

    With the validated `model` given, unknown keys get "did you mean" against the keys allowed at their
    place, a required key missing beside its misspelling is reported once as the typo, and bound
    violations say the value, its unit and a millimetre hint.
    """
    return list(dict.fromkeys(f"{location(loc)}: {msg}" for loc, msg in validation_entries(exc, model)))


def validation_entries(exc: ValidationError, model: type[BaseModel] | None = None) -> list[tuple[tuple[Any, ...], str]]:
    """(pydantic location, message) of every problem that `validation_problems` reports."""
    errors = _branch_choice(exc.errors(include_url=False))
    missing_at: dict[tuple[Any, ...], set[str]] = {}
    for e in errors:
        if e["type"] == "missing":
            loc = tuple(x for x in e["loc"] if not _is_label(x))
            missing_at.setdefault(loc[:-1], set()).add(str(loc[-1]))
    typo_for: set[tuple[Any, ...]] = set()
    lines: dict[tuple[Any, ...], str] = {}
    for e in errors:
        if e["type"] != "extra_forbidden":
            continue
        loc = tuple(x for x in e["loc"] if not _is_label(x))
        msg, fixed = _unknown_key(e, model, missing_at.get(loc[:-1], set()))
        if fixed is not None:
            typo_for.add((*loc[:-1], fixed))
            missing_at[loc[:-1]].discard(fixed)
        lines[tuple(e["loc"])] = msg
    out = []
    for e in errors:
        loc = tuple(e["loc"])
        if e["type"] == "missing" and tuple(x for x in loc if not _is_label(x)) in typo_for:
            continue
        out.append((loc, lines.get(loc) or _message(e, model)))
    return out


def format_validation_error(exc: ValidationError, model: type[BaseModel] | None = None) -> str:
    """Every problem of exc on one line, joined by "; " (for messages that must stay one line)."""
    return "; ".join(validation_problems(exc, model))
