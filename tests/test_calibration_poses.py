"""Poses CSV: column lookup by name, units, and one-line errors naming row and column."""

from __future__ import annotations

import math

import numpy as np
import pytest

from suturecli.calibration.poses import check_joint_limits, parse_pose_csv, read_pose_csv
from suturecli.errors import TaskError

HEADER = "q1,q2,q3,q4,q5,q6"


def test_radian_columns_are_read_and_absent_wrist_joints_are_zero():
    """q1..q6 in rad are read as given; q7, q8 default to 0."""
    t = parse_pose_csv(f"{HEADER}\n0.1,0.2,0.3,0.4,0.5,0.6\n", "p.csv")
    assert t.values.shape == (1, 8)
    assert np.allclose(t.values[0], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.0, 0.0])


def test_degree_columns_extra_columns_and_order_are_handled():
    """`_deg` columns are converted, unknown columns ignored, columns found by name in any order."""
    text = "note,q6_deg,q5,q4,q3,q2,Q1_DEG,q8\nx,90,0.5,0.4,0.3,0.2,45,0.1\n"
    t = parse_pose_csv(text, "p.csv")
    assert np.allclose(t.values[0], [math.pi / 4, 0.2, 0.3, 0.4, 0.5, math.pi / 2, 0.0, 0.1])


def test_comments_and_blank_lines_are_skipped_and_lines_are_kept():
    """Lines starting with # and blank lines are skipped; each row remembers its file line."""
    t = parse_pose_csv(f"# recorded 2026-12-13\n{HEADER}\n\n0,0,0,0,0,0\n# moved\n1,1,1,1,1,1\n", "p.csv")
    assert t.lines == (4, 6)


def test_missing_column_is_named():
    """A header without q4 is refused naming the column and both accepted spellings."""
    with pytest.raises(TaskError, match=r"p.csv: header: missing column q4 or q4_deg"):
        parse_pose_csv("q1,q2,q3,q5,q6\n0,0,0,0,0\n", "p.csv")


def test_column_given_twice_is_refused():
    """q2 and q2_deg together are ambiguous."""
    with pytest.raises(TaskError, match="column q2 appears more than once"):
        parse_pose_csv(f"{HEADER},q2_deg\n0,0,0,0,0,0,0\n", "p.csv")


def test_non_number_names_row_line_and_column():
    """A text cell is refused with its row, file line and column."""
    with pytest.raises(TaskError, match=r"p.csv: row 2 \(line 3\), column q3: 'abc' is not a number"):
        parse_pose_csv(f"{HEADER}\n0,0,0,0,0,0\n0,0,abc,0,0,0\n", "p.csv")


def test_nan_and_infinity_are_refused():
    """nan and inf parse as floats but are not finite: refused with row and column."""
    with pytest.raises(TaskError, match=r"row 1 \(line 2\), column q5: nan is not a finite number"):
        parse_pose_csv(f"{HEADER}\n0,0,0,0,nan,0\n", "p.csv")
    with pytest.raises(TaskError, match=r"column q1: inf is not a finite number"):
        parse_pose_csv(f"{HEADER}\ninf,0,0,0,0,0\n", "p.csv")


def test_short_row_is_refused():
    """A row with fewer fields than the header names the row and both counts."""
    with pytest.raises(TaskError, match=r"row 1 \(line 2\): 5 fields, the header has 6"):
        parse_pose_csv(f"{HEADER}\n0,0,0,0,0\n", "p.csv")


def test_empty_file_is_refused(tmp_path):
    """An empty file is refused, saying which header is expected."""
    path = tmp_path / "p.csv"
    path.write_text("\n\n")
    with pytest.raises(TaskError, match="poses file is empty"):
        read_pose_csv(path)


def test_binary_and_missing_files_are_refused(tmp_path):
    """A binary file and a missing file each give one line naming the file."""
    path = tmp_path / "p.csv"
    path.write_bytes(b"q1\x00\x01")
    with pytest.raises(TaskError, match="binary data"):
        read_pose_csv(path)
    with pytest.raises(TaskError, match="poses file not found"):
        read_pose_csv(tmp_path / "none.csv")


def test_joint_outside_its_limit_is_refused_with_a_degrees_hint(robot):
    """45 in a radian column is beyond the joint limits and the message suggests q2_deg."""
    t = parse_pose_csv(f"{HEADER}\n0,45,0,0,0,0\n", "p.csv")
    with pytest.raises(TaskError, match=r"row 1 \(line 2\), column q2: 45 rad is outside .*name the column q2_deg"):
        check_joint_limits(t, robot.limits.lower, robot.limits.upper)
