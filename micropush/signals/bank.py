"""A bank of detectors run together over one force signal, by blocks or sample by sample.

The bank holds what all detectors of a run share: the force zero (the tare plus the
tracked drift of the sensor offset, :mod:`.baseline`; it is tracked only while no
detector holds a contact, since the zero cannot be seen under a load), the force limit
and the sensor fault check. Each detector sees the signal meant for it: event detectors
the force less the zero, the force limit the force less the tare alone (no slow load
taken for drift can hide from it), the fault check the raw reading.

One compiled per-sample step (:func:`bank_sample`) does all of it, and it runs in two
places: on the host over each block the runtime reads (host guards, :meth:`DetectorBank.scan`),
and inside a rig's fast loop, where a guarded move must stop within a stated number of
samples (device guards: the simulated rig's loop calls :func:`bank_sample` itself). Both
give the same events for the same samples, because they run the same code on the same state.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from micropush.events import SAFETY_EVENTS, Event
from micropush.facts import SensorFacts
from micropush.signals.baseline import BaselineTracker, baseline_step
from micropush.signals.context import Context
from micropush.signals.detectors import (
    BREAK_AWAY,
    CUSUM,
    ENVELOPE,
    FAULT,
    LEVEL,
    RATIO,
    THRESHOLD,
    TOUCH_STATE,
    Detector,
    FaultDetector,
    PressDetector,
    ThresholdDetector,
    _break_run,
    _cusum_run,
    _envelope_run,
    _fault_run,
    _level_run,
    _ratio_run,
    _threshold_run,
)

__all__ = [
    "ENDS_MOVE",
    "SAFETY",
    "SIGNAL_RAW",
    "SIGNAL_TARED",
    "SIGNAL_ZEROED",
    "DetectorBank",
    "bank_sample",
    "force_rate",
]

#: Which signal a detector of the bank sees.
SIGNAL_ZEROED, SIGNAL_TARED, SIGNAL_RAW = 0, 1, 2
#: What a detector's event does to the stage (:meth:`DetectorBank.stops`): it ends the
#: move that waits for it, or, a safety event, it stops the stage whatever it does.
ENDS_MOVE, SAFETY = 1, 2

#: The drift tracking's band is at least this many times the gate's noise.
GATE_K_SIGMA = 4.0
#: How long a zero must last without drift tracking, for the detectors' levels: a push, s.
UNTRACKED_ZERO_S = 10.0


def force_rate(
    start: tuple[float, float], target: tuple[float, float], speed: float, stiffness: float
) -> float:
    """The force rate (N/s) a move from ``start`` to ``target`` (m) at ``speed`` (m/s)
    builds against a blocked part: the stiffness (N/m) times the speed along the
    sensitive (y) axis."""
    dx, dy = target[0] - start[0], target[1] - start[1]
    dist = math.hypot(dx, dy)
    return stiffness * speed * abs(dy) / dist if dist > 0.0 else 0.0


@njit(cache=True)
def _detect_one(code, xs, ts, st, p):
    """One call of the kernel ``code`` on the one-sample arrays xs, ts: (k, value, aux)."""
    if code == LEVEL:
        k, v = _level_run(xs, st, p)
    elif code == RATIO:
        k, v = _ratio_run(xs, st, p)
    elif code == ENVELOPE:
        k, v = _envelope_run(xs, st, p)
    elif code == CUSUM:
        k, v = _cusum_run(xs, st, p)
    elif code == BREAK_AWAY:
        k, v = _break_run(xs, st, p)
    elif code == THRESHOLD:
        k, v = _threshold_run(xs, st, p)
    elif code == FAULT:
        k, v, kind = _fault_run(ts, xs, st, p)
        return k, v, kind
    else:
        k, v = -1, 0.0
    return k, v, 0


@njit(cache=True)
def bank_sample(v, t, zs, zp, codes, params, states, sig, xs, ts, out, n_out, k):
    """Run every detector of a bank on one raw force sample ``v`` (N) at time ``t`` (s).

    ``zs`` is the zero's state ``[tare offset, tared (0/1), tracked drift, gate]`` and
    ``zp`` the tracker's ``[a, band, limit, track (0/1), gate a]``; ``xs``, ``ts`` are
    one-sample scratch arrays. Each event is written to ``out[n_out] = (k, detector
    index, value, aux)``; returns the zero in use (N) and the new event count.
    """
    tared = v - zs[0]
    if zs[1] != 0.0 and zp[3] != 0.0:
        # the zero is seen only without contact: no detector may hold one
        touching = False
        for j in range(codes.shape[0]):
            c = codes[j]
            touches = c in (LEVEL, ENVELOPE, BREAK_AWAY)
            if touches and states[j, TOUCH_STATE.in_contact] != 0.0:
                touching = True
                break
        if not touching:
            baseline_step(tared, zs[2:], zp[0], zp[1], zp[2], zp[4])
    zero = zs[0] + zs[2]
    zeroed = v - zero
    ts[0] = t
    for j in range(codes.shape[0]):
        s = sig[j]
        xs[0] = zeroed if s == 0 else (tared if s == 1 else v)
        kk, val, aux = _detect_one(codes[j], xs, ts, states[j], params[j])
        if kk == 0:
            out[n_out, 0] = k
            out[n_out, 1] = j
            out[n_out, 2] = val
            out[n_out, 3] = aux
            n_out += 1
    return zero, n_out


@njit(cache=True)
def _bank_block(x, t, zs, zp, codes, params, states, sig, out, zero_out):
    xs = np.empty(1)
    ts = np.empty(1)
    n_out = 0
    for k in range(x.shape[0]):
        zero_out[k], n_out = bank_sample(
            x[k], t[k], zs, zp, codes, params, states, sig, xs, ts, out, n_out, k
        )
    return n_out


class DetectorBank:
    """Event detectors, the force limit and the fault check over one force signal.

    Args:
        detectors: the event detectors; they see the force less the zero.
        sample_rate_Hz: the sample rate, Hz.
        force_limit: the limit of the tared |force|, N; its event is ``force_limit``.
        fault_stall: a reading unchanged (or no sample) for this long is a fault, s.
        baseline: tracks the drift of the zero between tares (None: the tare alone).
        sensor: what the rig states of its force channel, which the detectors follow
            with each tare's noise and each move (None: no noise, no motion).

    The detectors' states move into the bank's arrays (:meth:`Detector.adopt_state`),
    so the bank and its detectors are one state, whichever of them is stepped.
    """

    def __init__(
        self,
        detectors: Sequence[Detector],
        sample_rate_Hz: float,
        *,
        force_limit: float,
        fault_stall: float,
        baseline: BaselineTracker | None = None,
        sensor: SensorFacts | None = None,
    ) -> None:
        self.force_limit = ThresholdDetector(
            "safety", "force_limit", force_limit, rearm=0.9, sample_rate_Hz=sample_rate_Hz
        )
        self.fault = FaultDetector(sample_rate_Hz=sample_rate_Hz, stall=fault_stall)
        self.press = PressDetector(sample_rate_Hz=sample_rate_Hz)
        self.detectors: list[Detector] = [*detectors, self.press, self.force_limit, self.fault]
        n = len(self.detectors)
        self.codes = np.array([d.code for d in self.detectors], dtype=np.int64)
        self.signals = np.array(
            [SIGNAL_ZEROED] * (len(detectors) + 1) + [SIGNAL_TARED, SIGNAL_RAW], dtype=np.int64
        )
        self.params = np.zeros((n, max(len(d.params) for d in self.detectors)))
        for j, d in enumerate(self.detectors):
            self.params[j, : len(d.params)] = d.params
        self.states = np.zeros((n, max(len(d.state) for d in self.detectors)))
        for j, d in enumerate(self.detectors):
            d.adopt_state(self.states[j])
        self.zero_state = np.zeros(4)
        #: What the detectors follow: the rig's facts, the last tare's noise, the move.
        context = Context.stated(sensor) if sensor is not None else Context.quiet(sample_rate_Hz)
        self.context = context.with_zero_horizon(
            baseline.tau / 2.0 if baseline is not None else UNTRACKED_ZERO_S
        )
        track = baseline is not None
        self.zero_params = np.array(
            [baseline._a, baseline.band, baseline.limit, 1.0, baseline._a_gate]
            if baseline is not None
            else [0.0, 0.0, 0.0, 0.0, 0.0]
        )
        self._band = baseline.band if baseline is not None else 0.0
        self._gate = baseline.gate if baseline is not None else 0.0
        self.tracks_drift = track

    @property
    def tare_offset(self) -> float:
        """The zero taken at the last tare, N."""
        return float(self.zero_state[0])

    def tare(self, offset: float, noise: float | None = None) -> None:
        """Take ``offset`` (N) as the new zero; the tracked drift starts again from it.
        ``noise`` (N, RMS) is the noise measured at this tare, which the detectors'
        levels follow (never below the stated noise: :meth:`Context.tared`). A tare is
        taken at rest: no contact holds across it, and every event detector starts afresh
        on the new zero."""
        self.zero_state[:] = (offset, 1.0, 0.0, 0.0)
        for d in self.detectors[:-2]:
            d.tared()
        if noise is not None:
            self.context = self.context.tared(noise)
            if self._gate > 0.0:
                # the gate's band stays clear of the gate's own noise
                gate_noise = self.context.filtered_noise(self._gate)
                self.zero_params[1] = max(self._band, GATE_K_SIGMA * gate_noise)
            self._adapt()

    def new_move(
        self, rate: float = 0.0, speed: float = 0.0, max_force: float | None = None
    ) -> None:
        """A new move begins at a force rate of ``rate`` (N/s, stiffness times the
        stage's speed along the sensitive axis) and a stage speed of ``speed`` (m/s):
        detectors forget what depends on the stage's motion, and their times follow.
        With ``max_force`` (N), the zeroed force reaching it is the move's ``pressed``
        event."""
        self.context = self.context.with_move(rate, speed)
        self.press.press(max_force)
        for d in self.detectors:
            d.new_move()
        self._adapt()

    def _adapt(self) -> None:
        for j, d in enumerate(self.detectors):
            d.adapt(self.context)
            self.params[j, : len(d.params)] = d.params

    def stops(self, until: Collection[str]) -> np.ndarray:
        """Per detector, what its event does to the stage while a move waits for
        ``until``: :data:`SAFETY` for the force limit and faults (they stop the stage at
        any time, moving or not), :data:`ENDS_MOVE` for an event in ``until``, else 0."""
        return np.array(
            [
                SAFETY if d.event in SAFETY_EVENTS else ENDS_MOVE if d.event in until else 0
                for d in self.detectors
            ],
            dtype=np.int8,
        )

    def event(self, row: np.ndarray, t: np.ndarray, first_sample: int = 0) -> Event:
        """The :class:`Event` of one row written by :func:`bank_sample` for a block with
        sample times ``t`` (s) whose first sample is ``first_sample`` (run-wide)."""
        k = int(row[0])
        d = self.detectors[int(row[1])]
        detail = FaultDetector.KINDS[int(row[3])] if d is self.fault else ""
        return Event(d.event, float(t[k]), d.name, float(row[2]), first_sample + k, detail)

    def scan(self, t: ArrayLike, force: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Run the bank over one block of raw force (N) at times ``t`` (s).

        Returns the event rows ``(sample in block, detector index, value, aux)`` in
        sample order, and the zero (N) in use at each sample.
        """
        x = np.ascontiguousarray(np.asarray(force, dtype=float))
        tt = np.ascontiguousarray(np.asarray(t, dtype=float))
        out = np.empty((len(x) * len(self.detectors), 4))
        zero = np.empty(len(x))
        n = _bank_block(
            x,
            tt,
            self.zero_state,
            self.zero_params,
            self.codes,
            self.params,
            self.states,
            self.signals,
            out,
            zero,
        )
        return out[:n].copy(), zero
