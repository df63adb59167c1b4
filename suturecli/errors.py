"""One exception root for suturecli; each class carries the CLI exit code (DESIGN.md "Conventions")."""

from __future__ import annotations

EXIT_OK = 0
EXIT_LIMITS = 1
EXIT_BAD_INPUT = 2
EXIT_HARDWARE = 3


class SutureError(Exception):
    """Base of every expected failure; the CLI prints its message on one line."""

    exit_code: int = EXIT_LIMITS


class TaskError(SutureError):
    """A malformed or physically impossible task, robot file or option (exit 2)."""

    exit_code = EXIT_BAD_INPUT


class InfeasibleError(TaskError):
    """A valid task the robot cannot perform: out of reach, beyond a joint or speed limit (exit 2)."""


class LimitsExceeded(SutureError):
    """The command ran, but its results are outside the task's acceptance limits (exit 1)."""

    exit_code = EXIT_LIMITS


class DivergenceError(SutureError):
    """A simulation that blew up (NaN, a joint leaving its limits); output so far is kept (exit 1)."""

    exit_code = EXIT_LIMITS


class HardwareError(SutureError):
    """A robot, servo or network failure, or a safety stop (exit 3)."""

    exit_code = EXIT_HARDWARE
