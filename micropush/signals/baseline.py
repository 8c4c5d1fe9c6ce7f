"""Tracking the slow drift of the force sensor's zero between tares.

A tare takes the force at rest as the zero. A strain-gauge or piezoresistive sensor's
offset then wanders (thermal drift, a random walk of some 0.01 uN/sqrt(s)), so over a
long run a fixed contact level of a few tenths of a micronewton would start to fire on
nothing, or miss. The tracker follows the tared force with a slow first-order low-pass
(``tau``, s) only while a short low-pass of it (``gate``, s: the noise averaged out, so
that noisy samples are not left out) stays within ``band`` (N) of the tracked zero, that
is while nothing touches the tip; any contact force leaves the band and freezes the
zero, so pushing forces are never taken for drift. A load that grows slowly enough to stay in
the band would be followed, so the tracked drift is held within ``limit`` (N) of the
tare; beyond that the detectors see the rest.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from micropush.errors import ConfigError, Issue

__all__ = ["BaselineTracker"]


@njit(cache=True, inline="always")
def baseline_step(v, st, a, band, limit, a_gate):
    """One tared sample ``v`` (N) through the tracker; ``st`` is [drift, gate]: the
    drift follows ``v`` while the gate (a short low-pass of ``v``) is within ``band``
    of it. Returns the drift (N)."""
    if v == v and abs(v) < math.inf:  # a bad sample moves neither
        st[1] += a_gate * (v - st[1])
        if abs(st[1] - st[0]) < band:
            st[0] = min(limit, max(-limit, st[0] + a * (v - st[0])))
    return st[0]


@njit(cache=True)
def _baseline_run(x, st, a, band, limit, a_gate, out):
    for i in range(x.shape[0]):
        out[i] = baseline_step(x[i], st, a, band, limit, a_gate)


class BaselineTracker:
    """The drift of the zero since the last tare, per sample, in N (see module doc)."""

    def __init__(
        self,
        sample_rate_Hz: float,
        *,
        tau: float = 0.5,
        band: float = 0.15e-6,
        limit: float = 2e-6,
        gate: float = 5e-3,
    ) -> None:
        for field, ok, message in (
            ("sample_rate", sample_rate_Hz > 0, "must be > 0 Hz"),
            ("tau", tau > 0, "must be > 0 s"),
            ("gate", gate > 0, "must be > 0 s"),
            ("band", band > 0, "must be > 0 N"),
            ("limit", limit >= 0, "must be >= 0 N"),
        ):
            if not ok:
                raise ConfigError(Issue("<baseline>", 0, 0, f"baseline.{field}", message))
        self.tau = tau
        self.band = band
        self.limit = limit
        self.gate = gate
        self._a = 1.0 - math.exp(-1.0 / (sample_rate_Hz * tau))
        self._a_gate = 1.0 - math.exp(-1.0 / (sample_rate_Hz * gate))
        self._st = np.zeros(2)

    @property
    def value(self) -> float:
        """The tracked drift after the last sample, N."""
        return float(self._st[0])

    def reset(self) -> None:
        """A tare: the zero is exact again."""
        self._st[:] = 0.0

    def snapshot(self) -> np.ndarray:
        return self._st.copy()

    def restore(self, snap: np.ndarray) -> None:
        self._st[:] = snap

    def process(self, tared: ArrayLike) -> np.ndarray:
        """The tracked drift (N) at each sample of a block of tared force (N)."""
        x = np.ascontiguousarray(np.asarray(tared, dtype=float))
        out = np.empty_like(x)
        _baseline_run(x, self._st, self._a, self.band, self.limit, self._a_gate, out)
        return out
