"""What a rig states about its force chain: the facts the detectors' levels and times
follow, from :meth:`micropush.spec.profile.ProfileSpec.sensor_facts` on every profile
kind and from a rig's force sensor (its ``facts``)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SAMPLE_RATE_HZ", "SensorFacts"]

#: The simulated rig's sample rate, Hz: the default of every profile, and of the parts of
#: the simulator and the detectors that are built without one (in tests, say).
SAMPLE_RATE_HZ = 10_000.0


@dataclass(frozen=True)
class SensorFacts:
    """What a rig states about its force channel (SI).

    Attributes:
        sample_rate_Hz: samples per second.
        noise_rms_N: the stated RMS noise of a reading, N.
        bandwidth_Hz: the -3 dB bandwidth of the force chain, Hz.
        stiffness_N_per_m: the cantilever's stiffness along its sensitive axis, N/m.
        drift_N_per_sqrt_s: the random-walk density of the reading's zero, N/sqrt(s).
    """

    sample_rate_Hz: float
    noise_rms_N: float
    bandwidth_Hz: float
    stiffness_N_per_m: float
    drift_N_per_sqrt_s: float = 0.0
