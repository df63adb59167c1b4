"""Fixtures of the hardware tests: an emulator on 127.0.0.1 and a port nobody listens on."""

from __future__ import annotations

import socket

import pytest


@pytest.fixture()
def emulator(robot):
    """A running Emulator on 127.0.0.1 with free ports, stopped after the test."""
    from suturecli.hardware.emulator import Emulator

    emu = Emulator(robot, speed=1.0)
    emu.start()
    try:
        yield emu
    finally:
        emu.stop()


@pytest.fixture()
def closed_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (bound, then closed)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
