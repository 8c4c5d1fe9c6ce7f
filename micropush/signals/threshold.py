"""The plain fixed-threshold detector: fires when the force first reaches a level.

It works on blocks of samples (no Python call per sample) and keeps its state across
blocks, so streaming and whole-array processing give the same events. After firing it
re-arms only once the force has fallen below ``threshold * rearm`` (hysteresis), so one
crossing gives one event.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from micropush.errors import ConfigError, Issue
from micropush.signals.events import Event


class ThresholdDetector:
    """Fires ``event`` when ``|force| >= threshold`` (N) in a block of tared samples."""

    def __init__(self, name: str, event: str, threshold: float, rearm: float = 0.5) -> None:
        if threshold < 0 or not np.isfinite(threshold):
            raise ConfigError(Issue("<detector>", 1, 1, name, "threshold must be >= 0"))
        self.name = name
        self.event = event
        self.threshold = float(threshold)
        self.rearm = float(rearm)
        self.armed = True

    def snapshot(self) -> bool:
        return self.armed

    def restore(self, snap: bool) -> None:
        self.armed = snap

    def reset(self) -> None:
        self.armed = True

    def detect(self, t: ArrayLike, force: ArrayLike) -> list[Event]:
        """Every event over the arrays (the batch form of :meth:`process`)."""
        from micropush.signals.detectors import detect_all

        return detect_all(self.process, t, force)

    def process(self, t: ArrayLike, force: ArrayLike) -> Event | None:
        """First event in the block (times t in s, forces in N).

        The state afterwards is that at the event's sample: to stream on, pass the
        samples after it next (the runtime stops there anyway).
        """
        f = np.abs(np.asarray(force, dtype=float))
        tt = np.asarray(t, dtype=float)
        start = 0
        if not self.armed:
            low = np.flatnonzero(f < self.threshold * self.rearm)
            if len(low) == 0:
                return None
            start = int(low[0])
            self.armed = True
        hits = np.flatnonzero(f[start:] >= self.threshold)
        if len(hits) == 0:
            return None
        k = start + int(hits[0])
        self.armed = False
        return Event(self.event, float(tt[k]), self.name, float(f[k]), k)
