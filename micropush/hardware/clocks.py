"""Time bases of the rigs: virtual time for the simulator, the monotonic clock for hardware.

The runtime reads time only through the rig's clock, so a run is the same whether its
seconds are virtual or real.
"""

from __future__ import annotations

import time


class VirtualClock:
    """Time (s) that advances only when the simulated rig is stepped."""

    def __init__(self, sample_rate_Hz: float) -> None:
        self.dt = 1.0 / sample_rate_Hz
        self.samples = 0

    def advance(self, n: int) -> None:
        """Count n more samples."""
        self.samples += n

    def now(self) -> float:
        """Seconds at the end of the last sample."""
        return self.samples * self.dt


class MonotonicClock:
    """Seconds since construction on the monotonic clock (hardware profiles)."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0
