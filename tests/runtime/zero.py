"""The zero a run's detectors used, re-derived from its record in plain Python.

From each ``tare`` event on, the zero is the tare's offset plus the drift tracked since:
a first-order low-pass (``tau``) of the tared force that moves only on samples within
``band`` of it (see :mod:`micropush.signals.baseline`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def expected_zero(force: np.ndarray, events: list[dict[str, Any]], profile: Any,
                  sample_rate_Hz: float) -> np.ndarray:
    spec = profile.baseline
    a = 1.0 - math.exp(-1.0 / (sample_rate_Hz * spec.tau)) if spec.track else 0.0
    tares = {int(e["sample"]): float(e["value"]) for e in events if e["type"] == "tare"}
    zero = np.empty(len(force))
    offset, drift = 0.0, 0.0
    for i, x in enumerate(force.tolist()):
        if i - 1 in tares:
            offset, drift = tares[i - 1], 0.0
        if abs(x - offset - drift) < spec.band:
            drift += a * (x - offset - drift)
        zero[i] = offset + drift
    return zero
