"""Stopping a run cleanly: Ctrl-C and SIGTERM become a flag the loop checks at step boundaries."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


class StopRequested:
    """Turns the first SIGINT/SIGTERM into a flag the loop checks at step boundaries."""

    def __init__(self) -> None:
        self.flag = False

    @contextmanager
    def installed(self) -> Iterator[None]:
        def handler(signum: int, frame: Any) -> None:
            if self.flag:  # second signal: stop now
                raise KeyboardInterrupt
            self.flag = True

        stop_signals = (signal.SIGINT, signal.SIGTERM)
        previous = {s: signal.signal(s, handler) for s in stop_signals}
        # A launcher may hand us these signals blocked (Ray's workers block them in the mask a
        # subprocess inherits); unblock them, or Ctrl-C and `dcct sweep`'s stop would never arrive.
        previous_mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, stop_signals)
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous_mask)
            for s, h in previous.items():
                signal.signal(s, h)
