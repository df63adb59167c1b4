"""`suture emulate`: a loopback TM5-700 + EndoWrist servo emulator, served until SIGINT/SIGTERM."""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Annotated, Any

import typer

from .common import handle_errors


@handle_errors
def emulate(
    host: Annotated[str, typer.Option("--host", help="Address to listen on.")] = "127.0.0.1",
    tm_port: Annotated[int, typer.Option("--tm-port", help="Listen-node port (0 = any free port).")] = 5890,
    modbus_port: Annotated[int, typer.Option("--modbus-port", help="TM Modbus TCP port.")] = 1502,
    servo_port: Annotated[int, typer.Option("--servo-port", help="Servo Modbus TCP port.")] = 1503,
    record: Annotated[Path | None, typer.Option("--record", help="Write the joints the arm reached: CSV t_s,q1..q8 in rad.")] = None,
    fault: Annotated[
        list[str] | None,
        typer.Option("--fault", help="KIND@SECONDS of emulated time after the first motion starts (repeatable); KIND: estop, drop, stall, servo, garble, or stick:J (joint J 1..8 stops following, feedback stays live; stick:J@S:D lets go after D seconds)."),
    ] = None,
    quirk: Annotated[
        list[str] | None,
        typer.Option("--quirk", metavar="NAME[:VALUE]", help="A controller behaviour the TM documentation leaves open (repeatable): status-no-keepalive, stop0-current-packet, no-tag-push, stale-tags, slow-stop-reply:S, packet-join:N, status-block-refused, data-timeout:S, exit-keeps-motion (README \"Emulator quirks\")."),
    ] = None,
    speed: Annotated[float, typer.Option("--speed", help="Emulated time per wall-clock time, 0.25..10. The timeouts on link silence (the listen node's data timeout, the drives' command watchdog) stay in wall-clock time: a client keeps the same packet rate at any speed.")] = 1.0,
    arm: Annotated[
        str,
        typer.Option("--arm", metavar="servo|ideal", help="servo: joints and discs follow through their position loops (robot file `response`); ideal: exactly as commanded, stops at once."),
    ] = "servo",
    robot: Annotated[str, typer.Option("--robot", help="Robot name or robot YAML.")] = "tm5-700-lnd",
) -> None:
    """Serve a loopback TM5-700 and servo emulator (127.0.0.1 by default) until Ctrl-C.

    A port already in use exits 2 naming the option.

    Example: suture emulate --record rec.csv --fault stick:2@3 --quirk no-tag-push
    """
    import math

    from ..emulator.server import Emulator, parse_fault, parse_quirks
    from ..errors import TaskError

    for option, port in (("--tm-port", tm_port), ("--modbus-port", modbus_port), ("--servo-port", servo_port)):
        if not 0 <= port <= 65535:
            raise TaskError(f"{option}: {port} is not a TCP port (0..65535; 0 = any free port)")
    if not (math.isfinite(speed) and 0.25 <= speed <= 10.0):
        raise TaskError(f"--speed: {speed:g} must be in 0.25..10 (emulated time per wall-clock time)")
    faults = tuple(parse_fault(f) for f in (fault or []))
    quirks = parse_quirks(quirk or [])
    emu = Emulator(robot, host=host, tm_port=tm_port, modbus_port=modbus_port, servo_port=servo_port,
                   speed=speed, record=record, faults=faults, arm=arm, quirks=quirks)
    done = threading.Event()

    def _stop(signum: int, frame: Any) -> None:
        done.set()

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        emu.start()
        typer.echo(
            f"emulating {emu.robot.name} on {host}: listen node :{emu.tm_port}, Modbus :{emu.modbus_port}, "
            f"servos :{emu.servo_port} (speed {speed:g}x, {arm} arm, listen data timeout "
            f"{emu.data_timeout_s:g} s wall clock; quirks: {', '.join(quirks.names) or 'none'}); Ctrl-C to stop"
        )
        while not done.wait(0.2):
            pass
    finally:
        emu.stop()
        for s, h in old.items():
            signal.signal(s, h)
    typer.echo("emulator stopped")
