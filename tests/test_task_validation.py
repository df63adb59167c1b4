"""Bad task input: exit 2 with one line naming the field, never a traceback, nothing written."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.spec.resources import default_task_path

runner = CliRunner()


def _base() -> dict:
    return yaml.safe_load(default_task_path().read_text())


def _write(tmp_path: Path, data) -> Path:
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def _mut(path: str, value):
    def apply(d):
        node = d
        *keys, last = path.split(".")
        for k in keys:
            node = node[int(k)] if isinstance(node, list) else node[k]
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value
        return d

    return apply


_DELETE = object()

CASES = [
    ("missing key", _mut("needle", _DELETE), "needle: required key is missing"),
    ("unknown key", _mut("gains.k3", 1.0), "gains.k3: unknown key"),
    ("unknown top key", _mut("trocarr", [0, 0, 0]), "trocarr: unknown key"),
    ("wrong shape", _mut("trocar", [0.5, 0.0]), "trocar: expected 3 numbers"),
    ("wrong type", _mut("needle.radius", "big"), "needle.radius: expected a number"),
    ("bool as number", _mut("gains.k1", True), "gains.k1: expected a number"),
    ("nan", _mut("trocar", [0.5, float("nan"), 0.1]), "trocar: element 1: expected a finite number"),
    ("inf", _mut("damping.p_s", float("inf")), "damping.p_s: expected a finite number"),
    ("non-positive radius", _mut("needle.radius", -0.01), "needle.radius: Input should be greater than 0"),
    ("zero radius", _mut("needle.radius", 0.0), "needle.radius: Input should be greater than 0"),
    ("entry = exit", lambda d: (d["stitches"][0].update(exit=d["stitches"][0]["entry"]), d)[1],
     "stitches[0]: entry and exit are the same point"),
    ("chord >= 2r", _mut("needle.radius", 0.009), "must be less than the needle diameter"),
    ("zero normal", _mut("tissue.normal", [0.0, 0.0, 0.0]), "tissue.normal: must be a non-zero vector"),
    ("point off surface", lambda d: (d["stitches"][0].update(exit=[0.8, -0.009, 0.052]), d)[1],
     "stitches[0].exit: 2.000 mm off the tissue surface"),
    ("trocar below tissue", _mut("trocar", [0.55, 0.0, 0.01]), "trocar: 40.000 mm below the tissue surface"),
    ("unknown robot", _mut("robot", "kuka-lbr"), "robot: unknown robot 'kuka-lbr'"),
    ("no stitches", _mut("stitches", []), "stitches: List should have at least 1 item"),
    ("stitch not a mapping", _mut("stitches", [[0, 0, 0]]), "stitches[0]"),
    ("grasp inside tissue", _mut("needle.grasp_deg", 60.0), "needle.grasp_deg: 60 deg would pull the jaws"),
    ("bad waypoints", _mut("motion.waypoints", 2), "motion.waypoints: Input should be greater than or equal to 10"),
]


def _assert_one_line_error(result, *needles: str, code: int = 2) -> None:
    assert result.exit_code == code, (result.exit_code, result.output)
    err = result.stderr.strip().splitlines()
    assert len(err) == 1, result.stderr
    assert err[0].startswith("error: ")
    for n in needles:
        assert n in err[0], err[0]
    assert "Traceback" not in result.output


@pytest.mark.parametrize("name, mutate, needle", CASES, ids=[c[0] for c in CASES])
def test_invalid_task_exits_2_naming_the_field(tmp_path, name, mutate, needle):
    """Each malformed or physically impossible task exits 2 with one line that names the field."""
    path = _write(tmp_path, mutate(_base()))
    out = tmp_path / "out"
    result = runner.invoke(app, ["plan", str(path), "--out", str(out)])
    _assert_one_line_error(result, needle)
    assert not out.exists()  # nothing produced


RAW = [
    ("empty", "", "task file is empty"),
    ("only comments", "# nothing\n", "task file is empty"),
    ("not a mapping", "- 1\n- 2\n", "must be a YAML mapping"),
    ("scalar", "hello\n", "must be a YAML mapping"),
    ("unparsable", "trocar: [0.5, 0.0\nneedle: {", "unparsable YAML at line"),
    ("alias bomb", ("a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                    "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
                    "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n"),
     "alias bomb"),
]


@pytest.mark.parametrize("name, text, needle", RAW, ids=[c[0] for c in RAW])
def test_unusable_file_exits_2(tmp_path, name, text, needle):
    """Empty, non-mapping, unparsable and alias-bomb files exit 2 with one line."""
    path = _write(tmp_path, text)
    _assert_one_line_error(runner.invoke(app, ["check", str(path)]), needle)


def test_binary_file_exits_2(tmp_path):
    """A binary file is refused as not a YAML task file."""
    path = tmp_path / "task.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    _assert_one_line_error(runner.invoke(app, ["plan", str(path)]), "binary data")


def test_missing_file_exits_2(tmp_path):
    """A missing task file exits 2 naming the path."""
    path = tmp_path / "nope.yaml"
    _assert_one_line_error(runner.invoke(app, ["plan", str(path)]), str(path), "not found")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_file_exits_2(tmp_path):
    """An unreadable task file exits 2 saying permission denied."""
    path = _write(tmp_path, _base())
    path.chmod(0)
    _assert_one_line_error(runner.invoke(app, ["plan", str(path)]), "not readable")


def test_folder_instead_of_file_exits_2(tmp_path):
    """A folder given as the task exits 2."""
    _assert_one_line_error(runner.invoke(app, ["check", str(tmp_path)]), "is a folder")


def test_infeasible_task_exits_1_in_one_line_with_its_outputs(tmp_path):
    """A valid but impossible task (wrist beyond 80 deg) exits 1, one line naming category, waypoint, joint."""
    import math

    d = _base()
    a = math.radians(40)
    d["tissue"]["normal"] = [-math.sin(a), 0.0, math.cos(a)]
    out = tmp_path / "out"
    result = runner.invoke(app, ["plan", str(_write(tmp_path, d)), "--out", str(out)])
    _assert_one_line_error(result, "infeasible (wrist_limit)", "waypoint 0/400", "wrist_yaw needs", "by 9.8 deg",
                           code=1)
    assert (out / "summary.json").is_file() and (out / "infeasible.png").is_file()


def test_check_accepts_every_shipped_task():
    """`suture check` passes each bundled task."""
    from suturecli.spec.resources import bundled_tasks

    for path in bundled_tasks():
        result = runner.invoke(app, ["check", str(path)])
        assert result.exit_code == 0, result.output
        assert "ok" in result.stdout


def test_schema_is_json_with_the_fixed_keys():
    """`suture schema` prints a JSON schema containing the fixed key paths."""
    import json

    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    props = schema["properties"]
    for key in ("trocar", "tissue", "needle", "stitches", "gains", "damping", "robot"):
        assert key in props
    defs = schema["$defs"]
    assert {"k1", "k2"} <= set(defs["Gains"]["properties"])
    assert {"sigma0", "p_s"} <= set(defs["Damping"]["properties"])
    assert "radius" in defs["Needle"]["properties"] and "normal" in defs["Tissue"]["properties"]


def test_exponent_numbers_without_a_sign_are_numbers(tmp_path):
    """`kp: 1e4` and `4.0e4` read as numbers (YAML 1.2), not as strings that fail validation."""
    from suturecli.spec.task_file import load_task

    text = default_task_path().read_text() + "sim:\n  kp: [9e2, 9e2, 9e2, 9e2, 9e2, 4.0e4, 4e4, 4e4]\n  kd: 6e1\n"
    path = tmp_path / "t.yaml"
    path.write_text(text)
    sim = load_task(path).task.sim
    assert sim.kp == [900.0] * 5 + [40000.0] * 3 and sim.kd == 60.0


def test_a_wrong_element_in_a_gain_list_is_named(tmp_path):
    """A non-number inside a per-joint gain list is reported at its index, not as 'got list'."""
    text = default_task_path().read_text() + "sim:\n  kp: [900, 900, fast, 900, 900, 900, 900, 900]\n"
    path = tmp_path / "t.yaml"
    path.write_text(text)
    _assert_one_line_error(runner.invoke(app, ["check", str(path)]), "sim.kp[2]: expected a number, got str")
