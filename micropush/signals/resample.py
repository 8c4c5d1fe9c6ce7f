"""Averaging force samples into camera frames (sample rate → vision rate).

Forces run at the sample rate (10 kHz by default), the camera at the vision rate (30 Hz);
the hybrid vision/force loop of paper 000 downsamples the force by averaging it over each
frame. Frame ``k`` spans the times ``k / frame_rate <= t < (k + 1) / frame_rate`` and so
covers the samples whose global index ``i`` (sample ``i`` at ``t = i / sample_rate``,
sample 0 at t = 0) satisfies ``floor(i * frame_rate / sample_rate) == k``.

The frame boundaries are computed in exact rational arithmetic: each rate converts to a
:class:`fractions.Fraction` without loss (as in the simulated camera), so 10 kHz / 30 Hz
gives frames of exactly 334, 333, 333, 334, … samples, with no drift however long the run.
Each frame mean is the correctly rounded sum of its samples (:func:`math.fsum`) divided
by the sample count, so it does not depend on how the samples were split into blocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import numpy.typing as npt

from micropush.errors import ConfigError, Issue

__all__ = ["FrameAverager", "FrameAveragerSnapshot", "frame_means"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class FrameAveragerSnapshot:
    """The complete state of a :class:`FrameAverager`.

    Attributes:
        next_sample: global index of the next sample to arrive.
        pending: the samples received so far of the frame not yet complete, oldest first.
    """

    next_sample: int
    pending: tuple[float, ...]


def _rate(field: str, value: float) -> Fraction:
    rate = float(value)
    if not (math.isfinite(rate) and rate > 0.0):
        raise ConfigError(
            Issue("<FrameAverager>", 0, 0, field, f"must be a finite value > 0 Hz, got {rate!r}")
        )
    return Fraction(rate)


def _mean(values: list[float]) -> float:
    try:
        total = math.fsum(values)
    except (OverflowError, ValueError):  # inf - inf, or an overflowing partial sum
        total = float(np.sum(values))
    return total / len(values)


class FrameAverager:
    """Streams force samples in, frame means out.

    Feed consecutive blocks of samples to :meth:`process`; it returns the mean of every
    frame whose last sample arrived in that block and keeps the samples of the frame
    still open for the next block. At the end of a stream, :meth:`flush` returns the
    mean of the open (partial) frame.

    Args:
        sample_rate_Hz: rate of the incoming samples, Hz; finite and > 0.
        frame_rate_Hz: frame rate, Hz; finite, > 0 and not above ``sample_rate_Hz``
            (so every frame holds at least one sample).

    Raises:
        ConfigError: a rate is out of range.
    """

    def __init__(self, sample_rate_Hz: float, frame_rate_Hz: float) -> None:
        fs = _rate("sample_rate_Hz", sample_rate_Hz)
        fr = _rate("frame_rate_Hz", frame_rate_Hz)
        if fr > fs:
            raise ConfigError(
                Issue(
                    "<FrameAverager>",
                    1,
                    1,
                    "frame_rate_Hz",
                    f"must not exceed sample_rate_Hz ({float(fs)!r} Hz), got {float(fr)!r}",
                )
            )
        self._sample_rate_Hz = float(fs)
        self._frame_rate_Hz = float(fr)
        ratio = fr / fs  # frames per sample, exact
        self._p = ratio.numerator
        self._q = ratio.denominator
        self._next = 0
        self._pending: list[float] = []

    @property
    def sample_rate_Hz(self) -> float:
        """Rate of the incoming samples, Hz."""
        return self._sample_rate_Hz

    @property
    def frame_rate_Hz(self) -> float:
        """Frame rate, Hz."""
        return self._frame_rate_Hz

    @property
    def frames_per_sample(self) -> Fraction:
        """``frame_rate_Hz / sample_rate_Hz``, exact."""
        return Fraction(self._p, self._q)

    @property
    def next_sample(self) -> int:
        """Global index of the next sample to arrive (the number of samples so far)."""
        return self._next

    def frame_of(self, sample: int) -> int:
        """Frame that global sample index ``sample`` falls in."""
        return (sample * self._p) // self._q

    def frame_start(self, frame: int) -> int:
        """Global index of the first sample of frame ``frame`` (``ceil(frame * fs / fr)``)."""
        return -((-frame * self._q) // self._p)

    def reset(self) -> None:
        """Start a new stream: the next sample is global sample 0, no frame is open."""
        self._next = 0
        self._pending = []

    def snapshot(self) -> FrameAveragerSnapshot:
        """Save the complete state."""
        return FrameAveragerSnapshot(self._next, tuple(self._pending))

    def restore(self, snapshot: object) -> None:
        """Return to a state saved by :meth:`snapshot`."""
        if not isinstance(snapshot, FrameAveragerSnapshot):
            raise TypeError(f"expected a FrameAveragerSnapshot, got {type(snapshot).__name__}")
        self._next = snapshot.next_sample
        self._pending = list(snapshot.pending)

    def process(self, x: npt.ArrayLike) -> tuple[IntArray, FloatArray]:
        """Take the next block of samples (any unit, e.g. N).

        Returns:
            ``(frame_indices, means)``: the index of every frame completed in this block,
            ascending, and the mean of its samples (same unit as ``x``). Both are empty
            when no frame was completed.
        """
        block = np.asarray(x, dtype=np.float64)
        if block.ndim != 1:
            raise ValueError(f"a block of samples must be one-dimensional, got shape {block.shape}")
        n = block.shape[0]
        g0 = self._next
        g1 = g0 + n
        first = self.frame_of(g0)  # the frame the first new sample belongs to
        end = self.frame_of(g1)  # frames first … end-1 are complete after this block
        values = block.tolist()
        self._next = g1
        if end == first:
            self._pending.extend(values)
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        means: list[float] = []
        lo = 0
        for k in range(first, end):
            hi = self.frame_start(k + 1) - g0
            if k == first:
                means.append(_mean(self._pending + values[:hi]))
            else:
                means.append(_mean(values[lo:hi]))
            lo = hi
        self._pending = values[lo:]
        return np.arange(first, end, dtype=np.int64), np.array(means, dtype=np.float64)

    def flush(self) -> tuple[IntArray, FloatArray]:
        """End of stream: the mean of the open frame's samples so far, if there are any.

        Returns:
            ``(frame_indices, means)`` with one entry (the partial frame) or none. The
            open frame's samples are dropped; the sample count is kept, so samples fed
            afterwards that still fall in that frame are averaged on their own and
            reported under the same frame index. Call :meth:`reset` to start a new stream.
        """
        if not self._pending:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        frame = self.frame_of(self._next - 1)
        mean = _mean(self._pending)
        self._pending = []
        return np.array([frame], dtype=np.int64), np.array([mean])


def frame_means(
    x: npt.ArrayLike,
    sample_rate_Hz: float,
    frame_rate_Hz: float,
    *,
    include_partial: bool = False,
) -> tuple[IntArray, FloatArray]:
    """Frame means of a whole record of samples (the batch form of :class:`FrameAverager`).

    Args:
        x: the samples, sample 0 at t = 0 s, any unit (e.g. N).
        sample_rate_Hz: sample rate, Hz.
        frame_rate_Hz: frame rate, Hz; not above ``sample_rate_Hz``.
        include_partial: also return the last frame when the record ends before it does
            (what :meth:`FrameAverager.flush` gives at the end of a stream).

    Returns:
        ``(frame_indices, means)`` as from :meth:`FrameAverager.process`; identical to
        streaming ``x`` through a fresh :class:`FrameAverager` in any split into blocks.

    Raises:
        ConfigError: a rate is out of range.
    """
    averager = FrameAverager(sample_rate_Hz, frame_rate_Hz)
    frames, means = averager.process(x)
    if include_partial:
        last_frames, last_means = averager.flush()
        frames = np.concatenate((frames, last_frames))
        means = np.concatenate((means, last_means))
    return frames, means
