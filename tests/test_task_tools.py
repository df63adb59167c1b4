"""Bundled tasks by name (`suture tasks`, `suture init`, any command's TASK) in a checkout and as installed."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.spec.resources import bundled_tasks

runner = CliRunner()
REPO = Path(__file__).resolve().parents[1]


def test_tasks_lists_every_bundled_task_with_its_description():
    """`suture tasks` prints one line per bundled task: name, throws, description."""
    result = runner.invoke(app, ["tasks"])
    assert result.exit_code == 0
    for path in bundled_tasks():
        line = next(line for line in result.stdout.splitlines() if line.startswith(path.stem + " "))
        assert yaml.safe_load(path.read_text())["description"] in line


def test_init_writes_a_commented_task_that_check_accepts(tmp_path, monkeypatch):
    """`suture init NAME --from three-throw` writes NAME.yaml, named NAME, commented, and it checks."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["init", "my-task", "--from", "three-throw"])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "my-task.yaml").read_text()
    assert text.startswith("# my-task: a suturecli task") and "Required keys" in text
    assert yaml.safe_load(text)["name"] == "my-task" and len(yaml.safe_load(text)["stitches"]) == 3
    check = runner.invoke(app, ["check", "my-task.yaml"])
    assert check.exit_code == 0 and "feasible" in check.stdout


def test_init_never_overwrites_without_force(tmp_path, monkeypatch):
    """A second init of the same name exits 2; --force replaces it."""
    monkeypatch.chdir(tmp_path)
    assert runner.invoke(app, ["init", "t"]).exit_code == 0
    again = runner.invoke(app, ["init", "t"])
    assert again.exit_code == 2 and "exists" in again.stderr
    assert runner.invoke(app, ["init", "t", "--force", "--from", "tilted-tissue"]).exit_code == 0


def test_init_from_an_unknown_task_lists_the_bundled_ones(tmp_path, monkeypatch):
    """--from a name that is not bundled exits 2 naming the ones there are."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["init", "t", "--from", "four-throw"])
    assert result.exit_code == 2 and "bundled: single-stitch, three-throw" in result.stderr


def test_a_bundled_name_works_from_any_folder(tmp_path, monkeypatch):
    """`suture plan three-throw` in an empty folder plans the bundled task into ./suture-out/three-throw/plan/."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["plan", "three-throw", "--no-figures"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "suture-out" / "three-throw" / "plan" / "plan.csv").is_file()


def test_a_local_file_wins_over_a_bundled_name(tmp_path, monkeypatch):
    """A file called like a bundled task in the current folder is the one used."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "three-throw").write_text("nonsense: [\n")
    result = runner.invoke(app, ["check", "three-throw"])
    assert result.exit_code == 2 and "unparsable YAML" in result.stderr


def _installed_layout(root: Path) -> Path:
    """The package as a wheel installs it (robots/ and tasks/ inside suturecli/), without the checkout."""
    site = root / "site"
    shutil.copytree(REPO / "suturecli", site / "suturecli", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(REPO / "robots", site / "suturecli" / "robots")
    shutil.copytree(REPO / "tasks", site / "suturecli" / "tasks")
    return site


def test_bundled_names_resolve_in_an_installed_package(tmp_path):
    """With the installed layout and no checkout, `plan three-throw` and `tasks` work from another folder."""
    site = _installed_layout(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run([sys.executable, "-c", "import suturecli.spec.resources as r; print(r.tasks_dir())"],
                           cwd=work, env=env, capture_output=True, text=True, check=True)
    assert Path(where.stdout.strip()) == site / "suturecli" / "tasks"
    listed = subprocess.run([sys.executable, "-m", "suturecli", "tasks"], cwd=work, env=env, capture_output=True,
                            text=True, check=False)
    assert listed.returncode == 0 and "three-throw" in listed.stdout
    planned = subprocess.run([sys.executable, "-m", "suturecli", "plan", "three-throw", "--no-figures"], cwd=work,
                             env=env, capture_output=True, text=True, check=False, timeout=300)
    assert planned.returncode == 0, planned.stderr
    assert (work / "suture-out" / "three-throw" / "plan" / "summary.json").is_file()
