"""First task files with a new user's typical mistakes: `suture check` names the real culprit, every one of
them, and tells malformed (exit 2) from well-formed but infeasible (exit 1)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from suturecli.cli import app

FIRST = Path(__file__).parent / "first_tasks"
runner = CliRunner()


def _check(path: Path, *extra: str):
    result = runner.invoke(app, ["check", str(path), *extra])
    assert "Traceback" not in result.output
    return result, [line for line in result.stderr.splitlines() if line]


def test_the_minimal_task_of_the_readme_is_valid_and_feasible():
    """A file with only the required keys passes check, which plans it."""
    result, err = _check(FIRST / "good.yaml")
    assert result.exit_code == 0, result.output
    assert "feasible" in result.stdout and not err


@pytest.mark.parametrize(("name", "needles"), [
    ("typos", ["needle.raduis: unknown key; did you mean radius?",
               "needle.grasp_dge: unknown key; did you mean grasp_deg?",
               "dampnig: unknown key; did you mean damping?"]),
    ("millimetres", ["trocar: [700, 0, 170] read in metres", "stitches[0].entry: [800, 9, 50] read in metres",
                     "stitches[0].exit: [800, -9, 50] read in metres"]),
    ("radius-mm", ["needle.radius: 12.7 read in metres must be at most 0.1 m; millimetres? 12.7 mm = 0.0127 m"]),
    ("radians", [("needle.arc_deg: 3.1416 read in degrees", "radians? 3.1416 rad = 180 deg")]),
    ("flipped-normal", [("tissue.normal: [0, 0, -1] points away from the trocar", "[0, 0, 1]?")]),
    ("tiny-chord", ["stitches[0]: chord |entry - exit| = 0.280 mm is shorter than acceptance.min_chord_m"]),
])
def test_a_malformed_first_task_exits_2_naming_every_culprit(name, needles):
    """Each mistake exits 2 with one line per problem, each naming the key and the likely slip."""
    result, err = _check(FIRST / f"{name}.yaml")
    assert result.exit_code == 2, result.output
    assert all(line.startswith("error: ") for line in err)
    assert len(err) == len(needles), err
    for needle, line in zip(needles, err):
        for part in (needle,) if isinstance(needle, str) else needle:
            assert part in line, (part, line)


def test_a_typo_of_a_required_key_is_reported_once_as_the_typo():
    """`raduis` beside a missing `radius` is one problem (the typo), not also "radius is missing"."""
    _, err = _check(FIRST / "typos.yaml")
    assert not any("needle.radius" in line for line in err)
    assert not any("(and " in line for line in err)


def test_millimetres_are_not_blamed_on_the_trocar_height():
    """Points in millimetres are reported as millimetres, not as a trocar metres below the tissue."""
    _, err = _check(FIRST / "millimetres.yaml")
    assert all("millimetres?" in line for line in err)
    assert not any("below the tissue" in line for line in err)


@pytest.mark.parametrize(("name", "category", "needle"), [
    ("trocar-too-high", "reach", "trocar: 1.570 m from the arm's shoulder"),
    ("trocar-far-from-stitch", "reach", "stitches[0]: its needle is 0.488 m from the trocar"),
    ("wrist-limit", "wrist_limit", "no simple change fixes it: the wrist's travel (+-80 deg) binds; tried"),
])
def test_an_infeasible_first_task_exits_1_with_its_category_and_remedy(name, category, needle):
    """A well-formed task the robot cannot do exits 1 in one line: category, where and what to change."""
    result, err = _check(FIRST / f"{name}.yaml")
    assert result.exit_code == 1, result.output
    assert len(err) == 1 and err[0].startswith(f"error: infeasible ({category}): ")
    assert needle in err[0]


def test_check_writes_nothing(tmp_path, monkeypatch):
    """check plans the task without writing any output folder."""
    monkeypatch.chdir(tmp_path)
    _check(FIRST / "wrist-limit.yaml")
    _check(FIRST / "good.yaml")
    assert list(tmp_path.iterdir()) == []


def test_validate_only_skips_the_plan():
    """--validate-only accepts an infeasible but well-formed task (exit 0) without planning it."""
    result, _ = _check(FIRST / "wrist-limit.yaml", "--validate-only")
    assert result.exit_code == 0 and "not planned" in result.stdout


def test_a_conflict_with_a_default_names_the_key_the_user_set(tmp_path):
    """A 100 deg needle with the default 140 deg grasp blames needle.arc_deg, which the user wrote."""
    data = yaml.safe_load((FIRST / "good.yaml").read_text())
    data["needle"]["arc_deg"] = 100
    path = tmp_path / "short-needle.yaml"
    path.write_text(yaml.safe_dump(data))
    result, err = _check(path)
    assert result.exit_code == 2
    assert len(err) == 1 and "needle.arc_deg: a 100 deg needle is shorter than the grasp angle" in err[0]
    assert "default 140 deg" in err[0]


def test_an_unknown_key_without_a_near_miss_lists_the_keys_allowed_there(tmp_path):
    """A key nothing like the allowed ones gets the list of keys allowed at its place."""
    data = yaml.safe_load((FIRST / "good.yaml").read_text())
    data["needle"]["colour"] = "silver"
    path = tmp_path / "colour.yaml"
    path.write_text(yaml.safe_dump(data))
    _, err = _check(path)
    assert len(err) == 1
    assert "needle.colour: unknown key (allowed here: radius, arc_deg, grasp_deg, overshoot_deg)" in err[0]
