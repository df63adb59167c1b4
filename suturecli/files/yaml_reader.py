"""Read YAML files defensively: size, encoding, nesting, tags, duplicated keys, alias bombs and shape, each
refused in one line naming what and where (TaskError, exit 2).

Before PyYAML builds anything, the event stream (PyYAML's parser is iterative) is checked for nesting
deeper than MAX_DEPTH (the composer and constructor recurse: 5000 levels were a RecursionError) and for
tags other than YAML's standard ones (`!!str`, `!!float`, ...). The composed nodes are then checked for a
key given twice in one mapping, which PyYAML would silently resolve to the last one.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from ..errors import TaskError

MAX_FILE_BYTES = 1 << 20
MAX_EXPANDED_NODES = 100_000
# The task schema nests 4 deep (sim: plant: joint_damping: [...]), robot files 3 (coupling: joint_to_disc:
# [[...]]); twice that is room for any hand-written file and far below the recursion limit
# (tests/test_yaml_limits.py measures the schema's depth).
MAX_DEPTH = 8
STANDARD_TAG = "tag:yaml.org,2002:"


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


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _expanded_shape(root: yaml.Node) -> tuple[int, int]:
    """(node count, collection depth) after alias expansion, memoised per node so a 'billion laughs' file
    costs linear time, and without recursion (aliases can nest deeper than the text does)."""
    memo: dict[int, tuple[int, int]] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        kids = _children(node)
        if done:
            shapes = [memo[id(k)] for k in kids]
            size = 1 + sum(s for s, _ in shapes)
            depth = 1 + max((d for _, d in shapes), default=0) if kids or not isinstance(node, yaml.ScalarNode) else 0
            memo[id(node)] = (min(size, MAX_EXPANDED_NODES + 1), depth)
        elif id(node) not in memo:
            memo[id(node)] = (1, 0)  # in progress: a recursive alias counts once
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in memo)
    return memo[id(root)]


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


def _check_events(text: str, source: str, max_depth: int) -> None:
    """Nesting depth and tags, from the parser's events (iterative: no recursion however deep the file)."""
    depth = 0
    for event in yaml.parse(text, Loader=SafeLoader):
        tag = getattr(event, "tag", None)
        if tag is not None and tag != "!" and not (tag.startswith(STANDARD_TAG) and tag in SafeLoader.yaml_constructors):
            line = event.start_mark.line + 1
            tag = "!!" + tag[len(STANDARD_TAG):] if tag.startswith(STANDARD_TAG) else tag
            raise TaskError(f"{source}: line {line}: YAML tag {tag!r} is not allowed (only YAML's standard tags, "
                            f"such as !!str and !!float)")
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > max_depth:
                line = event.start_mark.line + 1
                raise TaskError(f"{source}: line {line}: nested more than {max_depth} levels deep (no key of the "
                                f"schema is nested that deep)")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def _check_duplicate_keys(node: yaml.Node, source: str, path: str = "") -> None:
    """A key given twice in one mapping (PyYAML keeps the last silently): name it and both of its lines."""
    stack, seen_nodes = [(node, path)], set()
    while stack:
        node, path = stack.pop()
        if id(node) in seen_nodes:  # an alias: checked where it was defined (and a recursive one ends here)
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, f"{path}[{i}]") for i, child in enumerate(node.value))
        elif isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
                    name = f"{path}.{key.value}" if path else key.value
                    line = key.start_mark.line + 1
                    if key.value in seen:
                        raise TaskError(f"{source}: key '{name}' is given twice, at line {seen[key.value]} and "
                                        f"line {line}; keep one")
                    seen[key.value] = line
                    stack.append((value, name))


def parse_mapping(text: str, source: str, what: str, max_depth: int = MAX_DEPTH) -> dict[str, Any]:
    """Parse YAML text into a mapping, refusing empty or oversized documents, deep nesting, non-standard
    tags, duplicated keys, alias bombs and non-mappings."""
    if not text.strip():
        raise TaskError(f"{source}: {what} file is empty")
    size = len(text.encode("utf-8", errors="surrogatepass"))
    if size > MAX_FILE_BYTES:
        raise TaskError(f"{source}: {what} document is {size} bytes, more than {MAX_FILE_BYTES}")
    try:
        _check_events(text, source, max_depth)
        node = yaml.compose(text, Loader=SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise TaskError(f"{source}: unparsable YAML{where}: {problem}") from None
    if node is None:
        raise TaskError(f"{source}: {what} file is empty")
    size, depth = _expanded_shape(node)
    if size > MAX_EXPANDED_NODES:
        raise TaskError(f"{source}: YAML expands to more than {MAX_EXPANDED_NODES} nodes (alias bomb?)")
    if depth > max_depth:
        raise TaskError(f"{source}: nested more than {max_depth} levels deep through its aliases (no key of the "
                        f"schema is nested that deep)")
    if not isinstance(node, yaml.MappingNode):
        raise TaskError(f"{source}: a {what} file must be a YAML mapping of keys, not a {node.id}")
    _check_duplicate_keys(node, source)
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
