"""The simulated rig's fast loop: stage, mechanics, sensor and device guard, sample by sample.

Each sample, in the order a realtime target runs them: the stage advances (slowing to a
stop from the sample a stop was commanded for), the world moves with the stage's carriage,
the sensor reads the cantilever, and, when the rig guards on the device, the detector
bank sees the reading. The first event that ends the guarded move commands the stop
``latency`` samples later; a safety event (the force limit, a sensor fault) does so at any
time, between moves too. Nothing is ever undone: the loop only runs forward.

``ctl`` (float64[7]) is the loop's control state, shared with :class:`SimulatedRig`:
the sample from which the stage stops (-1: none), how and on which sample the last
trajectory ended, the guard's latency in samples, whether the guard runs, and the
sample and event row on which it last fired (-1: not yet in this move).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from micropush.hardware.sim.sensor import sensor_sample
from micropush.hardware.sim.stage import AXIS_STATE, stage_sample
from micropush.mechanics._pushing_kernel import world_sample
from micropush.signals.bank import ENDS_MOVE, SAFETY, bank_sample

__all__ = [
    "CTL_ENDED",
    "CTL_END_SAMPLE",
    "CTL_FIRED_ROW",
    "CTL_FIRED_SAMPLE",
    "CTL_GUARD_ON",
    "CTL_LATENCY",
    "CTL_STOP_AT",
    "GuardArrays",
    "LoopOutputs",
    "SensorArrays",
    "StageArrays",
    "run_block",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

(
    CTL_STOP_AT,
    CTL_ENDED,
    CTL_END_SAMPLE,
    CTL_LATENCY,
    CTL_GUARD_ON,
    CTL_FIRED_SAMPLE,
    CTL_FIRED_ROW,
) = range(7)


class StageArrays(NamedTuple):
    """The stage model's state and parameters (:class:`~.stage.XYStage`)."""

    traj: FloatArray
    ax: FloatArray
    ap: FloatArray


class SensorArrays(NamedTuple):
    """The force sensor model's state, its coefficients and the block's random draws
    (:class:`~.sensor.ForceSensor`)."""

    state: FloatArray
    coefficients: FloatArray
    draws: FloatArray


class GuardArrays(NamedTuple):
    """The device guard's detector bank (:class:`~micropush.signals.bank.DetectorBank`):
    the zero's state and parameters, the kernels' codes, parameters, states and signals,
    what each detector's event does to the stage (:meth:`~DetectorBank.stops`), two
    one-sample scratch arrays, and the event rows it writes."""

    zero_state: FloatArray
    zero_params: FloatArray
    codes: IntArray
    params: FloatArray
    states: FloatArray
    signals: IntArray
    stops: npt.NDArray[np.int8]
    xs: FloatArray
    ts: FloatArray
    events: FloatArray


class LoopOutputs(NamedTuple):
    """What the loop writes per sample: the force reading (N), the reported stage and the
    carriage (m), the cantilever's true force (N), every body's pose, the contact,
    obstacle and slip flags, and the zero the guard used (N)."""

    force: FloatArray
    stage: FloatArray
    actual: FloatArray
    spring: FloatArray
    pose: FloatArray
    contact: npt.NDArray[np.int8]
    obstacle: npt.NDArray[np.int8]
    slipping: npt.NDArray[np.int8]
    zero: FloatArray


@njit(cache=True, nogil=True)
def run_block(n, s0, dt, stage, ctl, world, scratch, sensor, guard, out):
    """Step ``n`` samples from run-wide sample ``s0`` (see the module docstring):
    ``stage`` a :class:`StageArrays`, ``ctl`` the control state, ``world`` the
    :class:`~micropush.mechanics._pushing_kernel.WorldArrays` and ``scratch`` their work
    arrays, ``sensor`` a :class:`SensorArrays`, ``guard`` a :class:`GuardArrays` and
    ``out`` the :class:`LoopOutputs`.

    Returns the number of event rows the device guard wrote to ``guard.events``. It runs
    without the GIL, so an emulated target's link threads go on while it computes.
    """
    traj, ax, ap = stage.traj, stage.ax, stage.ap
    sens_st, sens_p, z = sensor.state, sensor.coefficients, sensor.draws
    zs, zp, codes, params = guard.zero_state, guard.zero_params, guard.codes, guard.params
    states, sig, stops, xs, ts = guard.states, guard.signals, guard.stops, guard.xs, guard.ts
    ev_out = guard.events
    act, rep = AXIS_STATE.actual, AXIS_STATE.reported
    body_f = world.body_f
    body_i = world.body_i
    tip_i = world.tip_i
    touch = scratch.touch
    nb = body_f.shape[0]
    guard_on = ctl[CTL_GUARD_ON] != 0.0
    n_ev = 0
    for k in range(n):
        g = s0 + k
        stop_now = ctl[CTL_STOP_AT] >= 0.0 and g >= ctl[CTL_STOP_AT]
        ended = stage_sample(traj, ax, ap, dt, stop_now)
        if ended:
            ctl[CTL_ENDED] = ended
            ctl[CTL_END_SAMPLE] = g
            ctl[CTL_STOP_AT] = -1.0
        sy = world_sample(world, scratch, g, ax[0, act], ax[1, act])[3]
        f = sensor_sample(sy, z[k, 0], z[k, 1], sens_st, sens_p)
        zero = 0.0
        if guard_on:
            first = n_ev
            zero, n_ev = bank_sample(
                f, (g + 1) * dt, zs, zp, codes, params, states, sig, xs, ts, ev_out, n_ev, k
            )
            # a move that has ended (arrived, stopped) is not ended by a later event; a
            # safety event stops the stage all the same, moving or not
            running = ctl[CTL_FIRED_SAMPLE] < 0.0 and (
                ctl[CTL_ENDED] == 0.0 or g <= ctl[CTL_END_SAMPLE]
            )
            for r in range(first, n_ev):
                what = stops[int(ev_out[r, 1])]
                if what == SAFETY or (what == ENDS_MOVE and running):
                    if running:
                        ctl[CTL_FIRED_SAMPLE] = g
                        ctl[CTL_FIRED_ROW] = r
                        running = False
                    at = g + ctl[CTL_LATENCY]
                    if ctl[CTL_STOP_AT] < 0.0 or at < ctl[CTL_STOP_AT]:
                        ctl[CTL_STOP_AT] = at
        out.force[k] = f
        out.zero[k] = zero
        out.spring[k] = sy
        for i in range(2):
            out.stage[k, i] = ax[i, rep]
            out.actual[k, i] = ax[i, act]
        for b in range(nb):
            out.pose[k, b, 0] = body_f[b, 0]
            out.pose[k, b, 1] = body_f[b, 1]
            out.pose[k, b, 2] = body_f[b, 2]
        out.contact[k] = tip_i[0] + 1
        out.obstacle[k] = touch[0]
        out.slipping[k] = body_i[0, 0]
    return n_ev
