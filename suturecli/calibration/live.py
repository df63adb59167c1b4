"""Recording calibration samples from a live robot, one per Enter, with a running estimate.

The loop is free of terminal and network code: it gets a `read` function (one sample from the robot),
an `estimate` function (text of the running result) and line-based input/output, so it is tested with
a list of lines and an emulator.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from ..errors import SutureError

HELP = "Enter: record; u: undo the last record; q (or end of input): finish"


def record_samples(
    read: Callable[[], np.ndarray],
    estimate: Callable[[np.ndarray], str],
    ask: Callable[[str], str | None],
    say: Callable[[str], None],
    what: str = "pose",
    commands: Mapping[str, Callable[[], str]] | None = None,
) -> np.ndarray:
    """Samples (n, k) recorded on each empty line until `q` or end of input (ask returns None).

    `commands` adds named actions (e.g. servo jogs), each returning a line to show.
    """
    rows: list[np.ndarray] = []
    commands = commands or {}
    say(HELP + (f"; {', '.join(commands)}: move" if commands else ""))
    while True:
        line = ask(f"{what} {len(rows) + 1}> ")
        if line is None:
            break
        cmd = line.strip().lower()
        if cmd in ("q", "quit", "done"):
            break
        if cmd == "u":
            if rows:
                rows.pop()
                say(f"removed {what} {len(rows) + 1}; {len(rows)} kept")
            continue
        if cmd in commands:
            say(commands[cmd]())
            continue
        if cmd:
            say(f"unknown command {cmd!r}; {HELP}")
            continue
        rows.append(np.asarray(read(), dtype=float))
        say(f"{what} {len(rows)} recorded: {estimate(np.array(rows))}")
    return np.array(rows)


def running_estimate(fit_text: Callable[[np.ndarray], str]) -> Callable[[np.ndarray], str]:
    """Wrap a fit so a set that is still too small shows why instead of failing the session."""

    def estimate(samples: np.ndarray) -> str:
        try:
            return fit_text(samples)
        except SutureError as exc:
            return f"no estimate yet ({exc})"
        except np.linalg.LinAlgError:
            return "no estimate yet (the samples do not fix it)"

    return estimate
