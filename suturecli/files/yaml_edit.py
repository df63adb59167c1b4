"""Surgical edits of YAML files: change one list of numbers, keep every other byte as it was.

A calibration result goes into a file the user wrote by hand (comments, key order, spacing), so the
file is not re-dumped. The YAML is composed (not loaded) to get the text span of each node, and only
the spans of the numbers are replaced: a flow list `[x, y, z]` stays a flow list, a block list stays a
block list, trailing comments stay. A key that is absent, or holds a scalar such as `null`, gets a
flow list. The new file is validated by the caller's loader before it replaces the old one.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import yaml

from ..errors import SutureError, TaskError
from .atomic import atomic_path
from .yaml_reader import parse_mapping, read_text


def format_number(value: float, decimals: int = 7) -> str:
    """A YAML number: integers as such, floats always with a point and never an exponent.

    PyYAML reads `1e-05` as a string, so floats are written in fixed point (0.1 um resolution in m).
    """
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    text = f"{value:.{decimals}f}".rstrip("0")
    if text.endswith("."):
        text += "0"
    return "0.0" if text in ("-0.0", "0.0") else text


def flow_list(values: Sequence[float]) -> str:
    return "[" + ", ".join(format_number(v) for v in values) + "]"


def _find(mapping: yaml.MappingNode, key: str) -> tuple[yaml.Node, yaml.Node] | None:
    for k, v in mapping.value:
        if isinstance(k, yaml.ScalarNode) and k.value == key:
            return k, v
    return None


def _replace_value(text: str, key: yaml.Node, node: yaml.Node, values: Sequence[float], where: str) -> str:
    start, end = node.start_mark.index, node.end_mark.index
    if start < key.end_mark.index or text[start : start + 1] in ("&", "*"):
        raise TaskError(f"{where}: is a YAML anchor or alias shared with other keys; edit it by hand")
    if isinstance(node, yaml.ScalarNode):
        gap = " " if start > 0 and text[start - 1] == ":" else ""
        return text[:start] + gap + flow_list(values) + text[end:]
    if not isinstance(node, yaml.SequenceNode) or not all(isinstance(v, yaml.ScalarNode) for v in node.value):
        raise TaskError(f"{where}: expected a list of {len(values)} numbers; edit it by hand")
    if len(node.value) != len(values):
        if not node.flow_style:
            raise TaskError(
                f"{where}: a block list of {len(node.value)} items, expected {len(values)}; edit it by hand"
            )
        return text[:start] + flow_list(values) + text[end:]
    for item, value in reversed(list(zip(node.value, values))):
        text = text[: item.start_mark.index] + format_number(value) + text[item.end_mark.index :]
    return text


def _insert_key(text: str, mapping: yaml.MappingNode, key: str, values: Sequence[float]) -> str:
    """Add `key: [..]` as the last entry of a block mapping, at its indentation."""
    if mapping.flow_style or not mapping.value:
        raise TaskError(f"cannot add '{key}' to a flow-style or empty mapping; add it by hand")
    indent = mapping.value[0][0].start_mark.column
    last = mapping.value[-1][1].end_mark
    lines = text.splitlines(keepends=True)
    at = last.line if last.column == 0 else last.line + 1  # first line after the last value
    if at > 0 and at <= len(lines) and not lines[at - 1].endswith("\n"):
        lines[at - 1] += "\n"
    lines.insert(at, " " * indent + f"{key}: {flow_list(values)}\n")
    return "".join(lines)


def set_number_list(text: str, source: str, key_path: Sequence[str], values: Sequence[float]) -> str:
    """Text with the list at key_path (e.g. ("tool", "jaw_tip_offset_m")) set to `values`."""
    parse_mapping(text, source, "YAML")  # one-line errors for unparsable files
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    where = f"{source}: {'.'.join(key_path)}"
    for depth, key in enumerate(key_path):
        found = _find(node, key)
        last = depth == len(key_path) - 1
        if found is None:
            if last:
                return _insert_key(text, node, key, values)
            if depth == 0:  # a missing top-level section: append it at the end of the file
                sep = "" if text.endswith("\n") else "\n"
                nested = "".join("  " * (i + 1) + f"{k}:\n" for i, k in enumerate(key_path[1:-1]))
                tail = "  " * (len(key_path) - 1) + f"{key_path[-1]}: {flow_list(values)}\n"
                return text + sep + f"{key}:\n" + nested + tail
            raise TaskError(f"{where}: section '{key}' is missing; add it by hand")
        k_node, v_node = found
        if last:
            return _replace_value(text, k_node, v_node, values, where)
        if not isinstance(v_node, yaml.MappingNode):
            raise TaskError(f"{where}: '{key}' is not a mapping; edit it by hand")
        node = v_node
    raise AssertionError("unreachable")  # the loop returns on its last key


def set_string(text: str, source: str, key_path: Sequence[str], value: str) -> str:
    """Text with the scalar at key_path (e.g. ("robot",)) set to the string `value`, double-quoted."""
    import json

    parse_mapping(text, source, "YAML")
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    where = f"{source}: {'.'.join(key_path)}"
    for key in key_path:
        found = _find(node, key) if isinstance(node, yaml.MappingNode) else None
        if found is None:
            raise TaskError(f"{where}: not found; edit it by hand")
        node = found[1]
    if not isinstance(node, yaml.ScalarNode):
        raise TaskError(f"{where}: expected a single value; edit it by hand")
    return text[: node.start_mark.index] + json.dumps(value) + text[node.end_mark.index :]


def set_top_string(text: str, source: str, key: str, value: str) -> str:
    """Text with the top-level scalar `key` set to the string `value` (appended at the end if absent)."""
    import json

    node = yaml.compose(text, Loader=yaml.SafeLoader)
    if isinstance(node, yaml.MappingNode) and _find(node, key) is not None:
        return set_string(text, source, (key,), value)
    sep = "" if not text or text.endswith("\n") else "\n"
    return text + sep + f"{key}: {json.dumps(value)}\n"


def write_validated(path: Path, text: str, validate: Callable[[Path], object]) -> None:
    """Replace path with text only if `validate(temporary copy)` accepts it (`atomic_path`: renamed over it).

    The copy sits beside the original so relative paths inside it (robot, urdf) resolve the same way. A
    full disk is an OutputError (exit 1); the original is then unchanged.
    """
    path = Path(path)
    read_text(path, "YAML")  # the target must exist and be readable
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
        try:
            validate(tmp)
        except SutureError as exc:  # name the user's file, not the temporary copy
            raise type(exc)(str(exc).replace(str(tmp), str(path))) from None
        os.chmod(tmp, path.stat().st_mode & 0o7777)


def set_block(text: str, source: str, key_path: Sequence[str], mapping: dict) -> str:
    """Text with key_path (e.g. ("tm", "commissioned")) set to a block mapping of plain values, replacing the
    key's old value (and the lines it spans) or adding it as the last entry of its parent; a missing
    top-level parent is added at the end of the file. Every other byte is kept."""
    parse_mapping(text, source, "YAML")
    root = yaml.compose(text, Loader=yaml.SafeLoader)
    *parents, key = key_path
    node, indent = root, 0
    for depth, name in enumerate(parents):
        found = _find(node, name)
        if found is None:
            if depth > 0:
                raise TaskError(f"{source}: {'.'.join(key_path)}: section '{name}' is missing; add it by hand")
            sep = "" if text.endswith("\n") else "\n"
            return text + sep + f"{name}:\n" + _block(key, mapping, 2)
        if not isinstance(found[1], yaml.MappingNode) or found[1].flow_style or not found[1].value:
            raise TaskError(f"{source}: {'.'.join(key_path)}: '{name}' is not a block mapping; edit it by hand")
        node = found[1]
        indent = node.value[0][0].start_mark.column
    lines = text.splitlines(keepends=True)
    found = _find(node, key)
    if found is not None:  # replace the key's lines (from its own line to the end of its value)
        first, end = found[0].start_mark.line, found[1].end_mark
        last = end.line if end.column > 0 else end.line - 1
        return "".join(lines[:first]) + _block(key, mapping, indent) + "".join(lines[last + 1:])
    end = node.value[-1][1].end_mark
    at = end.line if end.column == 0 else end.line + 1
    if 0 < at <= len(lines) and not lines[at - 1].endswith("\n"):
        lines[at - 1] += "\n"
    return "".join(lines[:at]) + _block(key, mapping, indent) + "".join(lines[at:])


def _block(key: str, mapping: dict, indent: int) -> str:
    body = yaml.safe_dump(mapping, sort_keys=False, default_flow_style=False)
    pad = " " * (indent + 2)
    return " " * indent + f"{key}:\n" + "".join(pad + line + "\n" for line in body.splitlines())
