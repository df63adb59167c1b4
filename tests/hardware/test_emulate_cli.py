"""`suture emulate` options of the realistic emulator: --arm, the stick fault, serving a TM client."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from suturecli.cli import app
from suturecli.model.robot import load_robot

runner = CliRunner()


def _one_error_line(result) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    return lines[0]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--arm", "floppy"], "--arm: 'floppy' must be one of ideal, servo"),
        (["--fault", "stick:9@1"], "joint '9' in 'stick:9@1' must be a joint number 1..8"),
        (["--fault", "stick@1"], "joint '' in 'stick@1' must be a joint number 1..8"),
    ],
    ids=["bad-arm", "stick-joint-9", "stick-without-joint"],
)
def test_bad_arm_or_stick_is_one_line_exit_2(args, needle):
    """A bad --arm or stick joint exits 2 with one line naming it."""
    result = runner.invoke(app, ["emulate", "--tm-port", "0", "--modbus-port", "0", "--servo-port", "0", *args])
    assert result.exit_code == 2 and needle in _one_error_line(result)


@pytest.mark.parametrize("arm", ["servo", "ideal"])
def test_emulate_serves_a_tm_client_that_asks(tmp_path, arm):
    """suture emulate --arm X prints its ports and arm, answers a TMSTA 00 sent first thing, exits 0 on SIGINT."""
    exe = str(Path(sys.executable).with_name("suture"))
    proc = subprocess.Popen(
        [exe, "emulate", "--tm-port", "0", "--modbus-port", "0", "--servo-port", "0", "--arm", arm,
         "--fault", "stick:2@5", "--record", str(tmp_path / "rec.csv")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        line = proc.stdout.readline()
        timeout = load_robot("tm5-700-lnd").config.tm.listen_data_timeout_s
        assert f"{arm} arm, listen data timeout {timeout:g} s" in line
        port = int(line.split("listen node :")[1].split(",")[0])
        with socket.create_connection(("127.0.0.1", port), timeout=2) as s:
            s.sendall(b"$TMSTA,2,00,*41\r\n")
            assert s.recv(100).startswith(b"$TMSTA,15,00,true,Listen1,*")  # the answer, no greeting first
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and err == "" and "emulator stopped" in out


def test_emulate_help_names_arm_and_stick():
    """The help text documents --arm and the stick fault, with an example."""
    result = runner.invoke(app, ["emulate", "--help"])
    assert result.exit_code == 0
    text = " ".join(result.stdout.split())
    assert "--arm" in text and "stick:J" in text and "Example: suture emulate" in text
