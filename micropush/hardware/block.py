"""What a rig delivers: timestamped blocks of samples, camera frames, device events.

A block holds only what a rig can measure: the force reading, the stage position as the
stage reports it, the camera frames that fell in the block and, where the rig's fast loop
runs the guards, the events it found and the force zero it used. Simulation truth never
travels in a block; it reaches the run record through a separate sink.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from micropush.events import Event

__all__ = ["Frame", "SampleBlock"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Frame:
    """One camera frame.

    Attributes:
        t: time the frame belongs to, s.
        vertices_m: the part's outline as the camera sees it, world frame, m, ``(k, 2)``.
        pose_estimate: ``(x, y, theta)`` estimated from the outline: area centroid, m, and
            the angle of the edge vertex 0 → vertex 1 against the x axis, rad, in (-π, π].
    """

    t: float
    vertices_m: FloatArray
    pose_estimate: tuple[float, float, float]


@dataclass(frozen=True)
class SampleBlock:
    """One block of samples, SI units.

    Attributes:
        first_sample: run-wide number of the block's first sample (0 for the first one).
        t: sample times, s, ``(n,)``.
        force: the force reading (not tared), N, ``(n,)``.
        stage: the stage position as the stage reports it, m, ``(n, 2)``.
        frames: camera frames delivered within the block.
        events: events found by the rig's own guard (device guards), in sample order,
            with run-wide sample numbers.
        zero: the force zero the rig's guard used at each sample, N (device guards).
    """

    first_sample: int
    t: FloatArray
    force: FloatArray
    stage: FloatArray
    frames: tuple[Frame, ...] = ()
    events: tuple[Event, ...] = ()
    zero: FloatArray | None = field(default=None)

    def __len__(self) -> int:
        return len(self.t)
