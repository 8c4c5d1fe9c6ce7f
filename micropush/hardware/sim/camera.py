"""Simulated top-view camera: frame timing on the sample grid, pixel noise, pose estimate.

The camera runs at ``frame_rate_Hz`` (30 Hz, paper 000) while forces and stages run at
``sample_rate_Hz`` (10 kHz). Frame ``m`` is exposed at ``t = m / frame_rate_Hz`` (from
t = 0) and delivered at the first sample whose time ``j / sample_rate_Hz`` is at or after
it. The mapping is computed in exact rational arithmetic from the global sample index,
so which samples carry a frame does not depend on how the run is cut into blocks.

A frame sees the workpiece polygon's vertices, each coordinate disturbed by independent
Gaussian noise of ``pixel_noise_px * pixel_size_m`` (standard deviation, m), and derives a
pose estimate from the noisy vertices: the area centroid and the angle of the first edge.
"""

# Names carry their SI unit (sample_rate_Hz, force_N), capitals included.

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import numpy.typing as npt

from micropush.errors import MechanicsError
from micropush.facts import SAMPLE_RATE_HZ
from micropush.hardware.block import Frame

__all__ = ["Camera", "CameraParams", "pose_from_vertices"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

# How far (in samples) a block start time may be from the sample grid.
_GRID_TOLERANCE = 1e-6


@dataclass(frozen=True)
class CameraParams:
    """Parameters of the simulated camera, all SI.

    Attributes:
        frame_rate_Hz: frames per second, Hz.
        pixel_size_m: size of one pixel in the object plane, m.
        pixel_noise_px: standard deviation of a vertex coordinate, pixels.
        sample_rate_Hz: rate of the sample grid the frames are delivered on, Hz.
    """

    frame_rate_Hz: float = 30.0
    pixel_size_m: float = 2e-6
    pixel_noise_px: float = 0.3
    sample_rate_Hz: float = SAMPLE_RATE_HZ

    def __post_init__(self) -> None:
        if not (self.frame_rate_Hz > 0.0 and np.isfinite(self.frame_rate_Hz)):
            raise ValueError("frame_rate_Hz must be a finite value > 0 Hz")
        if not (self.sample_rate_Hz > 0.0 and np.isfinite(self.sample_rate_Hz)):
            raise ValueError("sample_rate_Hz must be a finite value > 0 Hz")
        if self.frame_rate_Hz > self.sample_rate_Hz:
            raise ValueError("frame_rate_Hz must not exceed sample_rate_Hz")
        if not self.pixel_size_m > 0.0:
            raise ValueError("pixel_size_m must be > 0 m")
        if not self.pixel_noise_px >= 0.0:
            raise ValueError("pixel_noise_px must be >= 0 px")

    @property
    def noise_m(self) -> float:
        """Standard deviation of one vertex coordinate, m."""
        return self.pixel_noise_px * self.pixel_size_m


def pose_from_vertices(vertices_m: npt.ArrayLike) -> tuple[float, float, float]:
    """Pose of a polygon: area centroid and orientation of its first edge.

    Args:
        vertices_m: the polygon's vertices in order (either sense), m, shape ``(k, 2)``,
            ``k >= 3``.

    Returns:
        ``(x, y, theta)``: centroid, m, and the angle of the edge vertex 0 → vertex 1
        against the x axis, rad, wrapped to (-π, π].

    Raises:
        MechanicsError: fewer than 3 vertices, or zero area.
    """
    v = np.asarray(vertices_m, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise MechanicsError(f"a polygon needs (k >= 3, 2) vertices, got shape {v.shape}")
    # Shoelace relative to the vertex mean, so that the products stay small.
    ref = v.mean(axis=0)
    p = v - ref
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area2 = float(cross.sum())
    if area2 == 0.0 or not np.isfinite(area2):
        raise MechanicsError("the polygon has zero (or undefined) area")
    cx = float(((p[:, 0] + q[:, 0]) * cross).sum() / (3.0 * area2)) + float(ref[0])
    cy = float(((p[:, 1] + q[:, 1]) * cross).sum() / (3.0 * area2)) + float(ref[1])
    edge = v[1] - v[0]
    theta = math.atan2(float(edge[1]), float(edge[0]))
    if theta <= -math.pi:
        theta = math.pi
    return (cx, cy, theta)


class Camera:
    """Frame timing and noisy observation of the workpiece polygon.

    Args:
        params: the camera parameters.
        rng: the generator the pixel noise is drawn from. Give every device its own
            generator: :meth:`restore` rewinds the generator it was given.
    """

    def __init__(self, params: CameraParams, rng: np.random.Generator) -> None:
        self._params = params
        self._rng = rng
        # Frames per sample, exact (a float converts to a Fraction without loss).
        self._ratio = Fraction(params.frame_rate_Hz) / Fraction(params.sample_rate_Hz)
        self._n_frames = 0

    @property
    def params(self) -> CameraParams:
        """The camera parameters."""
        return self._params

    @property
    def frame_rate_Hz(self) -> float:
        """Frame rate, Hz."""
        return float(self._params.frame_rate_Hz)

    @property
    def n_frames(self) -> int:
        """Number of frames observed so far."""
        return self._n_frames

    def _first_index(self, t0_s: float) -> int:
        fs = self._params.sample_rate_Hz
        j0 = round(t0_s * fs)
        if abs(t0_s * fs - j0) > _GRID_TOLERANCE:
            raise ValueError(f"block start {t0_s!r} s is not on the {fs} Hz sample grid")
        return int(j0)

    def due(self, t0_s: float, n: int) -> IntArray:
        """Samples of a block at which a frame is delivered.

        Args:
            t0_s: time of the block's first sample, s; must lie on the sample grid
                (``j0 / sample_rate_Hz`` for an integer ``j0``).
            n: number of samples in the block.

        Returns:
            Indices within the block (0 … n-1), ascending: sample ``i`` carries frame ``m``
            when ``(j0 + i - 1) / fs < m / frame_rate <= (j0 + i) / fs`` (frame 0 at sample 0).
        """
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        j0 = self._first_index(t0_s)
        out: list[int] = []
        # The first frame not delivered before j0: ceil(m / ratio) >= j0 <=> m > (j0-1)·ratio.
        m = max(0, math.floor((j0 - 1) * self._ratio) + 1)
        while True:
            j = math.ceil(m / self._ratio)
            if j >= j0 + n:
                break
            out.append(j - j0)
            m += 1
        return np.array(out, dtype=np.int64)

    def observe(self, t: float, vertices_world: npt.ArrayLike) -> Frame:
        """Take one frame of the polygon.

        Args:
            t: time of the frame, s.
            vertices_world: true polygon vertices in the world frame, m, shape ``(k, 2)``.

        Returns:
            The frame with noisy vertices and the pose estimated from them.

        Raises:
            MechanicsError: the polygon is degenerate (fewer than 3 vertices, zero area).
        """
        v = np.asarray(vertices_world, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2:
            raise MechanicsError(f"vertices must have shape (k, 2), got {v.shape}")
        noisy = v + self._params.noise_m * self._rng.standard_normal(v.shape)
        self._n_frames += 1
        return Frame(t=float(t), vertices_m=noisy, pose_estimate=pose_from_vertices(noisy))

    def frames(
        self,
        t0_s: float,
        n: int,
        vertices_world_fn: Callable[[int], npt.ArrayLike],
    ) -> list[Frame]:
        """Observe every frame due in a block.

        Args:
            t0_s: time of the block's first sample, s (on the sample grid).
            n: number of samples in the block.
            vertices_world_fn: maps an index within the block to the true vertices at that
                sample, m, shape ``(k, 2)``.

        Returns:
            One frame per due sample, each stamped with that sample's time, s.
        """
        j0 = self._first_index(t0_s)
        fs = self._params.sample_rate_Hz
        return [
            self.observe((j0 + int(i)) / fs, vertices_world_fn(int(i))) for i in self.due(t0_s, n)
        ]
