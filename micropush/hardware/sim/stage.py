"""Simulated xy stages: a trajectory generator, step counting, backlash and a servo.

Each sample passes through the same chain a real positioning stage has (paper 001,
sec. 2: a stepper-motor micrometer stage with 0.6 µm resolution and 7 µm backlash; a
piezo stage with a capacitive sensor):

``setpoint``
    The trajectory generator's output: a straight line in the plane from where the
    stage is commanded to be to the target, with a trapezoidal speed profile (it speeds
    up and slows down at ``acceleration_m_per_s2``, and lands exactly on the target). A
    stop makes it slow down at the same rate from where it is. A streamed move
    (:meth:`XYStage.stream`) instead follows a commanded velocity, or a commanded point,
    each axis changing its velocity by at most its own acceleration per sample, the
    speed never above the stream's bound; it ends at its duration, on a stop, on
    leaving its travel box, or when no command came for its timeout.
``steps``
    The setpoint counted in motor steps: floored to a multiple of the axis resolution
    measured from 0 (a resolution of 0 disables it).
``play``
    The steps through a play operator of total width ``backlash_m`` (the dead band
    between motor and carriage; a reversal loses exactly the backlash, and at start
    the engagement is centred).
``actual``
    The carriage: a closed-loop first-order response of ``bandwidth_Hz`` to the play
    output. So a step of the setpoint reaches the carriage over a few milliseconds, not
    within one sample.
``reported``
    What the host reads: the step count (``readout="steps"``, a stepper stage without an
    encoder) or the carriage measured by a position sensor of the axis resolution
    (``readout="sensor"``).

The per-sample step (:func:`stage_sample`) is compiled, so a rig's fast loop can run it
with the mechanics, the sensor and the guards sample by sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from numba import njit

from micropush.errors import HardwareError, SafetyViolation
from micropush.slots import pack, slots

__all__ = [
    "ARRIVED",
    "AXIS_PARAMS",
    "AXIS_STATE",
    "STOPPED",
    "TRAJECTORY",
    "WHY_DURATION",
    "WHY_NONE",
    "WHY_SILENCE",
    "WHY_TRAVEL",
    "StageAxisParams",
    "StageBlock",
    "XYStage",
    "stage_sample",
]

FloatArray = npt.NDArray[np.float64]

#: How a trajectory ended, as :func:`stage_sample` reports it.
ARRIVED, STOPPED = 1, 2
#: Why a streamed trajectory ended (``traj[_WHY]``): stopped by the host, its duration,
#: it left its travel box, no command for its timeout.
WHY_NONE, WHY_DURATION, WHY_TRAVEL, WHY_SILENCE = 0, 1, 2, 3

# Tolerance, in steps, of the step-counting floor: a position that is an exact multiple
# of the resolution counts as that step despite the rounding of the division.
_STEP_TOLERANCE = 1e-9

#: The trajectory's state: moving, start x/y, target x/y, distance, speed, acceleration,
#: path position, path speed, stopping; a stream's: streaming, velocity x/y, command x/y,
#: command mode (0 velocity, 1 point), samples since the last command, timeout and
#: samples left (samples), box (x min, x max, y min, y max), why it ended, the x and y
#: accelerations.
TRAJECTORY = slots(
    "Trajectory",
    "moving sx sy tx ty dist vmax acc s v stopping stream vx vy cx cy cmode silent timeout "
    "left bx0 bx1 by0 by1 why accx accy",
)
#: Each axis' state: setpoint, steps, play, actual (the carriage), reported.
AXIS_STATE = slots("AxisState", "setpoint steps play actual reported")
#: Each axis' parameters: resolution, half backlash, servo coefficient per sample,
#: readout (0 steps, 1 sensor).
AXIS_PARAMS = slots("AxisParams", "resolution half servo readout")

(
    _MOVING,
    _SX,
    _SY,
    _TX,
    _TY,
    _DIST,
    _VMAX,
    _ACC,
    _S,
    _V,
    _STOPPING,
    _STREAM,
    _VX,
    _VY,
    _CX,
    _CY,
    _CMODE,
    _SILENT,
    _TIMEOUT,
    _LEFT,
    _BX0,
    _BX1,
    _BY0,
    _BY1,
    _WHY,
    _ACCX,
    _ACCY,
) = TRAJECTORY
_TRAJ_SLOTS = len(TRAJECTORY)
_SET, _STEPS, _PLAY, _ACT, _REP = AXIS_STATE
_RES, _HALF, _SERVO, _READ = AXIS_PARAMS


@njit(cache=True, inline="always")
def _quantise(x, res):
    if res == 0.0:
        return x
    return math.floor(x / res + _STEP_TOLERANCE) * res


@njit(cache=True, inline="always")
def _stream_sample(traj, ax, dt, stop):
    """One sample of a streamed trajectory: each axis' setpoint velocity turns towards
    the command by at most its own acceleration x ``dt``; returns :data:`STOPPED` on the
    sample it ends."""
    if stop:
        traj[_STOPPING] = 1.0
    traj[_SILENT] += 1.0
    traj[_LEFT] -= 1.0
    if traj[_STOPPING] == 0.0:
        if traj[_SILENT] > traj[_TIMEOUT]:
            traj[_STOPPING] = 1.0
            traj[_WHY] = WHY_SILENCE
        elif traj[_LEFT] < 0.0:
            traj[_STOPPING] = 1.0
            traj[_WHY] = WHY_DURATION
    a = traj[_ACC]
    vmax = traj[_VMAX]
    x = ax[0, _SET]
    y = ax[1, _SET]
    wx = 0.0
    wy = 0.0
    if traj[_STOPPING] == 0.0:
        if traj[_CMODE] == 0.0:
            wx = traj[_CX]
            wy = traj[_CY]
            w = math.hypot(wx, wy)
            if w > vmax:
                wx *= vmax / w
                wy *= vmax / w
        else:
            ex = traj[_CX] - x
            ey = traj[_CY] - y
            d = math.hypot(ex, ey)
            if d > 0.0:
                h = 0.5 * a * dt
                w = min(vmax, math.sqrt(h * h + 2.0 * a * d) - h)
                wx = ex / d * w
                wy = ey / d * w
    ux = traj[_ACCX] * dt
    uy = traj[_ACCY] * dt
    vx = traj[_VX] + min(max(wx - traj[_VX], -ux), ux)
    vy = traj[_VY] + min(max(wy - traj[_VY], -uy), uy)
    nx = x + vx * dt
    ny = y + vy * dt
    if traj[_CMODE] == 1.0 and traj[_STOPPING] == 0.0:
        ex = traj[_CX] - x
        ey = traj[_CY] - y
        if (traj[_CX] - nx) * ex + (traj[_CY] - ny) * ey <= 0.0 and (math.hypot(vx, vy) <= a * dt):
            nx = traj[_CX]
            ny = traj[_CY]
            vx = 0.0
            vy = 0.0
    ended = 0
    if not (traj[_BX0] <= nx <= traj[_BX1] and traj[_BY0] <= ny <= traj[_BY1]):
        nx = min(max(nx, traj[_BX0]), traj[_BX1])
        ny = min(max(ny, traj[_BY0]), traj[_BY1])
        vx = 0.0
        vy = 0.0
        traj[_WHY] = WHY_TRAVEL
        ended = STOPPED
    elif traj[_STOPPING] == 1.0 and vx == 0.0 and vy == 0.0:
        ended = STOPPED
    ax[0, _SET] = nx
    ax[1, _SET] = ny
    traj[_VX] = vx
    traj[_VY] = vy
    if ended:
        traj[_MOVING] = 0.0
        traj[_STOPPING] = 0.0
        traj[_STREAM] = 0.0
    return ended


@njit(cache=True)
def stage_sample(traj, ax, ap, dt, stop):
    """Advance the stage by one sample of ``dt`` s; ``stop`` starts slowing down.

    Returns 0, or :data:`ARRIVED` / :data:`STOPPED` when the trajectory ended with
    this sample. ``traj`` (:data:`TRAJECTORY`), ``ax`` (2 axes x :data:`AXIS_STATE`) and
    ``ap`` (2 axes x :data:`AXIS_PARAMS`) are the state and parameter arrays of
    :class:`XYStage`.
    """
    ended = 0
    if traj[_MOVING] == 1.0 and traj[_STREAM] == 1.0:
        ended = _stream_sample(traj, ax, dt, stop)
    elif traj[_MOVING] == 1.0:
        if stop:
            traj[_STOPPING] = 1.0
        v = traj[_V]
        a = traj[_ACC]
        dist = traj[_DIST]
        if traj[_STOPPING] == 1.0:
            v = max(0.0, v - a * dt)
        else:
            # the fastest speed from which braking by a * dt per sample still stops on
            # the target: rem = v**2 / (2 a) + v dt / 2
            h = 0.5 * a * dt
            brake = math.sqrt(h * h + 2.0 * a * max(0.0, dist - traj[_S])) - h
            v = min(v + a * dt, traj[_VMAX], brake)
        s = traj[_S] + v * dt
        if s >= dist or (v == 0.0 and traj[_STOPPING] == 0.0):
            s = dist
            v = 0.0
            ended = ARRIVED
        elif v == 0.0:
            ended = STOPPED
        traj[_S] = s
        traj[_V] = v
        u = s / dist
        ax[0, _SET] = traj[_SX] + u * (traj[_TX] - traj[_SX])
        ax[1, _SET] = traj[_SY] + u * (traj[_TY] - traj[_SY])
        if ended == ARRIVED:
            ax[0, _SET] = traj[_TX]
            ax[1, _SET] = traj[_TY]
        if ended:
            traj[_MOVING] = 0.0
            traj[_STOPPING] = 0.0
    for i in range(2):
        res = ap[i, _RES]
        q = _quantise(ax[i, _SET], res)
        ax[i, _STEPS] = q
        h = ap[i, _HALF]
        y = ax[i, _PLAY]
        if y < q - h:
            y = q - h
        elif y > q + h:
            y = q + h
        ax[i, _PLAY] = y
        ax[i, _ACT] += ap[i, _SERVO] * (y - ax[i, _ACT])
        ax[i, _REP] = q if ap[i, _READ] == 0.0 else _quantise(ax[i, _ACT], res)
    return ended


@njit(cache=True)
def _stage_block(n, traj, ax, ap, dt, stop_at, s0, setpoint, reported, actual):
    ended = 0
    end_k = -1
    for k in range(n):
        e = stage_sample(traj, ax, ap, dt, 0 <= stop_at <= s0 + k)
        if e:
            ended = e
            end_k = k
        for i in range(2):
            setpoint[k, i] = ax[i, _SET]
            reported[k, i] = ax[i, _REP]
            actual[k, i] = ax[i, _ACT]
    return ended, end_k


@dataclass(frozen=True)
class StageAxisParams:
    """One stage axis, all SI.

    Attributes:
        resolution_m: step of the setpoint (and of a position sensor), m; 0 = exact.
        backlash_m: total play between motor and carriage, m.
        max_speed_m_per_s: highest speed of the axis, m/s.
        acceleration_m_per_s2: the trajectory generator's acceleration and deceleration
            (a stop too), m/s².
        bandwidth_Hz: -3 dB bandwidth of the closed-loop response of the carriage, Hz.
        readout: ``"steps"`` (the host counts motor steps) or ``"sensor"`` (a position
            sensor measures the carriage).
        travel_m: lowest and highest allowed position, m.
    """

    resolution_m: float = 0.6e-6
    backlash_m: float = 7e-6
    max_speed_m_per_s: float = 2e-3
    acceleration_m_per_s2: float = 1.0
    bandwidth_Hz: float = 100.0
    readout: Literal["steps", "sensor"] = "steps"
    travel_m: tuple[float, float] = (-5e-3, 5e-3)

    def __post_init__(self) -> None:
        if not (self.resolution_m >= 0.0 and math.isfinite(self.resolution_m)):
            raise ValueError("resolution_m must be a finite value >= 0 m")
        if not (self.backlash_m >= 0.0 and math.isfinite(self.backlash_m)):
            raise ValueError("backlash_m must be a finite value >= 0 m")
        for name in ("max_speed_m_per_s", "acceleration_m_per_s2", "bandwidth_Hz"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite value > 0")
        if self.readout not in ("steps", "sensor"):
            raise ValueError("readout must be 'steps' or 'sensor'")
        lo, hi = self.travel_m
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError("travel_m must be (low, high) with low < high, m")


@dataclass(frozen=True)
class StageBlock:
    """One block of stage output; positions in m, shape ``(n, 2)``, columns x, y.

    Attributes:
        setpoint: the trajectory generator's output at the end of each sample.
        reported: what the host reads.
        actual: the carriage.
        ended: :data:`ARRIVED` or :data:`STOPPED` if the trajectory ended in the block.
        end_sample: the index in the block of the sample it ended on (-1: none).
    """

    setpoint: FloatArray
    reported: FloatArray
    actual: FloatArray
    ended: int
    end_sample: int


class XYStage:
    """Two axes driven along straight lines in the plane (see the module docstring).

    A move runs from the current setpoint to the target at one path speed and
    acceleration, lowered where needed so that no axis exceeds its own limits (both axes
    are scaled together, so the path stays straight). It starts from rest with the next
    sample; a move given while another is under way replaces it from where the setpoint
    is (the runtime starts a move only once the last one has ended).

    Args:
        x: parameters of the x axis.
        y: parameters of the y axis.
        start_xy: the setpoint at start, m; the carriage rests on its step.
        dt: the sample period, s.

    Raises:
        SafetyViolation: the start is outside the travel of an axis.
    """

    def __init__(
        self,
        x: StageAxisParams,
        y: StageAxisParams,
        start_xy: tuple[float, float],
        dt: float,
    ) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        self.axes = (x, y)
        self.dt = float(dt)
        for name, p, v in zip("xy", self.axes, start_xy, strict=True):
            self._check_travel(name, p, float(v))
        self.traj = np.zeros(_TRAJ_SLOTS)
        self.ax = np.zeros((2, len(AXIS_STATE)))
        self.ap = np.zeros((2, len(AXIS_PARAMS)))
        for i, p in enumerate(self.axes):
            q = _quantise(float(start_xy[i]), p.resolution_m)
            self.ax[i] = pack(
                AXIS_STATE, setpoint=float(start_xy[i]), steps=q, play=q, actual=q, reported=q
            )
            self.ap[i] = pack(
                AXIS_PARAMS,
                resolution=p.resolution_m,
                half=0.5 * p.backlash_m,
                servo=1.0 - math.exp(-2.0 * math.pi * p.bandwidth_Hz * dt),
                readout=p.readout != "steps",
            )
        #: Global sample from which the trajectory slows down to a stop (-1: none).
        self.stop_at = -1
        self.samples = 0

    @staticmethod
    def _check_travel(name: str, p: StageAxisParams, value: float) -> None:
        lo, hi = p.travel_m
        if not lo <= value <= hi:
            raise SafetyViolation(
                f"stage axis {name}: target {value * 1e6:.3f} um is outside "
                f"the travel [{lo * 1e6:.3f}, {hi * 1e6:.3f}] um"
            )

    @property
    def setpoint(self) -> tuple[float, float]:
        """The trajectory generator's position after the last sample, m."""
        return (float(self.ax[0, _SET]), float(self.ax[1, _SET]))

    @property
    def position_actual(self) -> tuple[float, float]:
        """The carriage after the last sample, m."""
        return (float(self.ax[0, _ACT]), float(self.ax[1, _ACT]))

    def position(self) -> tuple[float, float]:
        """The position the host reads, m."""
        return (float(self.ax[0, _REP]), float(self.ax[1, _REP]))

    def is_moving(self) -> bool:
        """Whether a trajectory is under way."""
        return bool(self.traj[_MOVING] == 1.0)

    @property
    def speed_m_per_s(self) -> float:
        """The path speed of the last move after clipping to the axis limits, m/s."""
        return float(self.traj[_VMAX])

    def move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> float:
        """Start a straight move to ``target_xy`` (m), replacing any move under way.

        Returns the move's planned duration, s. The speed (m/s) is lowered so that no
        axis exceeds its maximum, and so is the acceleration.

        Raises:
            SafetyViolation: the target is outside the travel of an axis.
            HardwareError: the speed is not a finite positive number.
        """
        target = (float(target_xy[0]), float(target_xy[1]))
        for name, p, v in zip("xy", self.axes, target, strict=True):
            self._check_travel(name, p, v)
        if not (math.isfinite(speed_m_per_s) and speed_m_per_s > 0.0):
            raise HardwareError(f"stage: speed must be finite and > 0 m/s, got {speed_m_per_s}")
        start = self.setpoint
        d = (target[0] - start[0], target[1] - start[1])
        dist = math.hypot(*d)
        speed = float(speed_m_per_s)
        acc = math.inf
        for p, di in zip(self.axes, d, strict=True):
            if di != 0.0:
                speed = min(speed, p.max_speed_m_per_s * dist / abs(di))
                acc = min(acc, p.acceleration_m_per_s2 * dist / abs(di))
        self.stop_at = -1
        self.traj[:] = 0.0
        if dist == 0.0:
            return 0.0
        self.traj[[_MOVING, _SX, _SY, _TX, _TY, _DIST, _VMAX, _ACC]] = (
            1.0,
            start[0],
            start[1],
            target[0],
            target[1],
            dist,
            speed,
            acc,
        )
        ramp = speed / acc
        if dist >= speed * ramp:
            return dist / speed + ramp
        return 2.0 * math.sqrt(dist / acc)

    def stream(
        self,
        max_speed_m_per_s: float,
        box: tuple[float, float, float, float],
        duration_s: float,
        timeout_s: float,
    ) -> None:
        """Start a streamed move from where the setpoint is, at rest until a command
        (:meth:`command`), replacing any move under way (see the module docstring).

        Args:
            max_speed_m_per_s: the stream's speed bound, m/s (at most each axis' own).
            box: its travel box (x min, x max, y min, y max), m, within the travel.
            duration_s: how long it runs at most, s.
            timeout_s: the longest it goes without a command, s.

        Raises:
            SafetyViolation: the box reaches outside the travel of an axis.
            HardwareError: the speed is not finite and positive, or beyond an axis'.
        """
        for name, p, lo, hi in zip("xy", self.axes, box[0::2], box[1::2], strict=True):
            self._check_travel(name, p, float(lo))
            self._check_travel(name, p, float(hi))
        fastest = min(p.max_speed_m_per_s for p in self.axes)
        if not (math.isfinite(max_speed_m_per_s) and 0.0 < max_speed_m_per_s <= fastest):
            raise HardwareError(
                f"stage: a stream's speed bound must be in (0, {fastest * 1e3:g}] mm/s, "
                f"got {max_speed_m_per_s * 1e3:g} mm/s"
            )
        self.stop_at = -1
        self.traj[:] = 0.0
        self.traj[_MOVING] = 1.0
        self.traj[_STREAM] = 1.0
        self.traj[_VMAX] = float(max_speed_m_per_s)
        self.traj[_ACC] = min(p.acceleration_m_per_s2 for p in self.axes)
        self.traj[_ACCX] = self.axes[0].acceleration_m_per_s2
        self.traj[_ACCY] = self.axes[1].acceleration_m_per_s2
        self.traj[_TIMEOUT] = math.floor(timeout_s / self.dt + 1e-9)
        self.traj[_LEFT] = math.floor(duration_s / self.dt + 1e-9)
        self.traj[_BX0], self.traj[_BX1], self.traj[_BY0], self.traj[_BY1] = box
        x, y = self.setpoint
        self.traj[_CX], self.traj[_CY] = x, y
        self.traj[_CMODE] = 1.0

    def command(self, mode: str, value: tuple[float, float]) -> None:
        """A streamed move's command from the next sample on: ``velocity`` (m/s) or
        ``setpoint`` (m); it resets the stream's silence."""
        if self.traj[_STREAM] != 1.0:
            return
        self.traj[_CMODE] = 0.0 if mode == "velocity" else 1.0
        self.traj[_CX], self.traj[_CY] = float(value[0]), float(value[1])
        self.traj[_SILENT] = 0.0

    @property
    def streaming(self) -> bool:
        """Whether a streamed move is under way."""
        return bool(self.traj[_MOVING] == 1.0 and self.traj[_STREAM] == 1.0)

    @property
    def why(self) -> int:
        """Why the last streamed move ended (``WHY_*``)."""
        return int(self.traj[_WHY])

    def stop(self, at_sample: int) -> None:
        """Slow down to a stop from global sample ``at_sample`` on (an earlier stop stays)."""
        if self.stop_at < 0 or at_sample < self.stop_at:
            self.stop_at = int(at_sample)

    def step(self, n: int) -> StageBlock:
        """Advance by ``n`` samples on its own (a rig's loop steps it with the world)."""
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        setpoint = np.empty((n, 2))
        reported = np.empty((n, 2))
        actual = np.empty((n, 2))
        ended, end_k = _stage_block(
            n,
            self.traj,
            self.ax,
            self.ap,
            self.dt,
            self.stop_at,
            self.samples,
            setpoint,
            reported,
            actual,
        )
        self.samples += n
        if ended:
            self.stop_at = -1
        return StageBlock(setpoint, reported, actual, int(ended), int(end_k))
