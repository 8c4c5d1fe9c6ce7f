"""Simulated stepper-motor micrometer stages: straight-line moves, step counting, backlash.

Three positions are kept apart, because the paper's setup (001, sec. 2: resolution
0.6 µm, backlash 7 µm) tells them apart too:

``commanded``
    The ideal motion profile: a straight line in the plane from where the stage is
    commanded to be to the target, at constant speed (no acceleration phase; at this
    scale and speed it is a few steps), sampled at the end of each sample period and
    landing exactly on the target.
``reported``
    The commanded position counted in motor steps: floored to a multiple of the axis
    resolution measured from 0 (the step counter cannot see fractions of a step). A
    resolution of 0 disables quantisation. This is what the host reads.
``actual``
    The mechanical position of the carriage: the reported (motor) position passed through
    a play operator of total width ``backlash_m``. The carriage only moves when the motor
    pushes it against one flank of the dead band; a reversal loses exactly ``backlash_m``
    of motion. At start the engagement is centred, so the very first move in either
    direction loses half the backlash.

The play operator is a sequential recurrence, so it runs in a small numba kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from micropush.errors import HardwareError, SafetyViolation

__all__ = [
    "StageAxis",
    "StageAxisParams",
    "StageAxisSnapshot",
    "StageBlock",
    "XYStage",
    "XYStageSnapshot",
]

FloatArray = npt.NDArray[np.float64]

# Tolerance, in steps, of the step-counting floor: absorbs the rounding of the division
# so that a position that is an exact multiple of the resolution counts as that step.
_STEP_TOLERANCE = 1e-9


@numba.njit(cache=True)
def _play_kernel(u: FloatArray, y0: float, half_width: float, out: FloatArray) -> float:
    """Play (backlash) operator: ``y_k = min(max(y_{k-1}, u_k - h), u_k + h)``.

    Args:
        u: the input (motor) positions, m.
        y0: the output (carriage) position before the first sample, m.
        half_width: half of the total backlash, m.
        out: filled with the output positions, m.

    Returns:
        The output after the last sample, m.
    """
    y = y0
    for k in range(u.shape[0]):
        lo = u[k] - half_width
        hi = u[k] + half_width
        if y < lo:
            y = lo
        elif y > hi:
            y = hi
        out[k] = y
    return y


@dataclass(frozen=True)
class StageAxisParams:
    """Parameters of one stage axis, all SI.

    Attributes:
        resolution_m: motor step as seen by the step counter, m (0 = no quantisation).
        backlash_m: total play between motor and carriage, m.
        max_speed_m_per_s: highest speed of this axis, m/s.
        travel_m: lowest and highest allowed position, m.
    """

    resolution_m: float = 0.6e-6
    backlash_m: float = 7e-6
    max_speed_m_per_s: float = 2e-3
    travel_m: tuple[float, float] = (-5e-3, 5e-3)

    def __post_init__(self) -> None:
        if not self.resolution_m >= 0.0:
            raise ValueError("resolution_m must be >= 0 m")
        if not self.backlash_m >= 0.0:
            raise ValueError("backlash_m must be >= 0 m")
        if not (self.max_speed_m_per_s > 0.0 and np.isfinite(self.max_speed_m_per_s)):
            raise ValueError("max_speed_m_per_s must be a finite value > 0 m/s")
        lo, hi = self.travel_m
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError("travel_m must be (low, high) with low < high, m")


@dataclass(frozen=True)
class StageAxisSnapshot:
    """The complete state of a :class:`StageAxis`."""

    commanded_m: float
    reported_m: float
    actual_m: float


class StageAxis:
    """One axis: travel limits, step counting and backlash.

    The motion profile is not made here but by :class:`XYStage`, which drives its two axes
    with a common straight-line profile; an axis turns commanded positions into reported
    and actual ones and carries the backlash state across blocks.

    Args:
        params: the axis parameters.
        start_m: commanded position at start, m; the carriage starts centred in the play.
        name: the axis name used in messages, e.g. ``"x"``.

    Raises:
        SafetyViolation: ``start_m`` is outside the travel.
    """

    def __init__(self, params: StageAxisParams, start_m: float, name: str = "axis") -> None:
        self._params = params
        self._name = name
        self.check_travel(start_m)
        self._commanded = float(start_m)
        self._reported = float(self.quantise(np.array([self._commanded]))[0])
        self._actual = self._reported

    @property
    def params(self) -> StageAxisParams:
        """The axis parameters."""
        return self._params

    @property
    def name(self) -> str:
        """The axis name."""
        return self._name

    @property
    def position_commanded(self) -> float:
        """Commanded position after the last sample, m."""
        return self._commanded

    @property
    def position_reported(self) -> float:
        """Step-counted position after the last sample, m."""
        return self._reported

    @property
    def position_actual(self) -> float:
        """Mechanical (carriage) position after the last sample, m."""
        return self._actual

    def check_travel(self, target_m: float) -> None:
        """Raise if ``target_m`` is outside the travel (or not a finite number).

        Raises:
            SafetyViolation: naming the axis, the target and the travel, in µm.
        """
        lo, hi = self._params.travel_m
        if not lo <= target_m <= hi:
            raise SafetyViolation(
                f"stage axis {self._name}: target {target_m * 1e6:.3f} um is outside "
                f"the travel [{lo * 1e6:.3f}, {hi * 1e6:.3f}] um"
            )

    def quantise(self, commanded_m: FloatArray) -> FloatArray:
        """Step counting: floor to a multiple of the resolution measured from 0, m."""
        res = self._params.resolution_m
        c = np.asarray(commanded_m, dtype=np.float64)
        if res == 0.0:
            return c.copy()
        return np.floor(c / res + _STEP_TOLERANCE) * res

    def follow(self, commanded_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Drive the axis through one block of commanded positions.

        Args:
            commanded_m: commanded position at the end of each sample, m, shape ``(n,)``.

        Returns:
            ``(reported, actual)``, each m, shape ``(n,)``.
        """
        c = np.ascontiguousarray(commanded_m, dtype=np.float64)
        reported = self.quantise(c)
        actual = np.empty_like(reported)
        if c.shape[0] == 0:
            return reported, actual
        self._actual = float(
            _play_kernel(reported, self._actual, 0.5 * self._params.backlash_m, actual)
        )
        self._commanded = float(c[-1])
        self._reported = float(reported[-1])
        return reported, actual

    def snapshot(self) -> StageAxisSnapshot:
        """Save the complete state."""
        return StageAxisSnapshot(self._commanded, self._reported, self._actual)

    def restore(self, snapshot: object) -> None:
        """Return to a state saved by :meth:`snapshot`."""
        if not isinstance(snapshot, StageAxisSnapshot):
            raise TypeError(f"expected a StageAxisSnapshot, got {type(snapshot).__name__}")
        self._commanded = snapshot.commanded_m
        self._reported = snapshot.reported_m
        self._actual = snapshot.actual_m


@dataclass(frozen=True)
class StageBlock:
    """One block of stage output; positions in m, shape ``(n, 2)``, columns x, y.

    Attributes:
        commanded: the ideal straight-line profile at the end of each sample.
        reported: the step-counted position (what the host reads).
        actual: the mechanical position after backlash.
        moving: whether a move is still under way after the block.
    """

    commanded: FloatArray
    reported: FloatArray
    actual: FloatArray
    moving: bool


@dataclass(frozen=True)
class XYStageSnapshot:
    """The complete state of an :class:`XYStage`."""

    x: StageAxisSnapshot
    y: StageAxisSnapshot
    commanded_m: tuple[float, float]
    move_start_m: tuple[float, float]
    target_m: tuple[float, float]
    speed_m_per_s: float
    distance_m: float
    moving: bool
    samples_in_move: int
    elapsed_base_s: float
    dt_s: float


class XYStage:
    """Two stage axes driven along straight lines in the plane.

    A move runs from the current commanded position to the target at one path speed,
    the requested speed lowered if needed so that no axis exceeds its own maximum
    (both axis speeds are scaled together, so the path stays straight). The move starts
    with the next sample, at full speed, and ends exactly on the target.

    Args:
        x_params: parameters of the x axis.
        y_params: parameters of the y axis.
        start_xy: commanded position at start, m.

    Raises:
        SafetyViolation: the start is outside the travel of an axis.
    """

    def __init__(
        self,
        x_params: StageAxisParams,
        y_params: StageAxisParams,
        start_xy: tuple[float, float],
    ) -> None:
        self._axes = (
            StageAxis(x_params, float(start_xy[0]), name="x"),
            StageAxis(y_params, float(start_xy[1]), name="y"),
        )
        self._commanded: FloatArray = np.array([float(start_xy[0]), float(start_xy[1])])
        self._move_start: FloatArray = self._commanded.copy()
        self._target: FloatArray = self._commanded.copy()
        self._speed = 0.0
        self._distance = 0.0
        self._moving = False
        # Time into the move is elapsed_base + samples_in_move * dt; the base only becomes
        # non-zero when dt changes mid-move, so that with a constant dt the time is an
        # exact integer multiple of dt whatever the block sizes.
        self._k = 0
        self._elapsed_base = 0.0
        self._dt = 0.0

    @property
    def axes(self) -> tuple[StageAxis, StageAxis]:
        """The x and y axes."""
        return self._axes

    @property
    def target(self) -> tuple[float, float]:
        """Target of the current (or last) move, m; the halt position after :meth:`stop`."""
        return (float(self._target[0]), float(self._target[1]))

    @property
    def speed_m_per_s(self) -> float:
        """Path speed of the current move after clipping to the axis limits, m/s."""
        return self._speed

    @property
    def position_commanded(self) -> tuple[float, float]:
        """Commanded position after the last sample, m."""
        return (float(self._commanded[0]), float(self._commanded[1]))

    @property
    def position_reported(self) -> tuple[float, float]:
        """Step-counted position after the last sample, m."""
        return (self._axes[0].position_reported, self._axes[1].position_reported)

    @property
    def position_actual(self) -> tuple[float, float]:
        """Mechanical position after the last sample, m."""
        return (self._axes[0].position_actual, self._axes[1].position_actual)

    def position(self) -> tuple[float, float]:
        """The position the host reads (the step-counted one), m."""
        return self.position_reported

    def is_moving(self) -> bool:
        """Whether a move is under way."""
        return self._moving

    def move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> None:
        """Start a straight-line move to ``target_xy``, replacing any move under way.

        Args:
            target_xy: target position, m.
            speed_m_per_s: requested path speed, m/s; lowered so that no axis exceeds its
                maximum speed.

        Raises:
            SafetyViolation: the target is outside the travel of an axis (checked before
                anything changes).
            HardwareError: the speed is not a finite positive number.
        """
        target = np.array([float(target_xy[0]), float(target_xy[1])])
        for axis, t in zip(self._axes, target, strict=True):
            axis.check_travel(float(t))
        if not (np.isfinite(speed_m_per_s) and speed_m_per_s > 0.0):
            raise HardwareError(f"stage: speed must be finite and > 0 m/s, got {speed_m_per_s}")
        start = self._commanded.copy()
        delta = target - start
        distance = float(np.hypot(delta[0], delta[1]))
        speed = float(speed_m_per_s)
        for axis, d in zip(self._axes, delta, strict=True):
            if d != 0.0:
                speed = min(speed, axis.params.max_speed_m_per_s * distance / abs(float(d)))
        self._move_start = start
        self._target = target
        self._distance = distance
        self._speed = speed
        self._moving = distance > 0.0
        self._k = 0
        self._elapsed_base = 0.0
        self._dt = 0.0

    def samples_to_target(self, dt: float) -> int | None:
        """Samples of ``dt`` s until the move under way arrives (``None`` if not moving).

        Uses the same arithmetic as :meth:`step`, so stepping exactly this many samples
        ends the move on its last one.
        """
        if not self._moving:
            return None
        base = self._elapsed_base + self._k * self._dt if dt != self._dt else self._elapsed_base
        k0 = 0 if dt != self._dt else self._k
        j = max(1, math.ceil((self._distance / self._speed - base) / dt - k0 - 1e-9))
        while j > 1 and self._speed * (base + (k0 + j - 1) * dt) >= self._distance:
            j -= 1
        while self._speed * (base + (k0 + j) * dt) < self._distance:
            j += 1
        return j

    @property
    def move_duration_s(self) -> float:
        """Duration (s) of the current move at its (clipped) speed; 0 when idle."""
        return self._distance / self._speed if self._moving else 0.0

    def stop(self) -> None:
        """Halt: from the next sample on, the commanded position stays where it is now."""
        if self._moving:
            self._target = self._commanded.copy()
            self._moving = False

    def step(self, n: int, dt: float) -> StageBlock:
        """Advance the stage by ``n`` samples of ``dt`` seconds each.

        Args:
            n: number of samples (may be 0).
            dt: sample period, s.

        Returns:
            The commanded, reported and actual positions at the end of each sample.
        """
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        if self._moving:
            if dt != self._dt:
                self._elapsed_base += self._k * self._dt
                self._k = 0
                self._dt = float(dt)
            ks = self._k + np.arange(1, n + 1, dtype=np.float64)
            path = self._speed * (self._elapsed_base + ks * dt)
            reached = path >= self._distance
            frac = path / self._distance
            commanded = np.where(
                reached[:, None],
                self._target[None, :],
                self._move_start[None, :] + frac[:, None] * (self._target - self._move_start),
            )
            self._k += n
            if n > 0 and bool(reached[-1]):
                self._moving = False
        else:
            commanded = np.repeat(self._commanded[None, :], n, axis=0)
        if n > 0:
            self._commanded = commanded[-1].copy()
        reported = np.empty((n, 2))
        actual = np.empty((n, 2))
        for i, axis in enumerate(self._axes):
            reported[:, i], actual[:, i] = axis.follow(commanded[:, i])
        return StageBlock(
            commanded=commanded, reported=reported, actual=actual, moving=self._moving
        )

    def snapshot(self) -> XYStageSnapshot:
        """Save the complete state."""
        return XYStageSnapshot(
            x=self._axes[0].snapshot(),
            y=self._axes[1].snapshot(),
            commanded_m=self.position_commanded,
            move_start_m=(float(self._move_start[0]), float(self._move_start[1])),
            target_m=self.target,
            speed_m_per_s=self._speed,
            distance_m=self._distance,
            moving=self._moving,
            samples_in_move=self._k,
            elapsed_base_s=self._elapsed_base,
            dt_s=self._dt,
        )

    def restore(self, snapshot: object) -> None:
        """Return to a state saved by :meth:`snapshot`."""
        if not isinstance(snapshot, XYStageSnapshot):
            raise TypeError(f"expected an XYStageSnapshot, got {type(snapshot).__name__}")
        self._axes[0].restore(snapshot.x)
        self._axes[1].restore(snapshot.y)
        self._commanded = np.array(snapshot.commanded_m)
        self._move_start = np.array(snapshot.move_start_m)
        self._target = np.array(snapshot.target_m)
        self._speed = snapshot.speed_m_per_s
        self._distance = snapshot.distance_m
        self._moving = snapshot.moving
        self._k = snapshot.samples_in_move
        self._elapsed_base = snapshot.elapsed_base_s
        self._dt = snapshot.dt_s
