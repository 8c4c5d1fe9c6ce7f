"""The zeros a run used, re-derived from its record in plain Python.

``tare_zero``: from each ``tare`` event's next sample on, that tare's offset (what the
force limit and the summary's maximum force are taken about). ``expected_zero``: the
event detectors' zero, the tare offset plus, from the first tare on, the drift tracked
since the last tare: a first-order low-pass (``tau``) of the tared force that moves only
while a short low-pass of it (``gate``) is within the band of it, and stays within
``limit`` of the tare (see :mod:`micropush.signals.baseline`). The band is ``band``, or
four times the gate's share of the tare's measured noise if that is more. It holds for
runs whose detectors never hold a contact (threshold kinds only): a contact freezes it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def _tares(events: list[dict[str, Any]]) -> dict[int, tuple[float, float]]:
    return {
        int(e["sample"]): (float(e["value"]), float(e.get("noise") or 0.0))
        for e in events
        if e["type"] == "tare"
    }


def tare_zero(n: int, events: list[dict[str, Any]]) -> np.ndarray:
    zero = np.zeros(n)
    for sample, (value, _) in sorted(_tares(events).items()):
        zero[sample + 1 :] = value
    return zero


def expected_zero(
    force: np.ndarray, events: list[dict[str, Any]], profile: Any, sample_rate_Hz: float
) -> np.ndarray:
    spec = profile.baseline
    dt = 1.0 / sample_rate_Hz
    a = 1.0 - math.exp(-dt / spec.tau) if spec.track else 0.0
    a_gate = 1.0 - math.exp(-dt / spec.gate)
    gate_gain = math.sqrt(a_gate / (2.0 - a_gate))
    tares = _tares(events)
    zero = np.empty(len(force))
    offset, drift, gate, band, tared = 0.0, 0.0, 0.0, spec.band, False
    for i, x in enumerate(force.tolist()):
        if i - 1 in tares:
            offset, noise = tares[i - 1]
            drift, gate, tared = 0.0, 0.0, True
            band = max(spec.band, 4.0 * noise * gate_gain)
        if tared and spec.track:
            gate += a_gate * (x - offset - gate)
            if abs(gate - drift) < band:
                drift = min(spec.limit, max(-spec.limit, drift + a * (x - offset - drift)))
        zero[i] = offset + drift
    return zero
