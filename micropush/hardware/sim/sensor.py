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
samples are split into blocks.
"""

# Names carry their SI unit (sample_rate_Hz, force_N), capitals included.

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import signal

__all__ = ["ForceSensor", "ForceSensorParams", "ForceSensorSnapshot", "SensorBlock"]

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
    sample_rate_Hz: float = 10_000.0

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


@dataclass(frozen=True)
class ForceSensorSnapshot:
    """The complete state of a :class:`ForceSensor` (see :meth:`ForceSensor.snapshot`)."""

    filter_state: tuple[float, ...]
    offset_N: float
    n_samples: int
    rng_state: dict[str, Any]


class ForceSensor:
    """Block-wise simulation of the cantilever force sensor.

    Args:
        params: the sensor parameters.
        rng: the generator all noise and drift is drawn from. Give every device its own
            generator: :meth:`restore` rewinds the generator it was given.
    """

    def __init__(self, params: ForceSensorParams, rng: np.random.Generator) -> None:
        self._params = params
        self._rng = rng
        b, a = signal.butter(2, params.bandwidth_Hz, btype="low", fs=params.sample_rate_Hz)
        self._b: FloatArray = np.asarray(b, dtype=np.float64)
        self._a: FloatArray = np.asarray(a, dtype=np.float64)
        # At rest at zero force: the direct-form-II-transposed state is zero.
        self._zi: FloatArray = np.zeros(max(len(a), len(b)) - 1)
        self._offset_N = float(params.offset_N)
        self._n_samples = 0
        self._drift_step_N = params.offset_drift_N_per_sqrt_s * np.sqrt(1.0 / params.sample_rate_Hz)
        self._lsb_V = 2.0 * params.adc_range_V / 2.0**params.adc_bits
        self._code_min = -(2.0 ** (params.adc_bits - 1))
        self._code_max = 2.0 ** (params.adc_bits - 1) - 1.0

    @property
    def params(self) -> ForceSensorParams:
        """The sensor parameters."""
        return self._params

    @property
    def sample_rate_Hz(self) -> float:
        """Sample rate, Hz."""
        return float(self._params.sample_rate_Hz)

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
        return self._offset_N

    @property
    def n_samples(self) -> int:
        """Number of samples read so far."""
        return self._n_samples

    def read(self, true_force_N: npt.ArrayLike) -> SensorBlock:
        """Pass one block of true tip force through the sensor chain.

        Args:
            true_force_N: the force on the tip at each sample of the block, N, shape
                ``(n,)``; ``n`` may be zero.

        Returns:
            The ADC reading of each sample, in V and converted back to N.
        """
        f = np.asarray(true_force_N, dtype=np.float64)
        if f.ndim != 1:
            raise ValueError(f"true_force_N must be one-dimensional, got shape {f.shape}")
        n = f.shape[0]
        p = self._params
        z = self._rng.standard_normal((n, 2))
        if n == 0:
            empty = np.zeros(0)
            return SensorBlock(volts=empty, force_N=empty.copy())

        # 1. cantilever + bridge + amplifier low-pass, state carried in zi.
        filtered, self._zi = signal.lfilter(self._b, self._a, f, zi=self._zi)

        # 2. offset: random walk integrated per sample. Prepending the carried value makes
        #    the running sum sequential from it, so any split into blocks is bit-identical.
        walk = np.empty(n + 1)
        walk[0] = self._offset_N
        walk[1:] = self._drift_step_N * z[:, 1]
        offset = np.cumsum(walk)[1:]
        self._offset_N = float(offset[-1])

        # 3. broadband noise, 4. gain to volts.
        volts_in = (filtered + offset + p.noise_rms_N * z[:, 0]) * p.sensitivity_V_per_N

        # 5. ADC: nearest code, clipped to the converter's code range.
        codes = np.clip(np.rint(volts_in / self._lsb_V), self._code_min, self._code_max)
        volts = codes * self._lsb_V
        self._n_samples += n
        return SensorBlock(volts=volts, force_N=volts / p.sensitivity_V_per_N)

    def snapshot(self) -> ForceSensorSnapshot:
        """Save the complete state, the generator's bit-generator state included."""
        return ForceSensorSnapshot(
            filter_state=tuple(float(v) for v in self._zi),
            offset_N=self._offset_N,
            n_samples=self._n_samples,
            rng_state=copy.deepcopy(self._rng.bit_generator.state),
        )

    def restore(self, snapshot: object) -> None:
        """Return to a state saved by :meth:`snapshot` (rewinds the generator too)."""
        if not isinstance(snapshot, ForceSensorSnapshot):
            raise TypeError(f"expected a ForceSensorSnapshot, got {type(snapshot).__name__}")
        self._zi = np.array(snapshot.filter_state, dtype=np.float64)
        self._offset_N = snapshot.offset_N
        self._n_samples = snapshot.n_samples
        self._rng.bit_generator.state = copy.deepcopy(snapshot.rng_state)
