"""Fixtures of the hardware tests: emulators on 127.0.0.1 and a port nobody listens on."""

from __future__ import annotations

import socket

import pytest


def _serve(robot, **kw):
    """A running Emulator on 127.0.0.1 with free ports and the data timeout off, stopped after the test."""
    from suturecli.emulator.server import Emulator

    emu = Emulator(robot, speed=1.0, listen_data_timeout_s=0.0, **kw)
    emu.start()
    try:
        yield emu
    finally:
        emu.stop()


@pytest.fixture()
def emulator(robot):
    """A running Emulator (servo arm) on 127.0.0.1 with free ports, stopped after the test.

    Its listen-node data timeout is off: these tests pause between packets far longer than a client
    that keeps the node alive would; the timeout has its own tests.
    """
    yield from _serve(robot)


@pytest.fixture()
def ideal_emulator(robot):
    """Like `emulator`, with the ideal arm: joints exactly as commanded, stops at once."""
    yield from _serve(robot, arm="ideal")


@pytest.fixture()
def closed_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (bound, then closed)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def fast_task_path(tmp_path_factory, default_task_path):
    """The default task for a FAST x emulator: run.lookahead_s scaled by FAST (the emulator's timeouts on link
    silence are wall-clock time, so the robot file stays as it is)."""
    import yaml
    from emulator_helpers import FAST

    from suturecli.spec.task import Run

    folder = tmp_path_factory.mktemp("fast")
    data = yaml.safe_load(default_task_path.read_text())
    data.setdefault("run", {})["lookahead_s"] = Run().lookahead_s * FAST
    path = folder / "single-stitch.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="session")
def fast_plan(fast_task_path):
    """The plan of fast_task_path (the default task's plan, with the scaled look-ahead)."""
    from suturecli.planning.planner import plan_task
    from suturecli.spec.task_file import load_task

    return plan_task(load_task(fast_task_path))
