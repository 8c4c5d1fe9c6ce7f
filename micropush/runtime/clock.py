"""Pacing: whether virtual time may run faster than the wall clock."""

from __future__ import annotations

import time


class WallPacer:
    """Sleeps so that virtual time runs no faster than the wall clock (``pacing: wall``)."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def wait_until(self, virtual_s: float) -> None:
        """Block until ``virtual_s`` seconds of wall time have passed since construction."""
        ahead = virtual_s - (time.monotonic() - self._t0)
        if ahead > 0:
            time.sleep(ahead)
