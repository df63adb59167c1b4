"""Result files are written to a temporary name and renamed: a reader never sees half a file, and a full disk
is one line (exit 1; exit 3 for a run) that keeps what was written (issue 20 item 3)."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.errors import OutputError
from suturecli.files import atomic
from suturecli.files.atomic import atomic_path, write_text_atomic
from suturecli.files.writers import write_csv, write_summary
from suturecli.spec.resources import default_task_path

runner = CliRunner()
ENOSPC = OSError(errno.ENOSPC, "No space left on device")


def _fail_on(monkeypatch, name: str) -> None:
    """The disk fills up while `name` is written (its data cannot reach the disk)."""
    real = atomic._sync

    def sync(path: Path) -> None:
        if path.name.startswith(f".{Path(name).stem}.") and path.name.endswith(Path(name).suffix):
            raise ENOSPC
        real(path)

    monkeypatch.setattr(atomic, "_sync", sync)


def test_the_final_name_holds_the_old_file_until_the_new_one_is_complete(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("old\n", encoding="utf-8")
    with atomic_path(path) as tmp:
        tmp.write_text("new, half", encoding="utf-8")
        assert path.read_text(encoding="utf-8") == "old\n" and tmp.parent == path.parent
    assert path.read_text(encoding="utf-8") == "new, half"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_a_failed_write_keeps_the_earlier_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "plan.csv"
    path.write_text("t_s\n1\n", encoding="utf-8")
    _fail_on(monkeypatch, "plan.csv")
    with pytest.raises(OutputError, match=r"plan\.csv: cannot write \(No space left on device\)") as info:
        write_csv(path, ["t_s"], [np.arange(3.0)])
    assert info.value.exit_code == 1 and len(info.value.lines()) == 1
    assert path.read_text(encoding="utf-8") == "t_s\n1\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.csv"]


def test_an_exception_inside_the_block_leaves_the_file_untouched(tmp_path):
    path = tmp_path / "a.txt"
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half", encoding="utf-8")
        raise RuntimeError
    assert not any(tmp_path.iterdir())


def test_chunked_csv_is_np_savetxt_byte_for_byte(tmp_path, monkeypatch):
    """write_csv formats CSV_CHUNK_ROWS rows at a time; the bytes are those np.savetxt writes in one piece."""
    monkeypatch.setattr("suturecli.files.writers.CSV_CHUNK_ROWS", 7)
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-9, 9, size=(50, 3)), rng.integers(0, 2, 50).astype(bool)
    write_csv(tmp_path / "x.csv", ["a1", "a2", "a3", "b", "s"], [a, b], [[f"p{k % 3}" for k in range(50)]])
    ref = tmp_path / "ref.csv"
    np.savetxt(ref, np.column_stack([a, b.astype(float)]), delimiter=",", fmt="%.12g", header="a1,a2,a3,b,s",
               comments="")
    lines = ref.read_text().splitlines()
    expected = [lines[0]] + [f"{r},p{k % 3}" for k, r in enumerate(lines[1:])]
    assert (tmp_path / "x.csv").read_text() == "\n".join(expected) + "\n"


@pytest.mark.parametrize("failing, kept", [("summary.json", {"plan.csv"}), ("plan.csv", set())])
def test_plan_on_a_full_disk_is_one_line_exit_1_and_keeps_what_was_written(tmp_path, monkeypatch, failing, kept):
    _fail_on(monkeypatch, failing)
    result = runner.invoke(app, ["plan", str(default_task_path()), "--out", str(tmp_path), "--no-figures"])
    lines = result.stderr.strip().splitlines() if result.stderr else result.output.strip().splitlines()
    assert result.exit_code == 1, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    err = [line for line in lines if line.startswith("error:")]
    assert len(err) == 1 and f"{failing}: cannot write (No space left on device)" in err[0]
    assert {p.name for p in tmp_path.iterdir()} == kept


def test_a_figure_on_a_full_disk_is_one_line_and_the_files_before_it_stay(tmp_path, monkeypatch):
    """joints.png cannot be written (in the forked figure process or here): exit 1, one line, csv and json kept."""
    _fail_on(monkeypatch, "joints.png")
    result = runner.invoke(app, ["plan", str(default_task_path()), "--out", str(tmp_path)])
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    err = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert len(err) == 1 and "joints.png: cannot write (No space left on device)" in err[0]
    names = {p.name for p in tmp_path.iterdir()}
    assert {"plan.csv", "summary.json"} <= names and "joints.png" not in names
    assert not [n for n in names if n.startswith(".")]  # no temporary file left behind
    json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))  # whole


def test_calibration_write_back_on_a_full_disk_keeps_the_task_file(tmp_path, monkeypatch):
    from suturecli.calibration.procedures import write_trocar

    task = tmp_path / "task.yaml"
    shutil.copy(default_task_path(), task)
    before = task.read_bytes()
    _fail_on(monkeypatch, "task.yaml")
    with pytest.raises(OutputError, match=r"task\.yaml: cannot write \(No space left on device\)"):
        write_trocar(task, [0.7, 0.0, 0.171])
    assert task.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["task.yaml"]


def test_summary_json_is_whole_or_absent(tmp_path, monkeypatch):
    _fail_on(monkeypatch, "summary.json")
    with pytest.raises(OutputError):
        write_summary(tmp_path / "summary.json", {"ok": True})
    assert not any(tmp_path.iterdir())
    monkeypatch.undo()
    write_text_atomic(tmp_path / "summary.json", "{}\n")
    write_summary(tmp_path / "summary.json", {"ok": True})
    assert json.loads((tmp_path / "summary.json").read_text(encoding="utf-8")) == {"ok": True}


@pytest.fixture()
def small_disk(tmp_path):
    """A 256 KiB tmpfs (root only: skipped where mount is not permitted)."""
    mnt = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], check=False,
                          capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_plan_onto_a_full_tmpfs(small_disk):
    """A real full disk: plan.csv does not fit in 256 KiB; one line, exit 1, no half file, nothing left over."""
    out = small_disk / "plan"
    exe = str(Path(sys.executable).with_name("suture"))
    done = subprocess.run([exe, "plan", str(default_task_path()), "--out", str(out), "--no-figures"],
                          check=False, capture_output=True, text=True, env={**os.environ})
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "plan.csv: cannot write (No space left on device)" in lines[0], done.stderr
    assert list(out.iterdir()) == []
