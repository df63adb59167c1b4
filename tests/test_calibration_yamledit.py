"""Surgical YAML edits: only the numbers change; the result is validated before it replaces the file."""

from __future__ import annotations

import pytest
import yaml

from suturecli.errors import TaskError
from suturecli.files.yaml_edit import format_number, set_number_list, set_string, write_validated

TASK = """# my task: comments stay
name: demo   # inline
trocar: [0.52, 0.0, 0.15]     # measured 2026-12-01
needle:
  radius: 0.0127
"""


def _changed_lines(a: str, b: str) -> list[tuple[str, str]]:
    return [(x, y) for x, y in zip(a.splitlines(), b.splitlines()) if x != y]


def test_flow_list_numbers_are_replaced_in_place():
    """A flow list keeps its brackets, spacing and trailing comment; only its numbers change."""
    out = set_number_list(TASK, "t.yaml", ("trocar",), [0.6, -0.001, 0.1234567])
    assert _changed_lines(TASK, out) == [
        (
            "trocar: [0.52, 0.0, 0.15]     # measured 2026-12-01",
            "trocar: [0.6, -0.001, 0.1234567]     # measured 2026-12-01",
        )
    ]


def test_block_list_stays_a_block_list():
    """Each item of a block list is replaced on its own line, comments kept."""
    text = "trocar:\n  - 0.52   # x\n  - 0.0\n  - 0.15\nname: a\n"
    out = set_number_list(text, "t.yaml", ("trocar",), [1.0, 2.0, 3.0])
    assert out == "trocar:\n  - 1.0   # x\n  - 2.0\n  - 3.0\nname: a\n"


def test_null_and_empty_values_become_a_flow_list():
    """`null` and an empty value in a nested section are replaced by [x, y, z], comments kept."""
    text = "tool:\n  adapter_length_m: null      # nominal\n  jaw_tip_offset_m:   # later\ntm:\n  a: 1\n"
    out = set_number_list(text, "r.yaml", ("tool", "jaw_tip_offset_m"), [0.0, 0.0, 0.0105])
    assert "  jaw_tip_offset_m: [0.0, 0.0, 0.0105]   # later\n" in out
    out = set_number_list(text, "r.yaml", ("tool", "adapter_length_m"), [0.1])
    assert "  adapter_length_m: [0.1]      # nominal\n" in out


def test_missing_key_and_section_are_added():
    """A missing key is added at the end of its section; a missing section at the end of the file."""
    text = "name: r\ntool:\n  adapter_length_m: null\ntm:\n  a: 1\n"
    out = set_number_list(text, "r.yaml", ("tool", "jaw_tip_offset_m"), [0.0, 0.0, 0.01])
    assert yaml.safe_load(out)["tool"] == {"adapter_length_m": None, "jaw_tip_offset_m": [0.0, 0.0, 0.01]}
    assert out.startswith("name: r\ntool:\n  adapter_length_m: null\n  jaw_tip_offset_m: [0.0, 0.0, 0.01]\ntm:\n")
    out = set_number_list("name: r\n", "r.yaml", ("tool", "jaw_tip_offset_m"), [0.0, 0.0, 0.01])
    assert yaml.safe_load(out) == {"name": "r", "tool": {"jaw_tip_offset_m": [0.0, 0.0, 0.01]}}


def test_integers_stay_integers():
    """Servo counts are written as YAML integers."""
    out = set_number_list("zero_counts: [0, 0, 0, 0]\n", "r.yaml", ("zero_counts",), [0, 12, -7, 300])
    assert out == "zero_counts: [0, 12, -7, 300]\n"


def test_alias_is_refused():
    """A value shared through a YAML alias is not edited behind the user's back."""
    text = "base: &p [0.1, 0.2, 0.3]\ntrocar: *p\n"
    with pytest.raises(TaskError, match="t.yaml: trocar: is a YAML anchor or alias"):
        set_number_list(text, "t.yaml", ("trocar",), [1.0, 2.0, 3.0])


def test_small_numbers_are_written_so_yaml_reads_floats():
    """1e-5 is written in fixed point: PyYAML reads `1e-05` as a string."""
    assert format_number(1e-5) == "0.00001"
    assert yaml.safe_load(f"x: {format_number(1e-5)}")["x"] == pytest.approx(1e-5)
    assert format_number(-0.0) == "0.0"


def test_a_refused_result_leaves_the_file_untouched(tmp_path):
    """When validation fails the original bytes stay and no temporary file is left behind."""
    path = tmp_path / "t.yaml"
    path.write_text(TASK)

    def refuse(_):
        raise TaskError(f"{_}: no")

    with pytest.raises(TaskError, match=f"{path}: no"):
        write_validated(path, "trocar: broken\n", refuse)
    assert path.read_text() == TASK
    assert [p.name for p in tmp_path.iterdir()] == ["t.yaml"]


def test_set_string_replaces_one_scalar_and_keeps_its_comment():
    """A scalar becomes a double-quoted string in place; every other line and the inline comment stay."""
    out = set_string(TASK, "t.yaml", ("name",), "/abs/path: with colon")
    assert _changed_lines(TASK, out) == [("name: demo   # inline", 'name: "/abs/path: with colon"   # inline')]
    assert yaml.safe_load(out)["name"] == "/abs/path: with colon"
    with pytest.raises(TaskError, match="needle: expected a single value"):
        set_string(TASK, "t.yaml", ("needle",), "x")
