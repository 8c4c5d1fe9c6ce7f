"""Tests of the simulated XY stage.

The chain under test: trajectory generator (straight line, trapezoidal speed profile) ->
step counting -> backlash play -> first-order servo (the carriage) -> readout. Expected
values are computed here, from closed forms or from a plain-Python model of the chain,
never taken from the stage itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from micropush.errors import HardwareError, SafetyViolation
from micropush.hardware.sim.stage import (
    ARRIVED,
    STOPPED,
    WHY_DURATION,
    WHY_SILENCE,
    WHY_TRAVEL,
    StageAxisParams,
    StageBlock,
    XYStage,
)

DT = 1e-4
RES = 0.6e-6
BACKLASH = 7e-6
EXACT = StageAxisParams(resolution_m=0.0, backlash_m=0.0)


# --- independent models ---------------------------------------------------------------


def floor_steps(x: float, res: float) -> float:
    """Step counting as specified: floor to a multiple of ``res`` from 0, 1e-9-step slack."""
    if res == 0.0:
        return x
    return math.floor(x / res + 1e-9) * res


def servo_coefficient(bandwidth_Hz: float, dt: float = DT) -> float:
    return 1.0 - math.exp(-2.0 * math.pi * bandwidth_Hz * dt)


def reference_chain(
    setpoint: np.ndarray, start: float, p: StageAxisParams, dt: float = DT
) -> tuple[np.ndarray, np.ndarray]:
    """Steps -> play -> servo -> readout of one axis, in plain Python; (reported, actual)."""
    res, half = p.resolution_m, 0.5 * p.backlash_m
    c = servo_coefficient(p.bandwidth_Hz, dt)
    q0 = floor_steps(start, res)
    play, carriage = q0, q0  # engagement centred, carriage at rest
    reported, actual = [], []
    for x in setpoint:
        q = floor_steps(float(x), res)
        play = min(max(play, q - half), q + half)
        carriage = carriage + c * (play - carriage)
        actual.append(carriage)
        reported.append(q if p.readout == "steps" else floor_steps(carriage, res))
    return np.array(reported), np.array(actual)


def trapezoid(dist: float, speed: float, acc: float) -> tuple[float, float]:
    """Continuous trapezoid (or triangle): (duration, peak speed)."""
    if dist >= speed * speed / acc:
        return dist / speed + speed / acc, speed
    return 2.0 * math.sqrt(dist / acc), math.sqrt(acc * dist)


def trapezoid_speed(t: np.ndarray, dist: float, speed: float, acc: float) -> np.ndarray:
    duration, peak = trapezoid(dist, speed, acc)
    return np.clip(np.minimum(np.minimum(acc * t, peak), acc * (duration - t)), 0.0, None)


def clipped_limits(
    d: tuple[float, float], speed: float, axes: tuple[StageAxisParams, StageAxisParams]
) -> tuple[float, float]:
    """Path speed and acceleration such that no axis exceeds its own limits."""
    dist = math.hypot(*d)
    acc = math.inf
    for p, di in zip(axes, d, strict=True):
        if di != 0.0:
            speed = min(speed, p.max_speed_m_per_s * dist / abs(di))
            acc = min(acc, p.acceleration_m_per_s2 * dist / abs(di))
    return speed, acc


def path_speed(setpoint: np.ndarray, start: tuple[float, float]) -> np.ndarray:
    """Speed along the path in each sample, from the setpoint's distance to the start."""
    along = np.hypot(setpoint[:, 0] - start[0], setpoint[:, 1] - start[1])
    return np.diff(np.concatenate([[0.0], along])) / DT


def concat(blocks: list[StageBlock]) -> StageBlock:
    """One block out of several (ended/end_sample of the last block that ended)."""
    ended, end_sample, offset = 0, -1, 0
    for b in blocks:
        if b.ended:
            ended, end_sample = b.ended, offset + b.end_sample
        offset += b.setpoint.shape[0]
    return StageBlock(
        setpoint=np.concatenate([b.setpoint for b in blocks]),
        reported=np.concatenate([b.reported for b in blocks]),
        actual=np.concatenate([b.actual for b in blocks]),
        ended=ended,
        end_sample=end_sample,
    )


# --- trajectory -----------------------------------------------------------------------


def test_straight_line_trapezoid_lands_on_target() -> None:
    start, target, speed = (0.1e-3, -0.2e-3), (1.1e-3, 0.3e-3), 0.5e-3
    stage = XYStage(EXACT, EXACT, start, DT)
    d = (target[0] - start[0], target[1] - start[1])
    dist = math.hypot(*d)
    v, acc = clipped_limits(d, speed, stage.axes)
    assert v == speed  # below the axis limits
    assert acc == pytest.approx(1.0 * dist / 1.0e-3, rel=1e-12)  # x limits the acceleration
    duration = stage.move(target, speed)
    expected_duration, peak = trapezoid(dist, v, acc)
    assert peak == v  # long enough to cruise
    assert duration == pytest.approx(expected_duration, rel=1e-12)
    assert stage.is_moving()
    assert stage.speed_m_per_s == pytest.approx(v, rel=1e-12)

    n = round(duration / DT) + 50
    out = stage.step(n)
    c = out.setpoint
    assert c.shape == (n, 2)
    # Collinear with start and target.
    rel = c - np.array(start)
    assert np.max(np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])) < 1e-20
    # Never past the target along the path.
    assert np.all(rel @ np.array(d) / dist <= dist * (1 + 1e-12))

    # Ends on the target exactly, within a couple of samples of the planned duration.
    assert out.ended == ARRIVED
    end = out.end_sample
    assert abs((end + 1) * DT - duration) <= 2.5 * DT
    assert np.all(c[end:] == np.array(target))
    assert not np.all(c[end - 1] == np.array(target))
    assert not stage.is_moving()
    assert stage.setpoint == target

    # Speed: ramps up by acc*dt per sample, cruises at the speed, ramps down at acc.
    sp = path_speed(c, start)
    n_ramp = int(v / (acc * DT))  # samples strictly below the cruise speed
    k = np.arange(n_ramp)
    assert np.allclose(sp[:n_ramp], (k + 1) * acc * DT, rtol=1e-9, atol=0.0)
    cruise = slice(n_ramp + 1, end - n_ramp - 3)
    assert np.allclose(sp[cruise], v, rtol=1e-9, atol=0.0)
    t = (np.arange(n) + 1) * DT
    assert np.max(np.abs(sp - trapezoid_speed(t, dist, v, acc))) < 2.0 * acc * DT
    # Deceleration: monotone, at no more than twice the rate, and on average the rate.
    braking = sp[cruise.stop : end + 1]
    assert np.all(np.diff(braking) <= 1e-12)
    assert np.max(-np.diff(braking)) < 2.0 * acc * DT
    assert np.all(sp[end + 1 :] == 0.0)
    # Carriage (exact axes, no play) settles on the target too.
    stage.step(3000)
    assert stage.position_actual == pytest.approx(target, abs=1e-15)
    assert stage.position() == pytest.approx(target, abs=1e-15)


@pytest.mark.parametrize(("dist", "speed"), [(0.5e-6, 1e-3), (1.5e-6, 1.3e-3), (3.9e-6, 2e-3)])
def test_short_move_is_a_triangle(dist: float, speed: float) -> None:
    stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
    duration = stage.move((0.0, -dist), speed)
    acc = EXACT.acceleration_m_per_s2
    assert dist < speed**2 / acc  # never reaches the speed
    assert duration == pytest.approx(2.0 * math.sqrt(dist / acc), rel=1e-12)
    out = stage.step(round(duration / DT) + 20)
    assert out.ended == ARRIVED
    assert abs((out.end_sample + 1) * DT - duration) <= 2.5 * DT
    assert out.setpoint[out.end_sample, 1] == -dist
    assert np.all(out.setpoint[:, 0] == 0.0)
    sp = path_speed(out.setpoint, (0.0, 0.0))
    assert np.max(sp) <= math.sqrt(acc * dist) + acc * DT
    t = (np.arange(sp.size) + 1) * DT
    assert np.max(np.abs(sp - trapezoid_speed(t, dist, speed, acc))) < 2.0 * acc * DT


def test_speed_and_acceleration_clipped_per_axis_keep_path_straight() -> None:
    # y limits the speed, x limits the acceleration.
    x = StageAxisParams(resolution_m=0.0, backlash_m=0.0, acceleration_m_per_s2=1.0)
    y = StageAxisParams(
        resolution_m=0.0, backlash_m=0.0, max_speed_m_per_s=0.2e-3, acceleration_m_per_s2=1.0
    )
    start, target = (0.3e-3, 0.1e-3), (-0.1e-3, 0.0)
    d = (-0.4e-3, -0.1e-3)
    dist = math.hypot(*d)
    stage = XYStage(x, y, start, DT)
    duration = stage.move(target, 10e-3)
    v = 0.2e-3 * dist / 0.1e-3  # y at its 0.2 mm/s; x then runs at 0.8 mm/s < 2 mm/s
    acc = 1.0 * dist / 0.4e-3  # x at 1 m/s^2; y then at 0.25 m/s^2
    assert stage.speed_m_per_s == pytest.approx(v, rel=1e-12)
    assert duration == pytest.approx(dist / v + v / acc, rel=1e-12)
    out = stage.step(round(duration / DT) + 20)
    assert out.ended == ARRIVED
    c = out.setpoint
    rel = c - np.array(start)
    assert np.max(np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])) < 1e-20
    vel = np.diff(np.vstack([start, c]), axis=0) / DT
    assert np.max(np.abs(vel[:, 1])) == pytest.approx(0.2e-3, rel=1e-9)
    assert np.max(np.abs(vel[:, 0])) == pytest.approx(0.8e-3, rel=1e-9)
    # The first samples ramp x at exactly its acceleration, y at a quarter of it.
    dv = np.diff(np.vstack([[0.0, 0.0], vel[:5]]), axis=0) / DT
    assert np.allclose(dv[:, 0], -1.0, rtol=1e-9)
    assert np.allclose(dv[:, 1], -0.25, rtol=1e-9)
    assert stage.setpoint == target

    # A speed under every limit is left as it is; a pure y move clips to y alone.
    stage.move((-0.1e-3, 1e-3), 0.1e-3)
    assert stage.speed_m_per_s == 0.1e-3
    stage.move((-0.1e-3, 1e-3), 5e-3)
    assert stage.speed_m_per_s == pytest.approx(0.2e-3, rel=1e-15)


def test_zero_length_move_does_nothing() -> None:
    stage = XYStage(EXACT, EXACT, (1e-4, 2e-4), DT)
    assert stage.move((1e-4, 2e-4), 1e-3) == 0.0
    assert not stage.is_moving()
    out = stage.step(10)
    assert np.all(out.setpoint == np.array([1e-4, 2e-4]))
    assert out.ended == 0 and out.end_sample == -1


# --- step counting --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("start", "steps"),
    [(0.0, 0), (-0.1e-6, -1), (0.59e-6, 0), (0.6e-6, 1), (1.3e-6, 2), (-0.6e-6, -1)],
)
def test_step_counting_floors_from_zero(start: float, steps: int) -> None:
    params = StageAxisParams(resolution_m=RES, backlash_m=0.0)
    stage = XYStage(params, params, (start, 0.0), DT)
    assert stage.position()[0] == steps * RES
    assert stage.setpoint[0] == start  # the setpoint itself is not counted


@pytest.mark.parametrize("k", [55, -15, -27, 109])
def test_exact_multiples_count_as_that_step(k: int) -> None:
    # k * RES / RES falls just below k for these k: a plain floor would lose a step.
    assert math.floor(k * RES / RES) == k - 1
    params = StageAxisParams(resolution_m=RES, backlash_m=0.0)
    stage = XYStage(params, params, (k * RES, 0.0), DT)
    assert stage.position() == (k * RES, 0.0)
    # ... also when a move lands on it.
    stage = XYStage(params, params, (0.0, 0.0), DT)
    stage.move((0.0, k * RES), 1e-3)
    out = stage.step(1000)
    assert out.ended == ARRIVED
    assert out.reported[-1, 1] == k * RES
    assert stage.position() == (0.0, k * RES)


def test_reported_steps_are_the_counted_setpoint() -> None:
    params = StageAxisParams(resolution_m=RES, backlash_m=BACKLASH)
    start = (-3.1e-6, 1.75e-6)
    stage = XYStage(params, params, start, DT)
    stage.move((13e-6, -4e-6), 0.1e-3)
    out = stage.step(3000)
    assert out.ended == ARRIVED
    c, r = out.setpoint, out.reported
    expected = np.vectorize(lambda x: floor_steps(x, RES))(c)
    assert np.array_equal(r, expected)
    steps = r / RES
    assert np.allclose(steps, np.round(steps), rtol=0.0, atol=1e-6)
    assert np.all(c - r > -1e-9 * RES) and np.all(c - r < RES)
    # Both axes pass through every step in between, one step at a time.
    for i in range(2):
        assert np.allclose(np.abs(np.diff(np.unique(r[:, i]))), RES, rtol=1e-9)
    # Backlash does not show in a step count.
    assert stage.position() == (floor_steps(13e-6, RES), floor_steps(-4e-6, RES))


def test_resolution_zero_reports_the_setpoint() -> None:
    stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
    stage.move((1e-5, 3e-6), 1e-4)
    out = stage.step(2000)
    assert np.array_equal(out.reported, out.setpoint)


# --- backlash, servo, readout -----------------------------------------------------------


@pytest.mark.parametrize("resolution", [0.0, RES])
def test_reversal_loses_exactly_the_backlash(resolution: float) -> None:
    b = BACKLASH
    params = StageAxisParams(resolution_m=resolution, backlash_m=b)
    stage = XYStage(params, EXACT, (0.0, 0.0), DT)
    settle = 3000  # 30 ms = 19 time constants of the 100 Hz servo

    def go(x: float) -> StageBlock:
        duration = stage.move((x, 0.0), 1e-3)
        out = stage.step(round(duration / DT) + settle)
        assert out.ended == ARRIVED
        return out

    go(30e-6)
    q_f, y_f = floor_steps(30e-6, resolution), stage.position_actual[0]
    # Centred engagement: the first move loses half the play.
    assert y_f == pytest.approx(q_f - b / 2, abs=1e-15)
    out = go(-12e-6)
    q_r, y_r = floor_steps(-12e-6, resolution), stage.position_actual[0]
    assert y_r == pytest.approx(q_r + b / 2, abs=1e-15)
    lost = (q_f - q_r) - (y_f - y_r)
    assert lost == pytest.approx(b, abs=1e-15)
    # The carriage stood still while the motor took up the play.
    motor = np.vectorize(lambda x: floor_steps(x, resolution))(out.setpoint[:, 0])
    still = q_f - motor <= b - 1e-12
    assert still[0] and not still[-1]
    assert np.max(np.abs(out.actual[still, 0] - y_f)) < 1e-15
    # Going on in the same direction loses nothing more.
    go(-20e-6)
    q_2 = floor_steps(-20e-6, resolution)
    assert (q_r - q_2) - (y_r - stage.position_actual[0]) == pytest.approx(0.0, abs=1e-15)
    # Nor does a move shorter than the play reach the carriage at all.
    y_2 = stage.position_actual[0]
    go(-20e-6 + 0.8 * b)
    assert stage.position_actual[0] == pytest.approx(y_2, abs=1e-15)


@pytest.mark.parametrize("bandwidth", [100.0, 250.0])
def test_carriage_follows_a_setpoint_step_first_order(bandwidth: float) -> None:
    # Fast enough that the setpoint jumps to the target within the first sample.
    fast = StageAxisParams(
        resolution_m=0.0,
        backlash_m=0.0,
        max_speed_m_per_s=1.0,
        acceleration_m_per_s2=1e6,
        bandwidth_Hz=bandwidth,
    )
    x0, step = 20e-6, 10e-6
    stage = XYStage(fast, fast, (x0, 0.0), DT)
    stage.move((x0 + step, 0.0), 1.0)
    out = stage.step(400)
    assert out.ended == ARRIVED and out.end_sample == 0
    assert np.all(out.setpoint[:, 0] == x0 + step)
    for k in (0, 1, 5, 20, 60, 399):
        t = (k + 1) * DT
        expected = x0 + step * (1.0 - math.exp(-2.0 * math.pi * bandwidth * t))
        assert out.actual[k, 0] == pytest.approx(expected, rel=1e-12, abs=1e-18)
    # -3 dB at the bandwidth: time constant 1 / (2 pi f).
    tau = 1.0 / (2.0 * math.pi * bandwidth)
    k_tau = int(np.argmax(out.actual[:, 0] - x0 >= step * (1 - math.exp(-1))))
    assert abs((k_tau + 1) * DT - tau) <= DT
    assert np.all(out.actual[:, 1] == 0.0)


def test_one_motor_step_does_not_reach_the_carriage_in_one_sample() -> None:
    params = StageAxisParams(resolution_m=RES, backlash_m=0.0)
    stage = XYStage(params, params, (0.0, 0.0), DT)
    stage.move((RES, 0.0), 1e-3)
    out = stage.step(600)
    assert out.ended == ARRIVED
    r = out.reported[:, 0]
    k = int(np.argmax(r > 0.0))  # the sample the motor steps
    assert r[k] == RES and np.all(r[:k] == 0.0)
    assert np.all(out.actual[:k, 0] == 0.0)
    c = servo_coefficient(params.bandwidth_Hz)
    assert out.actual[k, 0] == pytest.approx(c * RES, rel=1e-12)
    assert out.actual[k, 0] < 0.1 * RES
    j = np.arange(k, 600)
    assert np.allclose(out.actual[k:, 0], RES * (1 - (1 - c) ** (j - k + 1)), rtol=1e-12)


def test_sensor_readout_measures_the_carriage() -> None:
    kw = {"resolution_m": RES, "backlash_m": BACKLASH}
    steps_ax = StageAxisParams(**kw, readout="steps")  # type: ignore[arg-type]
    sensor_ax = StageAxisParams(**kw, readout="sensor")  # type: ignore[arg-type]
    start = (1.0e-6, -0.5e-6)
    a = XYStage(steps_ax, steps_ax, start, DT)
    b = XYStage(sensor_ax, sensor_ax, start, DT)
    q0 = (floor_steps(start[0], RES), floor_steps(start[1], RES))
    assert a.position() == q0 == b.position()
    assert b.position_actual == q0  # the carriage rests on the start's step
    for stage in (a, b):
        stage.move((31e-6, 9e-6), 1e-3)
    oa, ob = a.step(4000), b.step(4000)
    # The readout changes nothing but what is read.
    assert np.array_equal(oa.setpoint, ob.setpoint)
    assert np.array_equal(oa.actual, ob.actual)
    floor = np.vectorize(lambda x: floor_steps(x, RES))
    assert np.array_equal(oa.reported, floor(oa.setpoint))
    assert np.array_equal(ob.reported, floor(ob.actual))
    # The sensor sees the lag and the play the step count cannot.
    assert np.any(ob.reported != oa.reported)
    assert a.position() == (floor_steps(31e-6, RES), floor_steps(9e-6, RES))
    assert b.position() == (
        floor_steps(floor_steps(31e-6, RES) - BACKLASH / 2, RES),
        floor_steps(floor_steps(9e-6, RES) - BACKLASH / 2, RES),
    )


@pytest.mark.parametrize("readout", ["steps", "sensor"])
def test_chain_matches_plain_python_model(readout: str) -> None:
    x = StageAxisParams(resolution_m=RES, backlash_m=BACKLASH, readout=readout)  # type: ignore[arg-type]
    y = StageAxisParams(
        resolution_m=0.5e-6,
        backlash_m=3e-6,
        bandwidth_Hz=60.0,
        readout=readout,  # type: ignore[arg-type]
    )
    start = (2.2e-6, -1.1e-6)
    stage = XYStage(x, y, start, DT)
    blocks = []
    for target, speed, n in [
        ((40e-6, 25e-6), 1e-3, 700),
        ((10e-6, 30e-6), 2e-3, 300),  # replaces the move under way
        ((10.4e-6, 29e-6), 0.3e-3, 600),
        ((-15e-6, -8e-6), 1.5e-3, 1500),
    ]:
        stage.move(target, speed)
        blocks.append(stage.step(n))
    out = concat(blocks)
    for i, p in enumerate((x, y)):
        reported, actual = reference_chain(out.setpoint[:, i], start[i], p)
        assert np.allclose(out.actual[:, i], actual, rtol=0.0, atol=1e-18)
        assert np.array_equal(out.reported[:, i], reported)


# --- stop and arrival -----------------------------------------------------------------


def stop_profile(v: float, acc: float, stop_at: int) -> tuple[np.ndarray, int]:
    """Speeds of a move from rest cruising at ``v`` and stopped from ``stop_at``; the end."""
    speeds: list[float] = []
    s = 0.0
    while len(speeds) < stop_at:  # up at the acceleration, then cruise
        s = min(s + acc * DT, v)
        speeds.append(s)
    while s > 0.0:  # down at the acceleration from sample stop_at on
        s = max(0.0, s - acc * DT)
        speeds.append(s)
    return np.array(speeds), len(speeds) - 1


def test_stop_decelerates_from_the_given_sample() -> None:
    v, acc = 1.05e-3, 1.0
    stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
    stage.move((1e-3, 0.0), v)
    stage.stop(30)
    out = stage.step(100)
    expected, end = stop_profile(v, acc, 30)
    # Closed form: full speed after ceil(v / (a dt)) samples, stopped ceil(v / (a dt))
    # samples after the stop sets in.
    assert end == 30 + math.ceil(v / (acc * DT)) - 1 == 40
    assert out.ended == STOPPED
    assert out.end_sample == end
    sp = path_speed(out.setpoint, (0.0, 0.0))
    assert np.allclose(sp[: end + 1], expected, rtol=0.0, atol=1e-12)
    assert sp[29] == pytest.approx(v, rel=1e-12)
    assert sp[30] == pytest.approx(v - acc * DT, rel=1e-9)
    stopped_at = float(np.sum(expected) * DT)
    assert out.setpoint[end, 0] == pytest.approx(stopped_at, rel=1e-12)
    assert np.all(out.setpoint[end:, 0] == out.setpoint[end, 0])
    assert not stage.is_moving()
    assert stage.stop_at == -1  # the stop is used up
    # It stays there, and the carriage settles on it.
    after = stage.step(3000)
    assert np.all(after.setpoint[:, 0] == out.setpoint[end, 0])
    assert after.ended == 0 and after.end_sample == -1
    assert stage.position_actual[0] == pytest.approx(stopped_at, abs=1e-15)
    # A new move starts from where it stopped and arrives.
    stage.move((0.2e-3, 0.0), v)
    out = stage.step(5000)
    assert out.ended == ARRIVED and stage.setpoint == (0.2e-3, 0.0)


def test_stop_uses_the_global_sample_index() -> None:
    v, acc = 1.05e-3, 1.0
    stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
    stage.move((1e-3, 0.0), v)
    first = stage.step(100)
    assert first.ended == 0 and stage.samples == 100
    stage.stop(130)
    out = concat([first, stage.step(25), stage.step(0), stage.step(40)])
    assert stage.samples == 165
    assert out.ended == STOPPED and out.end_sample == 140
    sp = path_speed(out.setpoint, (0.0, 0.0))
    expected, end = stop_profile(v, acc, 130)
    assert end == 140
    assert np.allclose(sp[: end + 1], expected, rtol=0.0, atol=1e-12)


def test_earliest_stop_wins_and_past_stop_is_immediate() -> None:
    v, acc = 1.05e-3, 1.0
    for calls, from_sample in [((60, 80), 60), ((80, 60), 60), ((10,), 50)]:
        stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
        stage.move((1e-3, 0.0), v)
        first = stage.step(50)
        for at in calls:
            stage.stop(at)
        out = concat([first, stage.step(100)])
        expected, end = stop_profile(v, acc, from_sample)
        assert out.ended == STOPPED and out.end_sample == end
        sp = path_speed(out.setpoint, (0.0, 0.0))
        assert np.allclose(sp[: end + 1], expected, rtol=0.0, atol=1e-12)


def test_stop_near_the_target_still_arrives() -> None:
    stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
    duration = stage.move((30e-6, 0.0), 1e-3)
    n = round(duration / DT)
    stage.stop(n - 3)  # already braking on the way in
    out = stage.step(n + 20)
    assert out.ended in (ARRIVED, STOPPED)
    assert out.setpoint[-1, 0] <= 30e-6
    assert out.setpoint[-1, 0] == pytest.approx(30e-6, abs=3 * 1e-3 * DT)


def test_arrival_is_reported_once() -> None:
    stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
    target = (0.0, 50e-6)
    duration = stage.move(target, 1e-3)
    n = round(duration / DT)
    first = stage.step(n - 10)
    assert first.ended == 0 and first.end_sample == -1 and stage.is_moving()
    second = stage.step(30)
    assert second.ended == ARRIVED
    k = second.end_sample
    assert 0 <= k < 30
    assert np.all(second.setpoint[k:] == np.array(target))
    assert second.setpoint[k - 1, 1] < target[1]
    assert abs((n - 10 + k + 1) * DT - duration) <= 2.5 * DT
    third = stage.step(10)
    assert third.ended == 0 and third.end_sample == -1
    assert not stage.is_moving()


# --- blocks ---------------------------------------------------------------------------

Command = Callable[[XYStage], None]


def _script() -> dict[int, Command]:
    """Commands at global samples: moves, a replacement mid-move, reversals, stops."""

    def move_and_stop(s: XYStage) -> None:
        s.move((-50e-6, -30e-6), 0.7e-3)
        s.stop(1777)  # lands inside whatever block holds it

    return {
        0: lambda s: s.move((100e-6, 40e-6), 1e-3),
        700: lambda s: s.move((20e-6, 60e-6), 3e-3),
        1300: move_and_stop,
        2000: lambda s: s.move((-49e-6, -35e-6), 0.2e-3),
        2400: lambda s: s.move((3e-6, 2.4e-6), 2e-3),
    }


def _play(sizes: list[int], n: int, x: StageAxisParams, y: StageAxisParams) -> StageBlock:
    stage = XYStage(x, y, (10e-6, -5e-6), DT)
    script = _script()
    blocks: list[StageBlock] = []
    done = 0
    pending = list(sizes)
    while done < n:
        if done in script:
            script.pop(done)(stage)
        size = pending.pop(0) if pending else n - done
        # Cut blocks at command times, so that commands land on the same samples.
        nxt = min([k for k in script if k > done], default=n)
        size = min(size, nxt - done)
        blocks.append(stage.step(size))
        done += size
    assert stage.samples == n
    return concat(blocks)


def test_block_partition_is_bit_identical() -> None:
    n = 3500
    x = StageAxisParams()
    y = StageAxisParams(readout="sensor", bandwidth_Hz=70.0)
    whole = _play([n], n, x, y)
    for trial in range(5):
        rng = np.random.default_rng(trial)
        sizes = [int(s) for s in rng.integers(0, 250, size=200)]
        parts = _play(sizes, n, x, y)
        for name in ("setpoint", "reported", "actual"):
            assert np.array_equal(getattr(parts, name), getattr(whole, name)), name
        assert (parts.ended, parts.end_sample) == (whole.ended, whole.end_sample)


def test_empty_block() -> None:
    stage = XYStage(EXACT, EXACT, (0.0, 0.0), DT)
    stage.move((1e-5, 0.0), 1e-3)
    out = stage.step(0)
    for a in (out.setpoint, out.reported, out.actual):
        assert a.shape == (0, 2)
    assert out.ended == 0 and out.end_sample == -1
    assert stage.samples == 0 and stage.is_moving()
    with pytest.raises(ValueError):
        stage.step(-1)


# --- errors ---------------------------------------------------------------------------


def test_travel_violation_raises_before_any_motion() -> None:
    stage = XYStage(StageAxisParams(), StageAxisParams(), (0.0, 0.0), DT)
    stage.move((1e-3, 0.0), 1e-3)
    stage.step(10)
    before = (stage.setpoint, stage.is_moving(), stage.speed_m_per_s, stage.traj.copy())
    with pytest.raises(SafetyViolation) as info:
        stage.move((6e-3, 0.0), 1e-3)
    message = str(info.value)
    assert "axis x" in message and "6000.000 um" in message
    assert "[-5000.000, 5000.000] um" in message
    with pytest.raises(SafetyViolation, match=r"axis y: target -5000\.001 um"):
        stage.move((0.0, -5.000001e-3), 1e-3)
    with pytest.raises(SafetyViolation):
        stage.move((float("nan"), 0.0), 1e-3)
    with pytest.raises(SafetyViolation):
        stage.move((0.0, float("inf")), 1e-3)
    # An out-of-travel target is refused even with a bad speed: safety first.
    with pytest.raises(SafetyViolation):
        stage.move((6e-3, 0.0), -1.0)
    after = (stage.setpoint, stage.is_moving(), stage.speed_m_per_s, stage.traj)
    assert after[:3] == before[:3] and np.array_equal(after[3], before[3])
    # The move under way goes on to its target.
    out = stage.step(20_000)
    assert out.ended == ARRIVED and stage.setpoint == (1e-3, 0.0)
    stage.move((5e-3, -5e-3), 1e-3)  # the limits themselves are allowed
    narrow = StageAxisParams(travel_m=(0.0, 1e-3))
    with pytest.raises(SafetyViolation):
        XYStage(StageAxisParams(), StageAxisParams(), (0.0, 7e-3), DT)
    with pytest.raises(SafetyViolation):
        XYStage(narrow, StageAxisParams(), (-1e-6, 0.0), DT)
    with pytest.raises(SafetyViolation, match="axis x"):
        XYStage(narrow, StageAxisParams(), (0.5e-3, 0.0), DT).move((-1e-6, 0.0), 1e-3)


@pytest.mark.parametrize("speed", [0.0, -1e-3, float("nan"), float("inf"), float("-inf")])
def test_bad_speed_raises_hardware_error(speed: float) -> None:
    stage = XYStage(StageAxisParams(), StageAxisParams(), (0.0, 0.0), DT)
    with pytest.raises(HardwareError):
        stage.move((1e-3, 0.0), speed)
    assert not stage.is_moving()


@pytest.mark.parametrize("dt", [0.0, -1e-4, float("nan")])
def test_bad_dt_raises(dt: float) -> None:
    with pytest.raises(ValueError):
        XYStage(EXACT, EXACT, (0.0, 0.0), dt)


@pytest.mark.parametrize(
    "changes",
    [
        {"bandwidth_Hz": 0.0},
        {"bandwidth_Hz": -100.0},
        {"bandwidth_Hz": float("inf")},
        {"bandwidth_Hz": float("nan")},
        {"acceleration_m_per_s2": 0.0},
        {"acceleration_m_per_s2": -1.0},
        {"acceleration_m_per_s2": float("inf")},
        {"max_speed_m_per_s": 0.0},
        {"max_speed_m_per_s": -2e-3},
        {"max_speed_m_per_s": float("nan")},
        {"resolution_m": -0.6e-6},
        {"resolution_m": float("nan")},
        {"backlash_m": -1e-6},
        {"readout": "encoder"},
        {"readout": ""},
        {"travel_m": (1e-3, -1e-3)},
        {"travel_m": (1e-3, 1e-3)},
        {"travel_m": (float("-inf"), 1e-3)},
        {"travel_m": (0.0, float("nan"))},
    ],
)
def test_axis_params_validation(changes: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        StageAxisParams(**changes)  # type: ignore[arg-type]


def test_axis_params_defaults_are_the_paper_stage() -> None:
    p = StageAxisParams()
    assert p.resolution_m == 0.6e-6 and p.backlash_m == 7e-6
    assert p.readout == "steps"
    StageAxisParams(resolution_m=0.0, backlash_m=0.0, readout="sensor")  # both allowed


# ---------------------------------------------------------------------- streamed moves

SLOW_X = StageAxisParams(resolution_m=0.0, backlash_m=0.0, acceleration_m_per_s2=0.02)
FAST_Y = StageAxisParams(resolution_m=0.0, backlash_m=0.0, acceleration_m_per_s2=1.0)
BOX = (-1e-3, 1e-3, -1e-3, 1e-3)


def streaming(x: StageAxisParams = SLOW_X, y: StageAxisParams = FAST_Y) -> XYStage:
    stage = XYStage(x, y, (0.0, 0.0), DT)
    stage.stream(1e-3, BOX, 10.0, 0.05)
    return stage


def test_a_stream_turns_each_axis_at_its_own_acceleration() -> None:
    stage = streaming()
    v = 0.2e-3
    stage.command("velocity", (v, v))
    first = stage.step(200)  # 20 ms: both axes at speed (x needs 10 ms, y 0.2 ms)
    assert np.diff(first.setpoint[-50:], axis=0) / DT == pytest.approx(
        np.tile([v, v], (49, 1)), rel=1e-9
    )
    stage.command("velocity", (v, -v))
    turn = stage.step(100)
    vy = np.diff(np.vstack([first.setpoint[-1:], turn.setpoint]), axis=0)[:, 1] / DT
    vx = np.diff(np.vstack([first.setpoint[-1:], turn.setpoint]), axis=0)[:, 0] / DT
    # y reverses 2v at 1 m/s**2: in 2v / a = 0.4 ms, never faster; x runs on
    reversal = int(np.argmax(vy <= -v + 1e-12)) + 1
    assert reversal == math.ceil(2 * v / 1.0 / DT - 1e-9)
    assert np.all(np.abs(np.diff(vy)) <= 1.0 * DT + 1e-15)
    assert vx == pytest.approx(np.full_like(vx, v), rel=1e-9)
    assert stage.streaming and turn.ended == 0


def test_a_stream_never_exceeds_its_speed_bound() -> None:
    stage = XYStage(FAST_Y, FAST_Y, (0.0, 0.0), DT)
    stage.stream(0.3e-3, BOX, 10.0, 0.05)
    stage.command("velocity", (1e-3, 1e-3))
    blk = stage.step(100)
    speed = np.hypot(*np.diff(blk.setpoint, axis=0).T) / DT
    assert speed.max() == pytest.approx(0.3e-3, rel=1e-9)


def test_a_streamed_setpoint_is_reached_and_held() -> None:
    stage = XYStage(FAST_Y, FAST_Y, (0.0, 0.0), DT)
    stage.stream(1e-3, BOX, 10.0, 0.5)
    stage.command("setpoint", (30e-6, -40e-6))
    blk = stage.step(1000)
    assert blk.setpoint[-1] == pytest.approx((30e-6, -40e-6), abs=1e-15)
    speed = np.hypot(*np.diff(blk.setpoint, axis=0).T) / DT
    assert speed.max() <= 1e-3 * (1 + 1e-9)
    assert stage.streaming  # holding the point, still under way


def test_a_stream_ends_on_the_sample_its_box_is_reached() -> None:
    stage = XYStage(FAST_Y, FAST_Y, (0.0, 0.0), DT)
    stage.stream(1e-3, (-1e-3, 1e-3, -10e-6, 10e-6), 10.0, 0.5)
    stage.command("velocity", (0.0, 1e-3))
    blk = stage.step(400)
    assert blk.ended == STOPPED and stage.why == WHY_TRAVEL and not stage.streaming
    assert blk.setpoint[:, 1].max() == pytest.approx(10e-6, abs=1e-15)
    assert blk.setpoint[blk.end_sample :, 1] == pytest.approx(10e-6, abs=1e-15)


def test_a_silent_stream_slows_to_rest_after_its_timeout() -> None:
    stage = streaming(FAST_Y, FAST_Y)
    stage.command("velocity", (0.0, 0.5e-3))
    blk = stage.step(1000)
    # 0.05 s = 500 samples after the command, then 0.5 ms of braking at 1 m/s**2
    assert blk.ended == STOPPED and stage.why == WHY_SILENCE
    assert blk.end_sample == 500 + math.ceil(0.5e-3 / 1.0 / DT - 1e-9)


def test_a_stream_ends_at_its_duration() -> None:
    stage = XYStage(FAST_Y, FAST_Y, (0.0, 0.0), DT)
    stage.stream(1e-3, BOX, 0.02, 0.5)
    blk = stage.step(400)
    assert blk.ended == STOPPED and stage.why == WHY_DURATION and blk.end_sample == 200


def test_a_stream_outside_the_travel_or_too_fast_is_refused() -> None:
    stage = XYStage(FAST_Y, FAST_Y, (0.0, 0.0), DT)
    with pytest.raises(SafetyViolation, match="outside the travel"):
        stage.stream(1e-3, (-6e-3, 1e-3, -1e-3, 1e-3), 1.0, 0.1)
    with pytest.raises(HardwareError, match="speed bound"):
        stage.stream(3e-3, BOX, 1.0, 0.1)
