"""Clocks: virtual time for the simulator, the monotonic clock for hardware."""

from __future__ import annotations

import time


class VirtualClock:
    """Time (s) that advances only when the runtime steps the simulated rig."""

    def __init__(self, sample_rate_Hz: float) -> None:
        self.dt = 1.0 / sample_rate_Hz
        self.samples = 0

    def advance(self, n: int) -> None:
        self.samples += n

    def now(self) -> float:
        return self.samples * self.dt


class MonotonicClock:
    """Seconds since construction on the monotonic clock (hardware profiles)."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0


class WallPacer:
    """Sleeps so that virtual time runs no faster than the wall clock (``pacing: wall``)."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def wait_until(self, virtual_s: float) -> None:
        ahead = virtual_s - (time.monotonic() - self._t0)
        if ahead > 0:
            time.sleep(ahead)
