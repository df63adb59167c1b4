"""Sweeps: the `sweep` section's schema, its grid and seeded-random expansion, and the batch rows and PNG."""

from __future__ import annotations

import copy
import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from batch_tasks import small_task
from typer.testing import CliRunner

from suturecli.batch.collect import variant_name
from suturecli.batch.sweep import apply_values, expand_sweep, sweep_values
from suturecli.cli import app
from suturecli.errors import TaskError
from suturecli.spec.sweep_model import Sweep
from suturecli.spec.task import Task
from suturecli.spec.task_file import task_from_mapping

BASE: dict[str, Any] = small_task(name="base")


def sweep_of(**section: Any) -> Sweep:
    return Sweep.model_validate(section)


def variant(values: dict[str, float]) -> Task:
    """The base task with `values` applied, validated like a batch variant."""
    data = apply_values(copy.deepcopy(BASE), Task.model_validate(BASE), values)
    return task_from_mapping(data, "variant").task


def test_grid_is_every_combination_first_parameter_slowest() -> None:
    """A grid of 2 tilt values x 3 radii gives the 6 combinations, in application order."""
    s = sweep_of(parameters={"needle_radius_m": [0.011, 0.012, 0.013],
                             "tissue_tilt_x_deg": {"min": -10, "max": 10, "num": 2}})
    values = sweep_values(s)
    assert len(values) == 6
    assert list(values[0]) == ["tissue_tilt_x_deg", "needle_radius_m"]
    assert [v["tissue_tilt_x_deg"] for v in values] == [-10.0] * 3 + [10.0] * 3
    assert [v["needle_radius_m"] for v in values[:3]] == [0.011, 0.012, 0.013]


def test_random_draws_repeat_with_the_seed_and_stay_in_range() -> None:
    """Random mode: the same seed gives the same values, another seed others, all inside the ranges."""
    section = {"mode": "random", "samples": 8, "parameters": {"trocar_dx_m": {"min": -0.01, "max": 0.01},
                                                             "stitch_rotation_deg": [0.0, 45.0, 90.0]}}
    a = sweep_values(sweep_of(**section, seed=3))
    assert a == sweep_values(sweep_of(**section, seed=3))
    assert a != sweep_values(sweep_of(**section, seed=4))
    assert all(-0.01 <= v["trocar_dx_m"] <= 0.01 for v in a)
    assert {v["stitch_rotation_deg"] for v in a} <= {0.0, 45.0, 90.0}


@pytest.mark.parametrize("section, fragment", [
    ({"parameters": {"needle_radius_m": {"min": 0.01, "max": 0.02}}}, "grid range needs num"),
    ({"mode": "random", "parameters": {"needle_radius_m": [0.01]}}, "samples: required"),
    ({"parameters": {"needle_length_m": [0.01]}}, "unknown key"),
    ({"parameters": {}}, "at least one parameter"),
    ({"parameters": {"needle_radius_m": {"min": 0.02, "max": 0.01, "num": 2}}}, "below min"),
])
def test_bad_sweep_sections_are_task_errors(section: dict[str, Any], fragment: str) -> None:
    """Each malformed sweep section is a one-line TaskError (exit 2) naming the problem."""
    with pytest.raises(TaskError, match=fragment) as info:
        task_from_mapping({**BASE, "sweep": section}, "t.yaml")
    assert info.value.exit_code == 2
    assert "\n" not in str(info.value)


def test_tissue_tilt_turns_the_normal_and_keeps_stitches_on_the_tissue() -> None:
    """A 20 deg tilt about x turns the normal by 20 deg; the stitch stays on the plane with its chord."""
    t = variant({"tissue_tilt_x_deg": 20.0})
    n = np.asarray(t.tissue.normal)
    assert math.degrees(math.acos(n @ [0.0, 0.0, 1.0])) == pytest.approx(20.0)
    f, g = np.asarray(t.stitches[0].entry), np.asarray(t.stitches[0].exit)
    assert abs(n @ (f - np.asarray(t.tissue.point))) < 1e-12
    assert np.linalg.norm(f - g) == pytest.approx(0.018)


def test_stitch_rotation_turns_the_wound_about_its_midpoint() -> None:
    """A 90 deg stitch rotation turns the y-directed wound to x, keeping its midpoint and length."""
    t = variant({"stitch_rotation_deg": 90.0})
    f, g = np.asarray(t.stitches[0].entry), np.asarray(t.stitches[0].exit)
    assert np.allclose((f + g) / 2, [0.75, 0.0, 0.05])
    assert np.allclose(f - g, [-0.018, 0.0, 0.0], atol=1e-12)


def test_offsets_radius_and_plant_values_are_applied() -> None:
    """Trocar and stitch offsets add to the base; radius and plant values replace it."""
    t = variant({"trocar_dz_m": 0.01, "stitch_dx_m": 0.002, "needle_radius_m": 0.012, "plant_mass_scale": 1.2})
    assert t.trocar == pytest.approx((0.67, 0.0, 0.16))
    assert t.stitches[0].entry == pytest.approx((0.752, 0.009, 0.05))
    assert t.needle.radius == 0.012
    assert t.sim.plant.mass_scale == 1.2


def test_expansion_drops_the_sweep_from_variants() -> None:
    """Variant mappings are plain tasks: no sweep section left in them."""
    base = Task.model_validate(BASE)
    variants = expand_sweep(BASE, base, sweep_of(parameters={"needle_radius_m": [0.012, 0.013]}))
    assert [v.index for v in variants] == [0, 1]
    assert all("sweep" not in v.data for v in variants)


def test_variant_names_stay_valid_task_names() -> None:
    """Variant names are padded to the sweep size and fit the 64-character name pattern."""
    assert variant_name("base", 7, 120) == "base-007"
    long = variant_name("n" * 64, 3, 10)
    assert len(long) == 64 and long.endswith("-3")
    Task.model_validate({**BASE, "name": long})


def test_sweep_batch_gives_value_columns_error_rows_and_a_png(tmp_path: Path) -> None:
    """A swept batch: one row per variant with the swept values, impossible ones as failed rows, a PNG."""
    data = {**BASE, "sweep": {"parameters": {"needle_radius_m": [0.008, 0.0127],
                                             "trocar_dy_m": [0.0, 0.005]}}}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["batch", str(tmp_path / "s.yaml"), "--command", "plan", "--no-figures",
                                      "--workers", "2", "--out", str(out)])
    assert result.exit_code == 1, result.output
    with (out / "summary.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["run"] for r in rows] == ["base-0", "base-1", "base-2", "base-3"]
    # Grid order follows the documented application order: trocar before needle radius.
    assert [r["trocar_dy_m"] for r in rows] == ["0.0", "0.0", "0.005", "0.005"]
    assert [r["needle_radius_m"] for r in rows] == ["0.008", "0.0127", "0.008", "0.0127"]
    assert [r["status"] for r in rows] == ["failed", "passed", "failed", "passed"]
    assert [r["category"] for r in rows] == ["geometry", "", "geometry", ""]
    assert "variant 0" in rows[0]["message"] and "needle diameter" in rows[0]["message"]
    png = out / "sweep-base.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "summary.md").read_text(encoding="utf-8").splitlines()
    assert "| run | trocar_dy_m | needle_radius_m | status |" in md[5]
    assert md[7].startswith("| base-0 | 0 | 0.008 | failed | geometry |") and "![sweep](sweep-base.png)" in md


def test_plant_mismatch_sweep_runs_under_sim(tmp_path: Path) -> None:
    """A plant mass sweep under `sim` changes the tracking errors; real-time factors stay out of summary.csv."""
    pytest.importorskip("suturecli.workflows.sim_job", reason="suture sim is not in this checkout")
    data = {**BASE, "sim": {"rate_hz": 250, "settle_s": 0.1, "acceptance": {"tip_error_m": 1e-3, "rcm_error_m": 1e-3}},
            "sweep": {"parameters": {"plant_mass_scale": [1.0, 1.5]}}}
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["batch", str(tmp_path / "p.yaml"), "--no-figures", "--workers", "2",
                                      "--out", str(out)])
    assert result.exit_code == 0, result.output
    with (out / "summary.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["plant_mass_scale"] for r in rows] == ["1.0", "1.5"]
    assert rows[0]["tip_error_rms_m"] != rows[1]["tip_error_rms_m"]
    assert "realtime_factor" not in rows[0] and "wall_time_s" not in rows[0]
    assert (out / "base-1" / "sim.csv").is_file()
    assert "realtime_factor" in (out / "timings.csv").read_text(encoding="utf-8").splitlines()[0]


def test_the_example_sweep_expands_to_its_grid():
    """examples/sweep-needle-tilt.yaml is a valid task whose sweep gives 3 x 4 = 12 variants."""
    from pathlib import Path

    from suturecli.batch.sweep import sweep_values
    from suturecli.spec.task_file import load_task

    path = Path(__file__).resolve().parents[1] / "examples" / "sweep-needle-tilt.yaml"
    sweep = load_task(path).task.sweep
    assert sweep is not None
    values = sweep_values(sweep)
    assert len(values) == 12
    assert sorted({v["tissue_tilt_y_deg"] for v in values}) == [-30.0, -10.0, 10.0, 30.0]


def _batch(tmp_path: Path, data: dict[str, Any], *extra: str) -> tuple[Any, Path]:
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["batch", str(tmp_path / "s.yaml"), "--command", "plan", "--no-figures",
                                      "--workers", "2", "--out", str(out), "--junit", str(out / "junit.xml"),
                                      *extra])
    return result, out


def test_one_parameter_sweep_with_an_impossible_variant_keeps_its_reports_and_each_variant_task(tmp_path: Path):
    """One swept value, one variant passing and one impossible (issue 21: a TypeError in the sweep plot): exit 1
    as an ordinary failure, summary.md, junit.xml and the PNG written; every variant folder keeps task.yaml, and
    `suture plan` on it reproduces the variant's plan.csv byte for byte."""
    result, out = _batch(tmp_path, {**BASE, "sweep": {"parameters": {"needle_radius_m": [0.0127, 0.005]}}})
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert (out / "summary.md").is_file() and (out / "junit.xml").is_file()
    assert (out / "sweep-base.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "![sweep](sweep-base.png)" in (out / "summary.md").read_text(encoding="utf-8")
    for run in ("base-0", "base-1"):
        assert (out / run / "task.yaml").is_file() and (out / run / "robot").is_dir()
    again = CliRunner().invoke(app, ["plan", str(out / "base-0" / "task.yaml"), "--out", str(tmp_path / "again")])
    assert again.exit_code == 0, again.output
    assert (tmp_path / "again" / "plan.csv").read_bytes() == (out / "base-0" / "plan.csv").read_bytes()


def test_a_sweep_whose_every_variant_fails_still_writes_its_reports(tmp_path: Path):
    """Every variant impossible (issue 21: KeyError 'tip_error_max_m'): exit 1, no traceback, the reports written."""
    result, out = _batch(tmp_path, {**BASE, "sweep": {"parameters": {"needle_radius_m": [0.005, 0.004]}}})
    assert result.exit_code == 1, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    rows = list(csv.DictReader((out / "summary.csv").open(newline="")))
    assert [r["category"] for r in rows] == ["geometry", "geometry"]
    assert (out / "summary.md").is_file() and (out / "junit.xml").read_text(encoding="utf-8").count("<failure") == 2
    assert (out / "sweep-base.png").is_file()


def test_sweep_values_in_the_wrong_unit_are_refused_naming_the_key(tmp_path: Path):
    """needle_radius_m: [6, 8, 10] (millimetres) exits 2 at `suture check`, naming the key and the likely unit."""
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({**BASE, "sweep": {"parameters": {"needle_radius_m": [6, 8, 10]}}}),
                                     encoding="utf-8")
    result = CliRunner().invoke(app, ["check", str(tmp_path / "s.yaml")])
    assert result.exit_code == 2
    assert ("sweep.parameters.needle_radius_m: 6 read in metres is 6000 mm; millimetres? 0.006"
            in " ".join(result.output.split()))
