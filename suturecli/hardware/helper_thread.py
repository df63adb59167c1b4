"""A run's helper threads (the listen keeper, the wrist feed): a daemon thread that runs until it is closed."""

from __future__ import annotations

import threading


class HelperThread:
    """A daemon thread running `_run` (which returns once `_stop` is set); `close` waits for it."""

    def __init__(self, name: str) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def _run(self) -> None:
        raise NotImplementedError

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        """Stop the thread; once this returns it does nothing more."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
