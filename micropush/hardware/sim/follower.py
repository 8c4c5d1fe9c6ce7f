"""A simulated cantilever and scene for a rig whose stages are real: the ``simulated``
force source.

A rig with real stages and no force sensor yet (a PI stage before the lab wires in its
cantilever) still runs experiments: :class:`FollowingSimulation` holds the pushing world
of the experiment's scene, the force sensor and the camera its source spec describes,
and steps them with the stage positions the controller recorded, sample by sample. The
world never moves the stage: the tip goes where the real stage went, and the force it
meets is what the simulated sensor reads. The world's truth goes to a sink, as the
simulated rig's does. It has the
:class:`~micropush.hardware.protocols.ForceSource` capability.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from micropush.facts import SensorFacts
from micropush.hardware.block import Frame
from micropush.hardware.sim.rig import (
    TruthSink,
    make_camera,
    make_sensor,
    object_names,
    truth_channels,
)
from micropush.hardware.sim.world import world_params
from micropush.mechanics.geometry import to_world
from micropush.mechanics.pushing import PushingWorld
from micropush.spec.profile import SimulatedSourceSpec

__all__ = ["FollowingSimulation"]

FloatArray = npt.NDArray[np.float64]


class FollowingSimulation:
    """The scene, sensor and camera of a ``simulated`` source, following a stage.

    Args:
        spec: the source's spec: its cantilever, sensor, contacts and camera.
        name: the rig's name.
        sample_rate_Hz: the rig's sample rate, Hz.
        experiment: the experiment whose ``scene`` is the truth.
        seed: the run's seed; world, sensor and camera draw from their own streams, as
            in the simulated rig.
        truth: where the world's truth goes (None: nowhere).
    """

    def __init__(
        self,
        spec: SimulatedSourceSpec,
        *,
        name: str,
        sample_rate_Hz: float,
        experiment: Any,
        seed: int,
        truth: TruthSink | None = None,
    ) -> None:
        profile = spec.simulated_profile(name, sample_rate_Hz)
        world_seq, sensor_seq, camera_seq, _ = np.random.SeedSequence(seed).spawn(4)
        self.name = name
        self.sample_rate_Hz = float(profile.sample_rate)
        self.dt = 1.0 / self.sample_rate_Hz
        self._facts = profile.sensor_facts()
        self.params = world_params(profile, experiment, seed)
        self.world = PushingWorld(self.params, np.random.default_rng(world_seq))
        self.sensor = make_sensor(profile, np.random.default_rng(sensor_seq))
        self.camera = make_camera(profile, np.random.default_rng(camera_seq))
        self._vertices = self.params.bodies[0].vertices
        self._names = object_names(experiment)
        self._truth = truth
        if truth is not None:
            truth.declare(truth_channels(self._names))

    @property
    def facts(self) -> SensorFacts:
        return self._facts

    @property
    def frame_rate_Hz(self) -> float | None:
        return None if self.camera is None else self.camera.frame_rate_Hz

    @property
    def start_xy(self) -> tuple[float, float] | None:
        return self.pusher_start

    def identify(self) -> str:
        return f"simulated cantilever following the stage (rig {self.name!r})"

    @property
    def pusher_start(self) -> tuple[float, float]:
        """Where the scene puts the tip at the start, m (the stage must be there)."""
        start = self.params.pusher_start
        return (float(start[0]), float(start[1]))

    def step(
        self, first_sample: int, base_xy_m: npt.ArrayLike
    ) -> tuple[FloatArray, tuple[Frame, ...]]:
        """Advance one sample per row of ``base_xy_m`` (the stage's positions, m,
        ``(n, 2)``), the first being run-wide sample ``first_sample``; returns the force
        readings (N, not tared) and the camera frames that fell in the block."""
        base = np.ascontiguousarray(np.asarray(base_xy_m, dtype=float).reshape(-1, 2))
        blk = self.world.step(base)
        spring = np.ascontiguousarray(blk.force[:, 1])
        force = self.sensor.read(spring).force_N
        frames: tuple[Frame, ...] = ()
        t0 = first_sample * self.dt
        if self.camera is not None:
            frames = tuple(
                self.camera.observe(
                    t0 + (k + 1) * self.dt, to_world(self._vertices, blk.poses[k, 0])
                )
                for k in self.camera.due(t0, len(base))
            )
        if self._truth is not None:
            rows: dict[str, np.ndarray] = {
                "force_true": spring,
                "stage_actual": base,
                "contact": blk.contact,
                "obstacle": blk.obstacle,
                "slipping": blk.slipping,
            }
            for b, name in enumerate(self._names):
                rows[f"pose_{name}"] = blk.poses[:, b, :]
            self._truth.append(rows)
        return force, frames
