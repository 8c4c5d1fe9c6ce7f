"""What the detectors know of the rig: its stated sensor and the measured noise and move.

An adaptive detector sets its levels and times from a :class:`Context`, never from one
operating point: the noise the last tare measured (RMS of the raw reading, N), the
sensor's stated bandwidth and the cantilever's stated stiffness, and the move under way
(its stage speed, and the force rate it builds against a blocked part). The rig states
all of it; nothing comes from a simulator's truth.

The noise after a detector's filter follows from the noise a tare measured by the
filter's gain on white noise at the sample rate (:meth:`Context.filtered_noise`).
:meth:`Context.ramp_tau` picks the filter that sees a force ramp at the move's rate
soonest at a level ``k`` times the filtered noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from micropush.facts import SensorFacts

__all__ = ["Context", "ema_alpha", "ema_noise_gain"]


def ema_alpha(tau_s: float, dt_s: float) -> float:
    """The coefficient of a first-order low-pass of time constant ``tau_s`` sampled every
    ``dt_s`` (both s)."""
    return 1.0 - math.exp(-dt_s / tau_s)


def ema_noise_gain(tau_s: float, dt_s: float) -> float:
    """RMS out over RMS in of a first-order low-pass (``tau_s``) on white noise sampled
    every ``dt_s``: sqrt(a / (2 - a))."""
    a = ema_alpha(tau_s, dt_s)
    return math.sqrt(a / (2.0 - a))


@dataclass(frozen=True)
class Context:
    """The rig's facts, the noise of the last tare and the move under way (SI).

    Attributes:
        facts: what the rig states.
        noise_N: the RMS noise the last tare measured, never below the stated noise (the
            stated noise before any tare).
        rate_N_per_s: the force rate of the move against a blocked part (stiffness times
            the stage speed along the sensitive axis); 0 at rest or across the axis.
        speed_m_per_s: the stage speed of the move; 0 at rest.
        zero_noise_N: the RMS error of the zero the detectors see (its drift since the
            tare, or what the drift tracking leaves of it), N.
    """

    facts: SensorFacts
    noise_N: float
    rate_N_per_s: float = 0.0
    speed_m_per_s: float = 0.0
    zero_noise_N: float = 0.0

    @classmethod
    def stated(cls, facts: SensorFacts) -> Context:
        """At rest, with the stated noise (what a detector assumes before any tare)."""
        return cls(facts, facts.noise_rms_N)

    @classmethod
    def quiet(cls, sample_rate_Hz: float) -> Context:
        """No noise and no motion: levels at their floors, times at their minimums."""
        return cls(SensorFacts(sample_rate_Hz, 0.0, 0.4 * sample_rate_Hz, 1.0), 0.0)

    @property
    def dt(self) -> float:
        """The sample period, s."""
        return 1.0 / self.facts.sample_rate_Hz

    @property
    def sensor_tau(self) -> float:
        """The force chain's own time constant, 1 / (2 pi bandwidth) (s): a filter faster
        than this passes noise and nothing the sensor could show."""
        bw = self.facts.bandwidth_Hz
        return 1.0 / (2.0 * math.pi * bw) if bw > 0 else 0.0

    def with_zero_horizon(self, seconds: float) -> Context:
        """The zero's error after ``seconds`` of the stated drift (s): the drift tracking's
        time constant, or how long a zero taken by a tare must last without it."""
        return replace(self, zero_noise_N=self.facts.drift_N_per_sqrt_s * math.sqrt(seconds))

    def with_noise(self, noise_N: float) -> Context:
        """With a noise of ``noise_N`` (N, RMS) as it is."""
        return replace(self, noise_N=float(noise_N))

    def tared(self, measured_N: float) -> Context:
        """With the noise a tare measured (N, RMS), floored at the stated noise: the MAD
        of a tare's few hundred samples reads the noise low by chance (relative standard
        error about 1.17/sqrt(n): 8 % for 200 samples, 19 % low or more in one tare of a
        hundred), and levels set from such a reading sit below their ``k`` sigma and fire
        in free air. A tare can raise the levels, never lower them past the statement."""
        return self.with_noise(max(float(measured_N), self.facts.noise_rms_N))

    def with_move(self, rate_N_per_s: float, speed_m_per_s: float) -> Context:
        return replace(self, rate_N_per_s=float(rate_N_per_s), speed_m_per_s=float(speed_m_per_s))

    def filtered_noise(self, tau_s: float) -> float:
        """The RMS noise (N) after a first-order low-pass of ``tau_s``."""
        return self.noise_N * ema_noise_gain(tau_s, self.dt)

    def level(self, k: float, k_zero: float, tau_s: float, floor: float) -> float:
        """``k`` times the filtered noise plus ``k_zero`` times the zero's error, at
        least ``floor`` (N): a level the force without contact passes too rarely to
        matter."""
        return max(floor, k * self.filtered_noise(tau_s) + k_zero * self.zero_noise_N)

    def ramp_tau(
        self, k: float, tau_min: float, tau_max: float, floor: float = 0.0, k_zero: float = 0.0
    ) -> float:
        """The filter time constant in [``tau_min``, ``tau_max``] (s) after which a ramp
        at the move's force rate first passes ``max(floor, k x filtered noise)``: the
        filter's lag plus the time to rise to that level. At rest, ``tau_max``. Never
        faster than the sensor itself (:attr:`sensor_tau`)."""
        lo = max(tau_min, self.dt * 0.5, self.sensor_tau)
        hi = max(tau_max, lo)
        if self.rate_N_per_s <= 0.0 or self.noise_N <= 0.0 or hi <= lo:
            return hi if self.rate_N_per_s <= 0.0 else lo
        taus = np.geomspace(lo, hi, 48)
        a = 1.0 - np.exp(-self.dt / taus)
        level = np.maximum(
            floor, k * self.noise_N * np.sqrt(a / (2.0 - a)) + k_zero * self.zero_noise_N
        )
        delay = taus + level / self.rate_N_per_s
        return float(taus[int(np.argmin(delay))])

    def samples(self, seconds: float) -> float:
        """``seconds`` in samples (not rounded)."""
        return seconds * self.facts.sample_rate_Hz

    def travel_time(self, travel_m: float) -> float:
        """How long the move takes to cover ``travel_m`` (s); 0 at rest."""
        return travel_m / self.speed_m_per_s if self.speed_m_per_s > 0.0 else 0.0
