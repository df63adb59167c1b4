"""Limit keys and sweep values against their plausible ranges (issue 21): a unit slip exits 2 naming the key."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from batch_tasks import small_task
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.spec.limit_ranges import LIMIT_RANGES, implausible, markdown_table

runner = CliRunner()


def _check(tmp_path: Path, **sections) -> tuple[int, list[str]]:
    data = small_task(**sections)
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    result = runner.invoke(app, ["check", str(path), "--validate-only"])
    return result.exit_code, [" ".join(line.split()) for line in result.stderr.splitlines()]


@pytest.mark.parametrize(("sections", "line"), [
    ({"run": {"limits": {"rcm_error_m": 0.5}}},
     "run.limits.rcm_error_m: 0.5 read in metres is 500 mm; millimetres? 0.0005"),
    ({"run": {"limits": {"tip_error_m": 2}}}, "run.limits.tip_error_m: 2 read in metres is 2000 mm; millimetres? 0.002"),
    ({"run": {"limits": {"tracking_error_rad": 2}}},
     "run.limits.tracking_error_rad: 2 read in radians is 114.6 deg; milliradians? 0.002"),
    ({"acceptance": {"tip_error_m": 0.001}}, "acceptance.tip_error_m: 0.001 read in metres is 1 mm; millimetres? 1e-06"),
    ({"sim": {"acceptance": {"rcm_error_m": 0.05}}},
     "sim.acceptance.rcm_error_m: 0.05 read in metres is 50 mm; millimetres? 5e-05"),
    ({"sweep": {"parameters": {"needle_radius_m": [6, 8, 10]}}},
     "sweep.parameters.needle_radius_m: 6 read in metres is 6000 mm; millimetres? 0.006"),
])
def test_the_held_out_unit_slips_exit_2_naming_key_value_and_unit(tmp_path, sections, line):
    """The mistakes of issue 21 that passed `suture check`: each now exits 2 with one line naming it."""
    code, err = _check(tmp_path, **sections)
    assert code == 2
    assert len(err) == 1 and line in err[0], err


def test_the_defaults_and_the_bundled_tasks_are_within_their_ranges():
    """Every default limit is plausible (the table does not refuse what the project ships)."""
    from suturecli.spec.task import Acceptance, RunLimits, SimAcceptance

    for prefix, model in (("run.limits", RunLimits()), ("acceptance", Acceptance()), ("sim.acceptance", SimAcceptance())):
        for key, value in model.model_dump().items():
            if f"{prefix}.{key}" in LIMIT_RANGES:
                assert implausible(f"{prefix}.{key}", value) is None, (prefix, key, value)
    for name in ("single-stitch", "three-throw", "tilted-tissue"):
        assert runner.invoke(app, ["check", name, "--validate-only"]).exit_code == 0


def test_every_limit_key_has_a_range_and_the_schema_shows_it():
    """run.limits, acceptance and sim.acceptance: every key has a range, and `suture schema` states it."""
    from suturecli.spec.task import Acceptance, RunLimits, SimAcceptance

    for prefix, model in (("run.limits", RunLimits), ("acceptance", Acceptance), ("sim.acceptance", SimAcceptance)):
        for key in model.model_fields:
            assert f"{prefix}.{key}" in LIMIT_RANGES, f"{prefix}.{key}"
    schema = runner.invoke(app, ["schema"]).stdout
    desc = json.loads(schema)["$defs"]["RunLimits"]["properties"]["rcm_error_m"]["description"]
    assert desc.endswith("plausible 0.01 to 5 mm")


def test_readme_has_the_table_of_ranges():
    """README's Task files section holds the table generated from the one module (kept in step)."""
    readme = (Path(__file__).parents[1] / "README.md").read_text(encoding="utf-8")
    assert markdown_table() in readme
