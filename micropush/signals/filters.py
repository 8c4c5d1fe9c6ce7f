"""Stateful streaming filters that work on blocks of samples.

At 10 kHz a Python call per sample is too dear, so every filter here takes a whole block
(a one-dimensional array of samples at ``sample_rate_Hz``) and carries its state from one
block to the next. Splitting a signal into blocks of any sizes, empty blocks included,
gives exactly the output of one pass over the whole array: the arithmetic done for each
output sample does not depend on where the block boundaries fall.

Every filter has the same small interface:

- ``process(x)`` filters one block and returns an output of the same length;
- ``reset(x0=None)`` starts again, from rest at zero (``None``) or in the steady state
  reached after a constant input ``x0`` of infinite duration;
- ``snapshot()`` / ``restore(snapshot)`` save and return to the complete state, so a
  block can be replayed with identical output.

A filter is created at rest at zero. Non-finite input samples are not screened: a NaN
enters the state and stays there until :meth:`reset` or :meth:`restore`.

Classes:

- :class:`LowPass1` — first-order low-pass, the exact discretisation of
  ``dy/dt = (x - y) / tau``;
- :class:`Butterworth` — low- or high-pass Butterworth of order 1…8 (second-order
  sections);
- :class:`MovingAverage` — causal mean of the last ``N`` samples.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import signal

from micropush.errors import ConfigError, Issue

__all__ = ["Butterworth", "FilterSnapshot", "LowPass1", "MovingAverage"]

FloatArray = npt.NDArray[np.float64]

_MAX_BUTTERWORTH_ORDER = 8


@dataclass(frozen=True)
class FilterSnapshot:
    """The complete state of one of the filters of this module.

    Attributes:
        filter: name of the filter class the state belongs to.
        state: the state values, flattened (same unit as the filter's input).
    """

    filter: str
    state: tuple[float, ...]


def _config_error(where: str, field: str, message: str) -> ConfigError:
    return ConfigError(Issue(f"<{where}>", 0, 0, field, message))


def _check_rate(where: str, sample_rate_Hz: float) -> float:
    rate = float(sample_rate_Hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise _config_error(where, "sample_rate_Hz", f"must be a finite value > 0 Hz, got {rate!r}")
    return rate


def _as_block(x: npt.ArrayLike) -> FloatArray:
    block = np.asarray(x, dtype=np.float64)
    if block.ndim != 1:
        raise ValueError(f"a block of samples must be one-dimensional, got shape {block.shape}")
    return block


def _check_snapshot(snapshot: object, owner: str, size: int) -> tuple[float, ...]:
    if not isinstance(snapshot, FilterSnapshot):
        raise TypeError(f"expected a FilterSnapshot, got {type(snapshot).__name__}")
    if snapshot.filter != owner or len(snapshot.state) != size:
        raise ValueError(
            f"snapshot of a {snapshot.filter} with {len(snapshot.state)} state values "
            f"does not fit this {owner} ({size} state values)"
        )
    return snapshot.state


class LowPass1:
    """First-order low-pass: ``y[n] = y[n-1] + alpha * (x[n] - y[n-1])``.

    This is the exact discretisation of ``dy/dt = (x - y) / tau`` for an input held
    constant over each sample interval ``dt = 1 / sample_rate_Hz``, with
    ``alpha = 1 - exp(-dt / tau)``: after a unit step from rest, the ``k``-th output
    sample (counting from 1) is ``1 - exp(-k dt / tau)``, so the output reaches
    ``1 - 1/e`` after ``tau / dt`` samples. The DC gain is 1.

    It runs as ``scipy.signal.lfilter([alpha], [1, alpha - 1], x, zi=...)`` with its
    state carried across blocks.

    Args:
        tau_s: time constant, s; finite and > 0.
        sample_rate_Hz: sample rate, Hz; finite and > 0.

    Raises:
        ConfigError: a parameter is out of range.
    """

    def __init__(self, tau_s: float, sample_rate_Hz: float) -> None:
        tau = float(tau_s)
        if not (math.isfinite(tau) and tau > 0.0):
            raise _config_error("LowPass1", "tau_s", f"must be a finite value > 0 s, got {tau!r}")
        self._tau_s = tau
        self._sample_rate_Hz = _check_rate("LowPass1", sample_rate_Hz)
        decay = -1.0 / (self._sample_rate_Hz * tau)
        # alpha = 1 - exp(-dt/tau) through expm1, accurate when dt << tau.
        self._alpha = -math.expm1(decay)
        self._pole = math.exp(decay)
        self._b: FloatArray = np.array([self._alpha])
        self._a: FloatArray = np.array([1.0, -self._pole])
        self._zi: FloatArray = np.zeros(1)

    @property
    def tau_s(self) -> float:
        """Time constant, s."""
        return self._tau_s

    @property
    def sample_rate_Hz(self) -> float:
        """Sample rate, Hz."""
        return self._sample_rate_Hz

    @property
    def alpha(self) -> float:
        """Smoothing factor ``1 - exp(-dt / tau)`` (dimensionless, in (0, 1))."""
        return self._alpha

    def reset(self, x0: float | None = None) -> None:
        """Start again: at rest at zero (``None``) or in steady state at input ``x0``."""
        # Direct form II transposed: y[n] = b0 x[n] + z, then z = pole * y[n].
        self._zi = np.array([0.0 if x0 is None else self._pole * float(x0)])

    def snapshot(self) -> FilterSnapshot:
        """Save the complete state."""
        return FilterSnapshot("LowPass1", tuple(float(v) for v in self._zi))

    def restore(self, snapshot: object) -> None:
        """Return to a state saved by :meth:`snapshot` (of this or an equal filter)."""
        self._zi = np.array(_check_snapshot(snapshot, "LowPass1", 1), dtype=np.float64)

    def process(self, x: npt.ArrayLike) -> FloatArray:
        """Filter one block of samples; returns the outputs, same length and unit as ``x``."""
        block = _as_block(x)
        if block.shape[0] == 0:
            return np.zeros(0)
        y, self._zi = signal.lfilter(self._b, self._a, block, zi=self._zi)
        return np.asarray(y, dtype=np.float64)


class Butterworth:
    """Butterworth low- or high-pass filter, run as cascaded second-order sections.

    Designed by ``scipy.signal.butter(order, cutoff_Hz, btype=kind, fs=sample_rate_Hz,
    output="sos")`` (bilinear transform with pre-warping, so the gain at ``cutoff_Hz``
    is exactly -3 dB) and run by ``scipy.signal.sosfilt`` with its state carried
    across blocks.

    Args:
        order: filter order, an integer 1…8.
        cutoff_Hz: -3 dB frequency, Hz; ``0 < cutoff_Hz < sample_rate_Hz / 2``.
        sample_rate_Hz: sample rate, Hz; finite and > 0.
        kind: ``"lowpass"`` or ``"highpass"``.

    Raises:
        ConfigError: a parameter is out of range.
    """

    def __init__(
        self,
        order: int,
        cutoff_Hz: float,
        sample_rate_Hz: float,
        kind: Literal["lowpass", "highpass"] = "lowpass",
    ) -> None:
        where = "Butterworth"
        if isinstance(order, bool):
            raise _config_error(where, "order", f"must be an integer 1…8, got {order!r}")
        try:
            n = operator.index(order)
        except TypeError:
            raise _config_error(where, "order", f"must be an integer 1…8, got {order!r}") from None
        if not 1 <= n <= _MAX_BUTTERWORTH_ORDER:
            raise _config_error(where, "order", f"must be an integer 1…8, got {n}")
        rate = _check_rate(where, sample_rate_Hz)
        cutoff = float(cutoff_Hz)
        nyquist = 0.5 * rate
        if not (math.isfinite(cutoff) and 0.0 < cutoff < nyquist):
            raise _config_error(
                where,
                "cutoff_Hz",
                f"must lie strictly between 0 Hz and the Nyquist frequency {nyquist!r} Hz, "
                f"got {cutoff!r}",
            )
        if kind not in ("lowpass", "highpass"):
            raise _config_error(where, "kind", f"must be 'lowpass' or 'highpass', got {kind!r}")
        self._order = n
        self._cutoff_Hz = cutoff
        self._sample_rate_Hz = rate
        self._kind: Literal["lowpass", "highpass"] = kind
        self._sos: FloatArray = np.asarray(
            signal.butter(n, cutoff, btype=kind, fs=rate, output="sos"), dtype=np.float64
        )
        # State per unit step input, the steady state at x0 is x0 times this.
        self._zi_unit: FloatArray = np.asarray(signal.sosfilt_zi(self._sos), dtype=np.float64)
        self._zi: FloatArray = np.zeros_like(self._zi_unit)

    @property
    def order(self) -> int:
        """Filter order."""
        return self._order

    @property
    def cutoff_Hz(self) -> float:
        """-3 dB frequency, Hz."""
        return self._cutoff_Hz

    @property
    def sample_rate_Hz(self) -> float:
        """Sample rate, Hz."""
        return self._sample_rate_Hz

    @property
    def kind(self) -> Literal["lowpass", "highpass"]:
        """``"lowpass"`` or ``"highpass"``."""
        return self._kind

    @property
    def sos(self) -> FloatArray:
        """The second-order sections, shape ``(n_sections, 6)`` (a copy)."""
        return self._sos.copy()

    def reset(self, x0: float | None = None) -> None:
        """Start again: at rest at zero (``None``) or in steady state at input ``x0``.

        In steady state at ``x0`` a low-pass outputs ``x0`` and a high-pass ``0``.
        """
        if x0 is None:
            self._zi = np.zeros_like(self._zi_unit)
        else:
            self._zi = self._zi_unit * float(x0)

    def snapshot(self) -> FilterSnapshot:
        """Save the complete state."""
        return FilterSnapshot("Butterworth", tuple(float(v) for v in self._zi.ravel()))

    def restore(self, snapshot: object) -> None:
        """Return to a state saved by :meth:`snapshot` (of this or an equal filter)."""
        state = _check_snapshot(snapshot, "Butterworth", self._zi_unit.size)
        self._zi = np.array(state, dtype=np.float64).reshape(self._zi_unit.shape)

    def process(self, x: npt.ArrayLike) -> FloatArray:
        """Filter one block of samples; returns the outputs, same length and unit as ``x``."""
        block = _as_block(x)
        if block.shape[0] == 0:
            return np.zeros(0)
        y, self._zi = signal.sosfilt(self._sos, block, zi=self._zi)
        return np.asarray(y, dtype=np.float64)


class MovingAverage:
    """Causal mean of the last ``window_samples`` samples.

    ``y[n] = (x[n-N+1] + … + x[n]) / N``; the state is the last ``N - 1`` input
    samples (before the first block: zeros, or ``x0`` after ``reset(x0)``). Each window
    is summed from its oldest sample to its newest, whatever the block boundaries, so
    the output is the same for every split into blocks — there is no running sum that
    could drift. The cost is ``N`` additions per sample (vectorised over the block).

    Args:
        window_samples: window length ``N``, samples; an integer >= 1.

    Raises:
        ConfigError: ``window_samples`` is not an integer >= 1.
    """

    def __init__(self, window_samples: int) -> None:
        message = f"must be an integer >= 1, got {window_samples!r}"
        if isinstance(window_samples, bool):
            raise _config_error("MovingAverage", "window_samples", message)
        try:
            n = operator.index(window_samples)
        except TypeError:
            raise _config_error("MovingAverage", "window_samples", message) from None
        if n < 1:
            raise _config_error("MovingAverage", "window_samples", message)
        self._n = n
        self._history: FloatArray = np.zeros(n - 1)

    @property
    def window_samples(self) -> int:
        """Window length, samples."""
        return self._n

    def reset(self, x0: float | None = None) -> None:
        """Start again: at rest at zero (``None``) or in steady state at input ``x0``."""
        self._history = np.full(self._n - 1, 0.0 if x0 is None else float(x0))

    def snapshot(self) -> FilterSnapshot:
        """Save the complete state (the last ``N - 1`` input samples, oldest first)."""
        return FilterSnapshot("MovingAverage", tuple(float(v) for v in self._history))

    def restore(self, snapshot: object) -> None:
        """Return to a state saved by :meth:`snapshot` (of this or an equal filter)."""
        state = _check_snapshot(snapshot, "MovingAverage", self._n - 1)
        self._history = np.array(state, dtype=np.float64)

    def process(self, x: npt.ArrayLike) -> FloatArray:
        """Average one block of samples; returns the outputs, same length and unit as ``x``."""
        block = _as_block(x)
        m = block.shape[0]
        if m == 0:
            return np.zeros(0)
        ext = np.concatenate((self._history, block))
        # Output j averages ext[j : j + N]; add its terms oldest first.
        total = ext[0:m].copy()
        for k in range(1, self._n):
            total += ext[k : k + m]
        self._history = ext[m:].copy()
        return total / self._n
