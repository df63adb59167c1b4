"""Mutated task files fed to `suture check`: exit 0, 1 or 2, never a traceback, at most 20 lines (issue 20 item 4).

The mutations are those of a file edited by hand, cut short or damaged on the way: lines deleted, repeated,
swapped or re-indented, bytes flipped, inserted or cut, values replaced by hostile ones (NaN, 1e308,
a tag, deep nesting, an alias bomb). Hypothesis runs FUZZ_CASES in-process through typer's CliRunner
with --validate-only (planning a valid mutant adds seconds and no parsing path); a few cases run as
`suture check` subprocesses, planning included.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.spec.resources import default_task_path

FUZZ_CASES = 400
runner = CliRunner()
BASE = default_task_path().read_bytes()
HOSTILE = [b"nan", b".nan", b"1e308", b"-1e308", b"!!python/object:os.system x", b"!foo 1", b"&a [*a]",
           b"[" * 200 + b"]" * 200, b"{a: {b: {c: {d: {e: {f: {g: {h: {i: 1}}}}}}}}}", b"~", b"''", b"[]",
           b"{}", b"-0.0", b"0x10", b"1_000", b"yes", b"\"\\u0000\"", b"*undefined", b"|\n  text", b"\xff\xfe"]


@st.composite
def mutated(draw) -> bytes:
    lines = BASE.split(b"\n")
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "repeat", "swap", "indent", "hostile", "flip", "insert", "cut"]))
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "delete" and len(lines) > 1:
            del lines[i]
        elif kind == "repeat":  # a key given twice, or a list item repeated
            lines.insert(draw(st.integers(0, len(lines))), lines[i])
        elif kind == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "indent":
            lines[i] = b" " * draw(st.integers(0, 6)) + lines[i].lstrip(b" ")
        elif kind == "hostile" and b":" in lines[i]:
            key = lines[i].split(b":", 1)[0]
            lines[i] = key + b": " + draw(st.sampled_from(HOSTILE))
        else:
            text = b"\n".join(lines)
            k = draw(st.integers(0, max(0, len(text) - 1)))
            if kind == "flip" and text:
                text = text[:k] + bytes([text[k] ^ (1 << draw(st.integers(0, 7)))]) + text[k + 1:]
            elif kind == "insert":
                text = text[:k] + draw(st.binary(min_size=1, max_size=8)) + text[k:]
            elif kind == "cut":
                text = text[:k]
            lines = text.split(b"\n")
    return b"\n".join(lines)


def _assert_clean(code: int, output: str, exception: BaseException | None = None) -> None:
    assert code in (0, 1, 2), (code, output)
    assert exception is None or isinstance(exception, SystemExit), repr(exception)
    assert "Traceback" not in output
    assert len(output.strip().splitlines()) <= 20, output


@settings(max_examples=FUZZ_CASES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                        HealthCheck.too_slow])
@given(data=mutated())
def test_mutated_task_files_exit_0_1_or_2_in_at_most_20_lines(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("fuzz") / "task.yaml"
    path.write_bytes(data)
    result = runner.invoke(app, ["check", str(path), "--validate-only"])
    _assert_clean(result.exit_code, result.output, result.exception)


SUBPROCESS_CASES = {
    "second trocar": BASE + b"\ntrocar: [0.7, 0.0, 0.2]\n",
    "5000 deep": BASE + b"\nextra: " + b"[" * 5000 + b"]" * 5000 + b"\n",
    "python tag": BASE.replace(b"name:", b"name: !!python/object/apply:os.system ['true']\nx:", 1),
    "cut in half": BASE[: len(BASE) // 2],
    "valid, planned": BASE,
}


@pytest.mark.parametrize("name", list(SUBPROCESS_CASES))
def test_suture_check_subprocess_on_hostile_files(tmp_path, name):
    path = tmp_path / "task.yaml"
    path.write_bytes(SUBPROCESS_CASES[name])
    exe = Path(sys.executable).with_name("suture")
    done = subprocess.run([str(exe), "check", str(path)], check=False, capture_output=True, text=True,
                          timeout=300)
    _assert_clean(done.returncode, done.stdout + done.stderr)
    assert (done.returncode == 0) == (name == "valid, planned"), done.stderr
