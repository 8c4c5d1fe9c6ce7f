"""Simulated piezoresistive cantilever force sensor (cantilever, bridge, amplifier, ADC).

The signal chain, in the order a sample passes through it:

1. **Mechanics and electronics** (N → N). The cantilever, the strain-gauge bridge and the
   amplifier together behave as a low-pass of about 2 kHz (paper 001, sec. 2). It is
   modelled as a 2nd-order Butterworth low-pass at ``bandwidth_Hz`` (bilinear transform,
   so the -3 dB point is exactly at the bandwidth) acting on the true tip force. The
   filter starts at rest at zero force.
2. **Offset** (N). The bridge is never balanced: a constant ``offset_N`` plus a slow
   thermal drift, modelled as a random walk of density ``offset_drift_N_per_sqrt_s``
   (its standard deviation after ``t`` seconds is ``density * sqrt(t)``), integrated
   once per sample. It is added after the filter because it is an electrical offset
   of the bridge and is far slower than the bandwidth. The sensor never removes it: the
   host tares.
3. **Noise** (N). White Gaussian noise of standard deviation ``noise_rms_N``, added after
   the filter because it is dominated by the bridge resistors and the amplifier, i.e. it
   is broadband at the ADC input (paper 001 quotes < 0.1 µN RMS).
4. **Gain** (N → V). Multiplication by ``sensitivity_V_per_N`` (0.27 V/µN in paper 001).
5. **ADC** (V → code → V). A bipolar ``adc_bits`` converter over ``±adc_range_V``: the
   voltage is rounded to the nearest code of ``LSB = 2 * range / 2**bits`` and the code is
   clipped to ``[-2**(bits-1), 2**(bits-1) - 1]`` (so the top of the scale is
   ``range - LSB``, as in a two's-complement converter).

What the host sees is the ADC voltage and that voltage converted back to newtons with
the nominal sensitivity (:attr:`SensorBlock.force_N`).

All randomness comes from the :class:`numpy.random.Generator` given at construction; per
sample exactly two standard normals are drawn (noise, drift increment), one ``(n, 2)``
array per block, so the stream - and therefore the output - does not depend on how the
samples are split into blocks. The chain itself is one compiled per-sample step
(:func:`sensor_sample`), which a rig's fast loop runs sample by sample; :meth:`ForceSensor.read`
runs it over a block.

A fault can be injected to rehearse how a run handles a broken sensor
(:meth:`ForceSensor.inject_fault`): from a given sample on, every reading is NaN, or
the last good reading repeated (a stalled converter).
"""

# Names carry their SI unit (sample_rate_Hz, force_N), capitals included.

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from numba import njit
from scipy import signal

from micropush.facts import SAMPLE_RATE_HZ

__all__ = [
    "ForceSensor",
    "ForceSensorParams",
    "SensorBlock",
    "sensor_sample",
]

#: Injectable sensor faults (``kind`` of :meth:`ForceSensor.inject_fault`).
FAULT_KINDS = ("nan", "stall")

# state: filter z0, z1, offset, samples read, last reading; parameters: b0, b1, b2, a1,
# a2, drift step, noise rms, sensitivity, lsb, lowest code, highest code, fault kind
# (0 none, 1 NaN, 2 stall), fault sample
_Z0, _Z1, _OFF, _N, _LAST = range(5)


@njit(cache=True)
def sensor_sample(f, z_noise, z_drift, st, p):
    """One sample of true tip force ``f`` (N) through the chain; returns the reading (N)."""
    y = p[0] * f + st[_Z0]
    st[_Z0] = p[1] * f - p[3] * y + st[_Z1]
    st[_Z1] = p[2] * f - p[4] * y
    st[_OFF] += p[5] * z_drift
    q = (y + st[_OFF] + p[6] * z_noise) * p[7] / p[8]
    if q != q:  # a non-finite force leaves the converter's output undefined
        out = math.nan
    else:
        code = float(round(min(max(q, p[9]), p[10])))
        out = code * p[8] / p[7]
    if p[11] != 0.0 and st[_N] >= p[12]:
        out = math.nan if p[11] == 1.0 else st[_LAST]
    st[_LAST] = out
    st[_N] += 1.0
    return out


@njit(cache=True)
def _sensor_block(f, z, st, p, out):
    for k in range(f.shape[0]):
        out[k] = sensor_sample(f[k], z[k, 0], z[k, 1], st, p)


FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ForceSensorParams:
    """Parameters of the simulated force sensor, all SI.

    Attributes:
        sensitivity_V_per_N: gain from tip force to amplifier output, V/N
            (0.27 V/µN = 0.27e6 V/N).
        noise_rms_N: standard deviation of the white force noise, N.
        bandwidth_Hz: -3 dB frequency of the 2nd-order Butterworth low-pass, Hz.
        adc_bits: resolution of the converter, bits.
        adc_range_V: the converter's input range is ±adc_range_V, V.
        offset_N: offset of the reading at zero force when the sensor is created, N.
        offset_drift_N_per_sqrt_s: random-walk density of the offset, N/√s.
        sample_rate_Hz: sample rate, Hz.
    """

    sensitivity_V_per_N: float = 0.27e6
    noise_rms_N: float = 0.05e-6
    bandwidth_Hz: float = 2000.0
    adc_bits: int = 16
    adc_range_V: float = 10.0
    offset_N: float = 0.3e-6
    offset_drift_N_per_sqrt_s: float = 0.01e-6
    sample_rate_Hz: float = SAMPLE_RATE_HZ

    def __post_init__(self) -> None:
        if not self.sensitivity_V_per_N > 0.0:
            raise ValueError("sensitivity_V_per_N must be > 0 V/N")
        if not self.noise_rms_N >= 0.0:
            raise ValueError("noise_rms_N must be >= 0 N")
        if not self.sample_rate_Hz > 0.0:
            raise ValueError("sample_rate_Hz must be > 0 Hz")
        if not 0.0 < self.bandwidth_Hz < 0.5 * self.sample_rate_Hz:
            raise ValueError("bandwidth_Hz must lie in (0, sample_rate_Hz / 2)")
        if not 1 <= self.adc_bits <= 32:
            raise ValueError("adc_bits must lie in [1, 32]")
        if not self.adc_range_V > 0.0:
            raise ValueError("adc_range_V must be > 0 V")
        if not np.isfinite(self.offset_N):
            raise ValueError("offset_N must be finite")
        if not self.offset_drift_N_per_sqrt_s >= 0.0:
            raise ValueError("offset_drift_N_per_sqrt_s must be >= 0 N/sqrt(s)")


@dataclass(frozen=True)
class SensorBlock:
    """One block of sensor output.

    Attributes:
        volts: the ADC reading, V, shape ``(n,)``; a multiple of the LSB.
        force_N: the ADC reading divided by the nominal sensitivity, N, shape ``(n,)``;
            still contains the offset (the host tares).
    """

    volts: FloatArray
    force_N: FloatArray


class ForceSensor:
    """The cantilever force sensor, sample by sample (see the module docstring).

    Args:
        params: the sensor parameters.
        rng: the generator all noise and drift is drawn from; give every device its own.

    ``state`` and ``coefficients`` are the arrays :func:`sensor_sample` takes; a rig's
    loop steps the sensor through them.
    """

    def __init__(self, params: ForceSensorParams, rng: np.random.Generator) -> None:
        self._params = params
        self._rng = rng
        b, a = signal.butter(2, params.bandwidth_Hz, btype="low", fs=params.sample_rate_Hz)
        self._lsb_V = 2.0 * params.adc_range_V / 2.0**params.adc_bits
        self._code_min = -(2.0 ** (params.adc_bits - 1))
        self._code_max = 2.0 ** (params.adc_bits - 1) - 1.0
        #: filter state (at rest at zero force), offset, samples read, last reading
        self.state = np.array([0.0, 0.0, float(params.offset_N), 0.0, 0.0])
        self.coefficients = np.array(
            [
                b[0],
                b[1],
                b[2],
                a[1] / a[0],
                a[2] / a[0],
                params.offset_drift_N_per_sqrt_s * math.sqrt(1.0 / params.sample_rate_Hz),
                params.noise_rms_N,
                params.sensitivity_V_per_N,
                self._lsb_V,
                self._code_min,
                self._code_max,
                0.0,
                0.0,
            ]
        )

    @property
    def params(self) -> ForceSensorParams:
        """The sensor parameters."""
        return self._params

    @property
    def sample_rate_Hz(self) -> float:
        """Sample rate, Hz."""
        return float(self._params.sample_rate_Hz)

    @property
    def noise_rms_N(self) -> float:
        """The stated RMS noise of a reading, N."""
        return float(self._params.noise_rms_N)

    @property
    def bandwidth_Hz(self) -> float:
        """The stated bandwidth of the sensor chain, Hz."""
        return float(self._params.bandwidth_Hz)

    @property
    def lsb_V(self) -> float:
        """Quantisation step of the ADC, V."""
        return self._lsb_V

    @property
    def lsb_N(self) -> float:
        """Quantisation step of the ADC expressed as force, N."""
        return self._lsb_V / self._params.sensitivity_V_per_N

    @property
    def full_scale_N(self) -> tuple[float, float]:
        """Lowest and highest force reading the ADC can produce, N."""
        s = self._params.sensitivity_V_per_N
        return (self._code_min * self._lsb_V / s, self._code_max * self._lsb_V / s)

    @property
    def offset_N(self) -> float:
        """The true current offset (constant plus drift) after the last sample, N.

        Simulation truth for diagnostics and tests; a real host cannot read this.
        """
        return float(self.state[_OFF])

    @property
    def n_samples(self) -> int:
        """Number of samples read so far."""
        return int(self.state[_N])

    def inject_fault(self, kind: Literal["nan", "stall"], at_sample: int) -> None:
        """From sample ``at_sample`` (counted from 0) on, read NaN or the last reading."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"fault kind must be one of {FAULT_KINDS}, got {kind!r}")
        self.coefficients[11] = 1.0 + FAULT_KINDS.index(kind)
        self.coefficients[12] = float(at_sample)

    def draws(self, n: int) -> FloatArray:
        """The standard normals of the next ``n`` samples, ``(n, 2)``: noise, drift."""
        return self._rng.standard_normal((n, 2))

    def read(self, true_force_N: npt.ArrayLike) -> SensorBlock:
        """Pass one block of true tip force through the sensor chain.

        Args:
            true_force_N: the force on the tip at each sample of the block, N, shape
                ``(n,)``; ``n`` may be zero.

        Returns:
            The ADC reading of each sample, in V and converted back to N.
        """
        f = np.ascontiguousarray(true_force_N, dtype=np.float64)
        if f.ndim != 1:
            raise ValueError(f"true_force_N must be one-dimensional, got shape {f.shape}")
        z = self.draws(f.shape[0])
        out = np.empty(f.shape[0])
        _sensor_block(f, z, self.state, self.coefficients, out)
        volts = np.rint(out * self._params.sensitivity_V_per_N / self._lsb_V) * self._lsb_V
        return SensorBlock(volts=volts, force_N=out)
