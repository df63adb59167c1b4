"""Task and robot files cannot lie: duplicated keys, deep nesting, foreign tags and oversized documents are
one-line errors (exit 2) naming where (issue 20 item 4)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.errors import TaskError
from suturecli.files.yaml_reader import MAX_DEPTH, MAX_FILE_BYTES, parse_mapping
from suturecli.spec.resources import default_task_path, robots_dir
from suturecli.spec.task import task_schema

runner = CliRunner()
BASE = default_task_path().read_text(encoding="utf-8")


def _one_line_error(text: str, tmp_path: Path) -> str:
    path = tmp_path / "task.yaml"
    path.write_text(text, encoding="utf-8")
    result = runner.invoke(app, ["check", str(path), "--validate-only"])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def _line_of(text: str, start: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith(start))


def test_a_second_trocar_line_names_the_key_and_both_lines(tmp_path):
    text = BASE + "trocar: [0.7, 0.0, 0.2]\n"
    line = _one_line_error(text, tmp_path)
    first, second = _line_of(text, "trocar:"), len(text.splitlines())
    assert f"key 'trocar' is given twice, at line {first} and line {second}" in line


def test_a_duplicated_nested_key_is_named_with_its_path(tmp_path):
    text = BASE.replace("  radius:", "  radius: 0.01\n  radius:", 1)
    first = _line_of(text, "  radius:")
    assert f"key 'needle.radius' is given twice, at line {first} and line {first + 1}" in _one_line_error(text, tmp_path)


def test_a_duplicated_key_in_a_robot_file(tmp_path):
    for name in ("tm5-700-lnd.yaml", "tm5_700_lnd.urdf"):
        shutil.copy(robots_dir() / name, tmp_path / name)
    robot = tmp_path / "tm5-700-lnd.yaml"
    robot.write_text(robot.read_text(encoding="utf-8") + "urdf: other.urdf\n", encoding="utf-8")
    task = BASE.replace("robot: tm5-700-lnd", f"robot: {robot}")
    line = _one_line_error(task, tmp_path)
    assert "tm5-700-lnd.yaml: key 'urdf' is given twice" in line


@pytest.mark.parametrize("text", ["a: " + "[" * 5000 + "]" * 5000 + "\n",
                                  "a: " + "{b: " * 3000 + "1" + "}" * 3000 + "\n",
                                  "".join("  " * i + f"k{i}:\n" for i in range(300)) + "  " * 300 + "v: 1\n"])
def test_5000_deep_nesting_is_one_line(tmp_path, text):
    line = _one_line_error(text, tmp_path)
    assert f"nested more than {MAX_DEPTH} levels deep" in line


def test_deep_nesting_through_aliases_is_one_line(tmp_path):
    text = "a0: &a0 [1]\n" + "".join(f"a{i}: &a{i} [*a{i - 1}]\n" for i in range(1, 200))
    assert "through its aliases" in _one_line_error(text, tmp_path)


@pytest.mark.parametrize("tag", ["!foo", "!!python/object/apply:os.system", "!<tag:example.com,2000:x>"])
def test_a_non_standard_tag_is_one_line_naming_it(tmp_path, tag):
    line = _one_line_error(BASE.replace("name: ", f"name: {tag} ", 1), tmp_path)
    assert "is not allowed (only YAML's standard tags" in line and f"line {_line_of(BASE, 'name:')}" in line


def test_standard_tags_are_read():
    assert parse_mapping("a: !!str 1\nb: !!float 2\n", "x", "task") == {"a": "1", "b": 2.0}


def test_an_oversized_document_is_one_line():
    with pytest.raises(TaskError, match=f"more than {MAX_FILE_BYTES}"):
        parse_mapping("a: '" + "x" * MAX_FILE_BYTES + "'\n", "x.yaml", "task")


def test_merge_keys_and_recursive_aliases_are_not_duplicates():
    assert parse_mapping("x: &a {p: 1}\ny:\n  <<: *a\n  p: 2\n", "x", "task")["y"] == {"p": 2}
    assert parse_mapping("a: &a [*a]\n", "x", "task")["a"][0] is not None


def _schema_depth(node, defs, seen=()) -> int:
    """Collections nested in the task schema (a list or a mapping counts one level)."""
    if not isinstance(node, dict):
        return 0
    if "$ref" in node:
        name = node["$ref"].split("/")[-1]
        return 0 if name in seen else _schema_depth(defs[name], defs, (*seen, name))
    alternatives = [*node.get("anyOf", []), *node.get("oneOf", []), *node.get("allOf", [])]
    inner = [*node.get("properties", {}).values()]
    for key in ("items", "additionalProperties"):
        if isinstance(node.get(key), dict):
            inner.append(node[key])
    here = 1 if node.get("type") in ("object", "array") else 0
    return max([here + max((_schema_depth(n, defs, seen) for n in inner), default=0),
                *(_schema_depth(n, defs, seen) for n in alternatives)])


def test_the_depth_limit_is_above_what_the_schema_can_use():
    schema = task_schema()
    depth = _schema_depth(schema, schema.get("$defs", {}))
    assert 3 <= depth < MAX_DEPTH
    nested = "a: " + "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1) + "\n"  # the top mapping is one level
    assert parse_mapping(nested, "x", "task")
    with pytest.raises(TaskError, match="nested more than"):
        parse_mapping("a: " + "[" * MAX_DEPTH + "]" * MAX_DEPTH + "\n", "x", "task")
