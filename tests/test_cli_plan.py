"""`suture plan` end to end: files, columns, summary keys, figures, exit codes; help on every command."""

from __future__ import annotations

import csv
import json

import numpy as np
import yaml
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.spec.resources import default_task_path

runner = CliRunner()

SUMMARY_KEYS = {
    "tip_error_max_m", "tip_error_rms_m", "rcm_error_max_m", "rcm_error_rms_m", "entry_error_m", "exit_error_m",
    "bite_depth_m", "bite_depth_planned_m", "compensation_iterations_max", "joint_limit_margin_min_rad",
    "stitches", "ok", "body_wall_error_max_m", "insertion_depth_max_m",
}


def test_plan_writes_csv_summary_and_figures(tmp_path):
    """plan writes plan.csv (t_s,q1..q8 then tip, errors, in_body, phase), summary.json with the fixed keys, PNGs."""
    out = tmp_path / "out"
    result = runner.invoke(app, ["plan", str(default_task_path()), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "tip error max" in result.stdout
    with (out / "plan.csv").open() as fh:
        header = next(csv.reader(fh))
    assert header[:9] == ["t_s", "q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8"]
    assert header[9:] == ["tip_x_m", "tip_y_m", "tip_z_m", "tip_error_m", "rcm_error_m", "in_body", "phase"]
    data = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1, usecols=range(len(header) - 1))
    phase = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1, usecols=len(header) - 1, dtype=str)
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["ok"] is True and summary["stitches"] == 1
    np.testing.assert_allclose(data[:, 12].max(), summary["tip_error_max_m"], rtol=1e-11)
    inside = data[:, 14] == 1.0
    np.testing.assert_allclose(data[inside, 13].max(), summary["rcm_error_max_m"], rtol=1e-11)
    assert phase[0] == phase[-1] == "dock" and not inside[0] and not inside[-1]
    assert list(dict.fromkeys(phase[1:-1])) == ["insert", "suture", "retract"]
    for name in ("scene.png", "errors.png", "joints.png", "compensation.png"):
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_plan_outside_acceptance_exits_1_and_keeps_the_output(tmp_path):
    """An acceptance limit below what the plan reaches exits 1, still writing plan.csv and summary.json."""
    data = yaml.safe_load(default_task_path().read_text())
    data["acceptance"] = {"tip_error_m": 1e-15}
    path = tmp_path / "strict.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    result = runner.invoke(app, ["plan", str(path), "--out", str(out), "--no-figures"])
    assert result.exit_code == 1
    assert "tip error" in result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] is False and summary["failures"]
    assert (out / "plan.csv").stat().st_size > 0


def test_default_output_folder_is_named_after_the_task_and_command(tmp_path, monkeypatch):
    """Without --out the plan goes to ./suture-out/<task name>/plan/."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["plan", str(default_task_path()), "--no-figures"])
    assert result.exit_code == 0
    assert (tmp_path / "suture-out" / "single-stitch" / "plan" / "summary.json").is_file()


def test_every_command_has_help_with_an_example():
    """Each registered command prints help text containing an example invocation."""
    import typer.main

    group = typer.main.get_command(app)
    assert {"plan", "check", "schema"} <= set(group.commands)
    for name, cmd in group.commands.items():
        result = runner.invoke(app, [name, "--help"])
        assert result.exit_code == 0, name
        assert cmd.help and "suture" in result.stdout, name


def test_version_flag():
    """`suture --version` prints the package version."""
    from suturecli import __version__

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and __version__ in result.stdout
