"""``micropush check-profile``: reach a profile's rig, identify each device, read each sensor.

The check opens the rig as a run does (every device connects within the rig's timeout;
all failures are reported together), asks each device who it is (a device with an
``identify()`` says; others are named by their type), reads a short block and reports
what the sensors gave: the force reading's mean and noise against the noise the sensor
states, the stage's position, the camera's frames. Nothing moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from micropush.errors import ConnectionFailed, MicropushError
from micropush.hardware.registry import make_rig

__all__ = ["DeviceCheck", "ProfileCheck", "check_profile"]


@dataclass(frozen=True)
class DeviceCheck:
    """One device: whether it answered, who it says it is, or what went wrong."""

    name: str
    ok: bool
    identity: str


@dataclass
class ProfileCheck:
    """What :func:`check_profile` found; ``ok`` when every device answered and every
    reading is finite."""

    profile: str
    kind: str
    link: str
    devices: list[DeviceCheck] = field(default_factory=list)
    readings: dict[str, float | int | str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(d.ok for d in self.devices) and not self.problems

    def lines(self) -> list[str]:
        """The report, a line per finding."""
        out = [f"profile {self.profile!r} ({self.kind}): {self.link}"]
        for d in self.devices:
            out.append(f"  {d.name}: {'ok' if d.ok else 'FAILED'}: {d.identity}")
        for key, value in self.readings.items():
            out.append(f"  {key}: {value}")
        out += [f"  problem: {p}" for p in self.problems]
        out.append("ok" if self.ok else "FAILED")
        return out


def check_profile(
    profile: Any, experiment: Any, *, seed: int = 0, read_s: float = 0.2
) -> ProfileCheck:
    """Open the rig of ``profile`` (a simulated one plays ``experiment``'s scene), identify
    its devices and read ``read_s`` seconds of samples; never raises for a rig that
    cannot be reached: the report says so."""
    report = ProfileCheck(profile.name, profile.kind, profile.link())
    rig = make_rig(profile, experiment, seed)
    try:
        rig.open()
    except ConnectionFailed as e:
        failed = e.errors
        for name in rig.devices():
            err = failed.get(name)
            text = (str(err) or type(err).__name__) if err is not None else "answered"
            report.devices.append(DeviceCheck(name, err is None, text))
        rig.close()
        return report
    try:
        for name, device in rig.devices().items():
            report.devices.append(DeviceCheck(name, True, device.identify()))
        n = max(1, round(read_s * rig.sample_rate_Hz))
        blk = rig.read(n)
        force = np.asarray(blk.force, dtype=float)
        stage = np.asarray(blk.stage, dtype=float)
        r = report.readings
        r["samples"] = len(blk)
        r["sample_rate_Hz"] = rig.sample_rate_Hz
        if len(blk) > 1:
            steps = np.diff(np.asarray(blk.t, dtype=float))
            r["sample_interval_ms"] = f"{1e3 * float(np.median(steps)):.4g}"
        if not np.all(np.isfinite(force)):
            report.problems.append("the force reading is not finite")
        else:
            r["force_mean_uN"] = f"{1e6 * float(force.mean()):.4g}"
            stated = rig.force.facts.noise_rms_N
            measured = float(force.std())
            r["force_noise_uN"] = f"{1e6 * measured:.4g} (stated {1e6 * stated:.4g})"
            if stated > 0 and measured > 5 * stated:
                report.problems.append(
                    f"the force noise is {measured / stated:.1f} times what the sensor states"
                )
        if not np.all(np.isfinite(stage)):
            report.problems.append("the stage position is not finite")
        else:
            x, y = stage[-1]
            r["stage_um"] = f"x={1e6 * x:.3f} y={1e6 * y:.3f}"
        if rig.camera is not None:
            r["camera_frames"] = len(blk.frames)
            expected = read_s * rig.camera.frame_rate_Hz
            if len(blk.frames) < math.floor(0.5 * expected):
                report.problems.append(
                    f"the camera gave {len(blk.frames)} frames in {read_s:g} s "
                    f"(expected about {expected:.0f})"
                )
        r["guard"] = f"on the {rig.guard.site}, {1e3 * rig.guard.latency_s:.4g} ms"
    except MicropushError as e:
        report.problems.append(str(e))
    finally:
        rig.close()
    return report
