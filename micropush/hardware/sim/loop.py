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

from numba import njit

from micropush.hardware.sim.sensor import sensor_sample
from micropush.hardware.sim.stage import stage_sample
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
    "run_block",
]

(
    CTL_STOP_AT,
    CTL_ENDED,
    CTL_END_SAMPLE,
    CTL_LATENCY,
    CTL_GUARD_ON,
    CTL_FIRED_SAMPLE,
    CTL_FIRED_ROW,
) = range(7)


@njit(cache=True, nogil=True)
def run_block(
    n,
    s0,
    dt,
    traj,
    ax,
    ap,
    ctl,
    world,
    scratch,
    sens_st,
    sens_p,
    z,
    zs,
    zp,
    codes,
    params,
    states,
    sig,
    stops,
    xs,
    ts,
    ev_out,
    o_force,
    o_stage,
    o_actual,
    o_spring,
    o_pose,
    o_contact,
    o_obstacle,
    o_slip,
    o_zero,
):
    """Step ``n`` samples from run-wide sample ``s0`` (see the module docstring).

    Returns the number of event rows the device guard wrote to ``ev_out``. It runs
    without the GIL, so an emulated target's link threads go on while it computes.
    """
    body_f = world[0]
    body_i = world[1]
    tip_i = world[12]
    touch = scratch[1]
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
        sy = world_sample(world, scratch, g, ax[0, 3], ax[1, 3])[3]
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
        o_force[k] = f
        o_zero[k] = zero
        o_spring[k] = sy
        for i in range(2):
            o_stage[k, i] = ax[i, 4]
            o_actual[k, i] = ax[i, 3]
        for b in range(nb):
            o_pose[k, b, 0] = body_f[b, 0]
            o_pose[k, b, 1] = body_f[b, 1]
            o_pose[k, b, 2] = body_f[b, 2]
        o_contact[k] = tip_i[0] + 1
        o_obstacle[k] = touch[0]
        o_slip[k] = body_i[0, 0]
    return n_ev
