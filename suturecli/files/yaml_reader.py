"""Read YAML files defensively: size, encoding, alias-bomb and shape checks with one-line errors."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from ..errors import TaskError

MAX_FILE_BYTES = 1 << 20
MAX_EXPANDED_NODES = 100_000


class SafeLoader(yaml.SafeLoader):
    """PyYAML's safe loader, but numbers like 1e4 and 4.0e4 are floats (YAML 1.2), not strings."""


SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.VERBOSE,
    ),
    list("-+0123456789."),
)


def _expanded_size(node: yaml.Node, memo: dict[int, int]) -> int:
    """Node count after alias expansion, memoised so a 'billion laughs' file costs linear time."""
    key = id(node)
    if key in memo:
        return memo[key]
    memo[key] = 1  # guards against recursive aliases
    if isinstance(node, yaml.SequenceNode):
        size = 1 + sum(_expanded_size(child, memo) for child in node.value)
    elif isinstance(node, yaml.MappingNode):
        size = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    else:
        size = 1
    memo[key] = min(size, MAX_EXPANDED_NODES + 1)
    return memo[key]


def read_text(path: Path, what: str, max_bytes: int = MAX_FILE_BYTES, kind: str = "YAML") -> str:
    """Read a small UTF-8 text file (a BOM is dropped) or raise TaskError naming the file and the problem."""
    try:
        if not path.exists():
            raise TaskError(f"{path}: {what} file not found")
        if path.is_dir():
            raise TaskError(f"{path}: is a folder, not a {what} file")
        size = path.stat().st_size
        if size > max_bytes:
            raise TaskError(f"{path}: {what} file is {size} bytes, more than {max_bytes}")
        data = path.read_bytes()
    except PermissionError:
        raise TaskError(f"{path}: {what} file is not readable (permission denied)") from None
    except OSError as exc:
        raise TaskError(f"{path}: cannot read {what} file ({exc.strerror})") from None
    if b"\x00" in data:
        raise TaskError(f"{path}: binary data, not a {kind} {what} file")
    try:
        return data.decode("utf-8-sig")  # editors and spreadsheets may write a BOM
    except UnicodeDecodeError as exc:
        raise TaskError(f"{path}: not UTF-8 text (byte {exc.start}); not a {kind} {what} file") from None


def parse_mapping(text: str, source: str, what: str) -> dict[str, Any]:
    """Parse YAML text into a mapping, refusing empty documents, alias bombs and non-mappings."""
    if not text.strip():
        raise TaskError(f"{source}: {what} file is empty")
    try:
        node = yaml.compose(text, Loader=SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise TaskError(f"{source}: unparsable YAML{where}: {problem}") from None
    if node is None:
        raise TaskError(f"{source}: {what} file is empty")
    if _expanded_size(node, {}) > MAX_EXPANDED_NODES:
        raise TaskError(f"{source}: YAML expands to more than {MAX_EXPANDED_NODES} nodes (alias bomb?)")
    if not isinstance(node, yaml.MappingNode):
        raise TaskError(f"{source}: a {what} file must be a YAML mapping of keys, not a {node.id}")
    try:
        data = SafeLoader(text).get_single_data()
    except yaml.YAMLError as exc:
        raise TaskError(f"{source}: unparsable YAML: {str(exc).splitlines()[0]}") from None
    for key in data:
        if not isinstance(key, str):
            raise TaskError(f"{source}: top-level key {key!r} is not a string")
    return data


def load_mapping(path: Path, what: str) -> dict[str, Any]:
    """Read and parse a YAML mapping file."""
    return parse_mapping(read_text(path, what), str(path), what)
