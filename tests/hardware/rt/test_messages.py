"""The codec of the realtime target's message set: round trips at the range ends,
refusals naming the signal, malformed frames, pairing of two-frame messages, counters."""

from __future__ import annotations

import dataclasses
import struct
from collections.abc import Callable

import can
import numpy as np
import pytest

from micropush.errors import HardwareError
from micropush.hardware.rt import (
    CanFrameError,
    CanMessageError,
    CanPairingError,
    CanRangeError,
    Control,
    CounterUnwrapper,
    Decoder,
    EventReport,
    Fault,
    Gap,
    GuardedMove,
    GuardedMoveAck,
    HostHeartbeat,
    ParamAck,
    ParamSet,
    RtMessage,
    Setpoint,
    Status,
    Stop,
    StreamMove,
    Tare,
    TareAck,
    TargetHeartbeat,
    TelemetrySample,
    Velocity,
    VisionPose,
    database,
    encode,
    encode_all,
    enum_names,
    until_events,
    unwrap_counters,
    value_table,
)

MOVE = GuardedMove(7, (1e-3, -2e-3), 2e-4, frozenset({"contact"}), 5e-6)
STREAM = StreamMove(5, (100e-6, 50e-6), 0.05, 2.0, 2e-4, frozenset({"contact"}), 5e-6)
TELEMETRY = TelemetrySample(100, 1e-6, (1e-3, 2e-3), 1e-8)

#: One message of each kind, with unremarkable values.
EXAMPLES: list[RtMessage] = [
    Stop("timeout", 3),
    Fault("sensor_stall", 123_456, 2),
    EventReport("contact", 98_765, 6.5e-7, 7),
    MOVE,
    GuardedMoveAck(7, "accepted", 1000),
    Setpoint(42, (1e-4, -1e-4)),
    STREAM,
    Velocity(43, (2e-4, -1.5e-4)),
    Tare(3e-7, 5e-8),
    TareAck("accepted", 2000),
    ParamSet("force_limit", float(np.float32(2e-5))),  # float32 on the wire
    ParamAck("k_sigma", 1, "applied", 6.0),
    Control("start_run"),
    TELEMETRY,
    Status("guarded_move", 7, "running", 1000),
    HostHeartbeat(9),
    TargetHeartbeat(10, "idle", 50_000),
]

Setter = Callable[[float], RtMessage]
# Where a message holds the signal's value: a field, and an index into it (or None).
Place = tuple[str, int | None]


def _set(base: RtMessage, **changes: object) -> RtMessage:
    return dataclasses.replace(base, **changes)  # type: ignore[type-var]


def _get(message: RtMessage, place: Place) -> float:
    name, index = place
    value = getattr(message, name)
    return value if index is None else value[index]


# How to put a value into each numeric signal, and where to read it back.
SIGNALS: dict[tuple[str, str], tuple[Setter, Place]] = {
    ("Stop", "move_id"): (lambda v: Stop("abort", int(v)), ("move_id", None)),
    ("Fault", "move_id"): (lambda v: Fault("nan", 1, int(v)), ("move_id", None)),
    ("Fault", "sample"): (lambda v: Fault("nan", int(v)), ("sample", None)),
    ("Event", "move_id"): (
        lambda v: EventReport("obstacle", 1, 0.0, int(v)),
        ("move_id", None),
    ),
    ("Event", "sample"): (
        lambda v: EventReport("obstacle", int(v), 0.0),
        ("sample", None),
    ),
    ("Event", "value"): (
        lambda v: EventReport("break_away", 1, v),
        ("value_N", None),
    ),
    ("GuardedMoveTarget", "move_id"): (
        lambda v: _set(MOVE, move_id=int(v)),
        ("move_id", None),
    ),
    ("GuardedMoveTarget", "target_x"): (
        lambda v: _set(MOVE, target_xy_m=(v, 0.0)),
        ("target_xy_m", 0),
    ),
    ("GuardedMoveTarget", "target_y"): (
        lambda v: _set(MOVE, target_xy_m=(0.0, v)),
        ("target_xy_m", 1),
    ),
    ("GuardedMoveGo", "move_id"): (
        lambda v: _set(MOVE, move_id=int(v)),
        ("move_id", None),
    ),
    ("GuardedMoveGo", "speed"): (
        lambda v: _set(MOVE, speed_m_per_s=v),
        ("speed_m_per_s", None),
    ),
    ("GuardedMoveGo", "max_force"): (
        lambda v: _set(MOVE, max_force_N=v),
        ("max_force_N", None),
    ),
    ("GuardedMoveAck", "move_id"): (
        lambda v: GuardedMoveAck(int(v), "busy", 0),
        ("move_id", None),
    ),
    ("GuardedMoveAck", "start_sample"): (
        lambda v: GuardedMoveAck(1, "accepted", int(v)),
        ("start_sample", None),
    ),
    ("GuardedMoveAck", "planned"): (
        lambda v: GuardedMoveAck(1, "accepted", 5, v),
        ("planned_s", None),
    ),
    ("Setpoint", "counter"): (
        lambda v: Setpoint(int(v), (0.0, 0.0)),
        ("counter", None),
    ),
    ("Setpoint", "target_x"): (
        lambda v: Setpoint(1, (v, 0.0)),
        ("target_xy_m", 0),
    ),
    ("Setpoint", "target_y"): (
        lambda v: Setpoint(1, (0.0, v)),
        ("target_xy_m", 1),
    ),
    ("StreamBounds", "move_id"): (
        lambda v: _set(STREAM, move_id=int(v)),
        ("move_id", None),
    ),
    ("StreamBounds", "reach_x"): (
        lambda v: _set(STREAM, reach_xy_m=(v, 0.0)),
        ("reach_xy_m", 0),
    ),
    ("StreamBounds", "reach_y"): (
        lambda v: _set(STREAM, reach_xy_m=(0.0, v)),
        ("reach_xy_m", 1),
    ),
    ("StreamBounds", "timeout"): (
        lambda v: _set(STREAM, timeout_s=v),
        ("timeout_s", None),
    ),
    ("StreamBounds", "duration"): (
        lambda v: _set(STREAM, duration_s=v),
        ("duration_s", None),
    ),
    ("StreamGo", "move_id"): (
        lambda v: _set(STREAM, move_id=int(v)),
        ("move_id", None),
    ),
    ("StreamGo", "max_speed"): (
        lambda v: _set(STREAM, max_speed_m_per_s=v),
        ("max_speed_m_per_s", None),
    ),
    ("StreamGo", "max_force"): (
        lambda v: _set(STREAM, max_force_N=v),
        ("max_force_N", None),
    ),
    ("Velocity", "counter"): (
        lambda v: Velocity(int(v), (0.0, 0.0)),
        ("counter", None),
    ),
    ("Velocity", "vx"): (
        lambda v: Velocity(1, (v, 0.0)),
        ("velocity_xy_m_per_s", 0),
    ),
    ("Velocity", "vy"): (
        lambda v: Velocity(1, (0.0, v)),
        ("velocity_xy_m_per_s", 1),
    ),
    ("Tare", "offset"): (lambda v: Tare(v, 1e-8), ("offset_N", None)),
    ("Tare", "noise"): (lambda v: Tare(0.0, v), ("noise_N", None)),
    ("TareAck", "sample"): (lambda v: TareAck("busy", int(v)), ("sample", None)),
    ("ParamSet", "slot"): (
        lambda v: ParamSet("floor", 1e-7, int(v)),
        ("slot", None),
    ),
    ("ParamSet", "value"): (lambda v: ParamSet("tau_min", v), ("value", None)),
    ("ParamAck", "slot"): (
        lambda v: ParamAck("floor", int(v), "applied", 0.0),
        ("slot", None),
    ),
    ("ParamAck", "value"): (
        lambda v: ParamAck("floor", 1, "applied", v),
        ("value", None),
    ),
    ("TelemetryForce", "counter"): (
        lambda v: _set(TELEMETRY, counter=int(v)),
        ("counter", None),
    ),
    ("TelemetryForce", "force"): (
        lambda v: _set(TELEMETRY, force_N=v),
        ("force_N", None),
    ),
    ("TelemetryForce", "zero_drift"): (
        lambda v: _set(TELEMETRY, zero_drift_N=v),
        ("zero_drift_N", None),
    ),
    ("TelemetryPosition", "counter"): (
        lambda v: _set(TELEMETRY, counter=int(v)),
        ("counter", None),
    ),
    ("TelemetryPosition", "x"): (
        lambda v: _set(TELEMETRY, stage_xy_m=(v, 0.0)),
        ("stage_xy_m", 0),
    ),
    ("TelemetryPosition", "y"): (
        lambda v: _set(TELEMETRY, stage_xy_m=(0.0, v)),
        ("stage_xy_m", 1),
    ),
    ("Status", "move_id"): (
        lambda v: Status("idle", int(v), "done", 0),
        ("move_id", None),
    ),
    ("Status", "sample"): (
        lambda v: Status("idle", 1, "done", int(v)),
        ("sample", None),
    ),
    ("VisionPose", "counter"): (
        lambda v: VisionPose(int(v), (0.0, 0.0, 0.0)),
        ("counter", None),
    ),
    ("VisionPose", "x"): (lambda v: VisionPose(3, (v, 0.0, 0.0)), ("pose", 0)),
    ("VisionPose", "y"): (lambda v: VisionPose(3, (0.0, v, 0.0)), ("pose", 1)),
    ("VisionPose", "theta"): (lambda v: VisionPose(3, (0.0, 0.0, v)), ("pose", 2)),
    ("HostHeartbeat", "counter"): (lambda v: HostHeartbeat(int(v)), ("counter", None)),
    ("TargetHeartbeat", "counter"): (
        lambda v: TargetHeartbeat(int(v), "idle", 0),
        ("counter", None),
    ),
    ("TargetHeartbeat", "sample"): (
        lambda v: TargetHeartbeat(0, "idle", int(v)),
        ("sample", None),
    ),
}

# How to put a name into each enumerated signal.
ENUMS: dict[tuple[str, str], Callable[[str], RtMessage]] = {
    ("Stop", "reason"): lambda n: Stop(n),
    ("Fault", "code"): lambda n: Fault(n, 5, 1),
    ("Event", "type"): lambda n: EventReport(n, 5, 1e-7, 1),
    ("GuardedMoveAck", "result"): lambda n: GuardedMoveAck(3, n, 5),
    ("TareAck", "result"): lambda n: TareAck(n, 5),
    ("ParamSet", "param"): lambda n: ParamSet(n, 1.5, 2),
    ("ParamAck", "param"): lambda n: ParamAck(n, 2, "applied", 1.5),
    ("ParamAck", "result"): lambda n: ParamAck("drop", 2, n, 1.5),
    ("Control", "command"): lambda n: Control(n),
    ("Status", "state"): lambda n: Status(n, 1, "none", 5),
    ("Status", "outcome"): lambda n: Status("idle", 1, n, 5),
    ("TargetHeartbeat", "state"): lambda n: TargetHeartbeat(1, n, 5),
}


def _round_trip(message: RtMessage) -> RtMessage:
    frames = encode(message)
    decoder = Decoder()
    decoded = decoder.decode_all(frames)
    assert len(decoded) == 1 and decoder.pending == 0
    return decoded[0]


def _step(message: str, signal: str) -> float:
    return float(database().get_message_by_name(message).get_signal_by_name(signal).scale)


def _limits(message: str, signal: str) -> tuple[float, float]:
    s = database().get_message_by_name(message).get_signal_by_name(signal)
    low = float(s.minimum)
    if (message, signal) in (("GuardedMoveGo", "max_force"), ("StreamGo", "max_force")):
        low = float(s.scale)  # 0 on the wire means none
    return low, float(s.maximum)


def test_every_signal_has_a_round_trip_case() -> None:
    covered = set(SIGNALS) | set(ENUMS)
    every = {
        (m.name, s.name)
        for m in database().messages
        for s in m.signals
        if not s.name.startswith("until_")
    }
    assert every == covered


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_each_message_round_trips(message: RtMessage) -> None:
    assert _round_trip(message) == message


@pytest.mark.parametrize("key", sorted(SIGNALS), ids="{0[0]}.{0[1]}".format)
def test_values_at_and_near_the_range_ends_round_trip(key: tuple[str, str]) -> None:
    setter, place = SIGNALS[key]
    sig = database().get_message_by_name(key[0]).get_signal_by_name(key[1])
    low, high = _limits(*key)
    if sig.is_float:
        f32 = float(np.finfo(np.float32).max)
        for v in (low, high, 0.0, -1.5, 0.1, f32 / 3):
            assert _get(_round_trip(setter(v)), place) == float(np.float32(v))
        return
    step = _step(*key)
    for v in (low, high, low + step, high - step):
        assert _get(_round_trip(setter(v)), place) == pytest.approx(v, abs=step * 1e-3)
    if step == 1:
        return  # whole numbers: fractions are refused (see below)
    for v, expected in (
        (low + 0.3 * step, low),
        (high - 0.3 * step, high),
    ):
        assert _get(_round_trip(setter(v)), place) == pytest.approx(expected, abs=step * 1e-3)


@pytest.mark.parametrize("key", sorted(SIGNALS), ids="{0[0]}.{0[1]}".format)
def test_values_beyond_the_range_are_refused_naming_the_signal(key: tuple[str, str]) -> None:
    setter, _ = SIGNALS[key]
    sig = database().get_message_by_name(key[0]).get_signal_by_name(key[1])
    low, high = _limits(*key)
    step = 1e36 if sig.is_float else _step(*key)
    for v in (low - step, high + step):
        with pytest.raises(CanRangeError) as info:
            encode(setter(v))
        err = info.value
        # a signal both halves of a message carry is refused in the first
        frames = {
            database().get_message_by_frame_id(f.arbitration_id).name for f in encode(setter(low))
        }
        assert err.signal == key[1] and err.message in frames
        assert f"{err.message}.{key[1]}" in str(err)
        assert f"{high:.12g}" in str(err)
        if sig.unit:
            assert sig.unit in str(err)


@pytest.mark.parametrize("key", sorted(SIGNALS), ids="{0[0]}.{0[1]}".format)
def test_non_finite_values_are_refused(key: tuple[str, str]) -> None:
    setter, _ = SIGNALS[key]
    for v in (float("nan"), float("inf")):
        try:
            message = setter(v)
        except (ValueError, OverflowError):
            continue  # an integer field: int(nan) fails before encoding
        with pytest.raises(CanRangeError, match="not finite"):
            encode(message)


@pytest.mark.parametrize("key", sorted(ENUMS), ids="{0[0]}.{0[1]}".format)
def test_every_name_of_a_value_table_round_trips(key: tuple[str, str]) -> None:
    make = ENUMS[key]
    for name in enum_names(*key):
        message = make(name)
        decoded = _round_trip(message)
        if isinstance(message, ParamSet | ParamAck):
            assert decoded == dataclasses.replace(message, value=1.5)
        else:
            assert decoded == message


@pytest.mark.parametrize("key", sorted(ENUMS), ids="{0[0]}.{0[1]}".format)
def test_unknown_names_are_refused_with_the_known_ones(key: tuple[str, str]) -> None:
    with pytest.raises(CanRangeError) as info:
        encode(ENUMS[key]("no_such_name"))
    assert (info.value.message, info.value.signal) == key
    assert enum_names(*key)[0] in str(info.value)


def test_errors_are_hardware_errors() -> None:
    for cls in (CanRangeError, CanFrameError, CanPairingError):
        assert issubclass(cls, CanMessageError) and issubclass(cls, HardwareError)


def test_fractions_and_non_finite_values_in_whole_number_signals_are_refused() -> None:
    with pytest.raises(CanRangeError, match=r"Fault\.sample: 1\.5 is not a whole number"):
        encode(Fault("nan", 1.5))  # type: ignore[arg-type]
    with pytest.raises(CanRangeError, match=r"Fault\.sample: nan is not finite"):
        encode(Fault("nan", float("nan")))  # type: ignore[arg-type]
    with pytest.raises(CanRangeError, match=r"Stop\.move_id: '3' is not a number"):
        encode(Stop("abort", "3"))  # type: ignore[arg-type]


def test_float_parameters_go_as_float32() -> None:
    (frame,) = encode(ParamSet("tau_min", 1e-4, 3))
    assert struct.unpack("<f", bytes(frame.data[2:6]))[0] == np.float32(1e-4)


# ------------------------------------------------------------------- guarded moves


@pytest.mark.parametrize("until", [frozenset(), frozenset(until_events()), {"pressed"}])
def test_guarded_move_carries_its_until_set(until: frozenset[str]) -> None:
    move = GuardedMove(9, (0.0, 1e-3), 1e-3, until, None)
    target, go = encode(move)
    assert target.arbitration_id < go.arbitration_id
    assert target.data[0] == go.data[0] == 9
    assert _round_trip(move) == dataclasses.replace(move, until=frozenset(until))


def test_guarded_move_without_max_force_sends_zero() -> None:
    move = dataclasses.replace(MOVE, max_force_N=None)
    _, go = encode(move)
    assert bytes(go.data[5:8]) == b"\0\0\0"
    assert _round_trip(move) == move


def test_a_max_force_below_one_step_is_refused_not_taken_as_none() -> None:
    with pytest.raises(CanRangeError, match="below one step"):
        encode(dataclasses.replace(MOVE, max_force_N=4e-12))
    with pytest.raises(CanRangeError, match="max_force"):
        encode(dataclasses.replace(MOVE, max_force_N=0.0))


@pytest.mark.parametrize("bad", ["force_limit", "fault", "done", "no_event"])
def test_until_takes_only_the_events_a_move_can_end_at(bad: str) -> None:
    with pytest.raises(CanRangeError, match=f"GuardedMoveGo.until: {bad} cannot end"):
        encode(dataclasses.replace(MOVE, until=frozenset({"contact", bad})))


def test_a_go_without_its_target_is_a_pairing_error() -> None:
    target, go = encode(MOVE)
    decoder = Decoder()
    with pytest.raises(CanPairingError, match="GuardedMoveGo of move 7") as info:
        decoder.decode(go)
    assert info.value.move_id == 7 and isinstance(info.value, CanFrameError)
    other_target, _ = encode(dataclasses.replace(MOVE, move_id=8))
    assert decoder.decode(other_target) is None
    with pytest.raises(CanPairingError, match="waiting: move 8"):
        decoder.decode(go)
    assert decoder.decode(target) is None and decoder.orphans == 1
    assert decoder.decode(go) == MOVE
    with pytest.raises(CanPairingError):
        decoder.decode(go)  # a target starts one move only


def test_a_stream_go_without_its_bounds_is_a_pairing_error() -> None:
    bounds, go = encode(STREAM)
    decoder = Decoder()
    with pytest.raises(CanPairingError, match="StreamGo of move 5"):
        decoder.decode(go)
    assert decoder.decode(bounds) is None and decoder.pending == 1
    assert decoder.decode(go) == STREAM and decoder.pending == 0
    target, _ = encode(MOVE)
    assert decoder.decode(bounds) is None
    with pytest.raises(CanPairingError, match="GuardedMoveGo"):
        decoder.decode(encode(MOVE)[1])  # a move's halves never pair with a stream's
    assert decoder.decode(target) is None and decoder.decode(go) == STREAM


def test_a_stream_carries_its_until_set_and_no_max_force_as_zero() -> None:
    plain = dataclasses.replace(STREAM, until=frozenset({"obstacle", "pressed"}), max_force_N=None)
    decoded = _round_trip(plain)
    assert decoded == plain
    _, go = encode(plain)
    values = database().get_message_by_name("StreamGo").decode(go.data)
    assert values["max_force"] == 0 and values["until_obstacle"] == 1


# ---------------------------------------------------------------- malformed frames


def test_an_unknown_id_is_a_frame_error() -> None:
    with pytest.raises(CanFrameError, match="unknown arbitration id 0x7FF") as info:
        Decoder().decode(can.Message(arbitration_id=0x7FF, data=b"\0", is_extended_id=False))
    assert info.value.arbitration_id == 0x7FF and info.value.message is None


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_frames_of_the_wrong_length_are_frame_errors(message: RtMessage) -> None:
    for frame in encode(message):
        name = database().get_message_by_frame_id(frame.arbitration_id).name
        data = bytes(frame.data)
        for bad in (data[:-1], data + b"\0"):
            if len(bad) > 8:
                continue
            wrong = can.Message(arbitration_id=frame.arbitration_id, data=bad, is_extended_id=False)
            with pytest.raises(CanFrameError, match=f"{name} .* has {len(bad)} data bytes"):
                Decoder().decode(wrong)


@pytest.mark.parametrize(
    ("frame", "match"),
    [
        (can.Message(arbitration_id=0x10, data=b"\0\0", is_extended_id=True), "extended-id"),
        (
            can.Message(arbitration_id=0x10, is_remote_frame=True, dlc=2, is_extended_id=False),
            "remote",
        ),
        (
            can.Message(arbitration_id=0x10, is_error_frame=True, is_extended_id=False),
            "error frame",
        ),
    ],
)
def test_frames_that_are_no_classic_data_frames_are_refused(frame: can.Message, match: str) -> None:
    with pytest.raises(CanFrameError, match=match):
        Decoder().decode(frame)


def _frame(name: str, data: bytes) -> can.Message:
    fid = database().get_message_by_name(name).frame_id
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


def test_a_code_outside_its_value_table_is_a_frame_error() -> None:
    (event,) = encode(EventReport("contact", 1, 0.0))
    data = bytearray(event.data)
    data[0] = (data[0] & 0xF0) | 0x0F
    with pytest.raises(CanFrameError, match=r"Event\.type: code 15 is not in its value table"):
        Decoder().decode(_frame("Event", bytes(data)))


def test_values_outside_the_dbc_range_are_frame_errors_on_decode() -> None:
    target, go = encode(MOVE)
    zero_id = bytes([0]) + bytes(target.data[1:])
    with pytest.raises(CanFrameError, match=r"GuardedMoveTarget\.move_id: 0 is out of range"):
        Decoder().decode(_frame("GuardedMoveTarget", zero_id))
    decoder = Decoder()
    decoder.decode(target)
    no_speed = bytes(go.data[:1]) + b"\0\0\0" + bytes(go.data[4:])
    with pytest.raises(CanFrameError, match=r"GuardedMoveGo\.speed: 0 m/s is out of range"):
        decoder.decode(_frame("GuardedMoveGo", no_speed))
    nan = bytes([1, 0]) + struct.pack("<f", float("nan"))
    with pytest.raises(CanFrameError, match=r"ParamSet\.value: nan is not finite"):
        Decoder().decode(_frame("ParamSet", nan))


def test_value_tables_of_parameter_values() -> None:
    assert value_table("DetectorKind")["envelope"] == 4
    assert value_table("Direction") == {"rising": 0, "falling": 1}
    with pytest.raises(KeyError):
        value_table("Nothing")


# ------------------------------------------------------------------------ telemetry


def _samples(counters: list[int]) -> list[TelemetrySample]:
    return [TelemetrySample(c, c / 1e12, (c / 1e9, -c / 1e9), (c % 7) / 1e10) for c in counters]


def test_telemetry_halves_pair_by_counter_in_either_order() -> None:
    samples = _samples([1, 2, 3])
    frames = encode_all(samples)
    frames[2], frames[3] = frames[3], frames[2]  # position before force for sample 2
    decoder = Decoder()
    assert decoder.decode_all(frames) == samples
    assert decoder.orphans == 0 and decoder.pending == 0


def test_a_lost_telemetry_frame_shows_as_a_gap() -> None:
    samples = _samples(list(range(65530, 65536)) + list(range(0, 6)))
    frames = encode_all(samples)
    del frames[2 * 3 + 1]  # position of counter 65533
    del frames[2 * 8]  # force of counter 2 (index shifted by the first deletion)
    decoder = Decoder()
    got = decoder.decode_all(frames)
    assert [s.counter for s in got] == [65530, 65531, 65532, 65534, 65535, 0, 1, 3, 4, 5]
    assert decoder.orphans == 2
    numbers, gaps = unwrap_counters([s.counter for s in got], origin=65530)
    assert numbers == [65530, 65531, 65532, 65534, 65535, 65536, 65537, 65539, 65540, 65541]
    assert gaps == [Gap(first_missing=65533, missing=1), Gap(first_missing=65538, missing=1)]


def test_unwrapping_with_a_decimation_step() -> None:
    unwrapper = CounterUnwrapper(step=5)
    assert [unwrapper.unwrap(c) for c in (0, 5, 10, 25, 30)] == [0, 5, 10, 25, 30]
    assert unwrapper.gaps == [Gap(first_missing=15, missing=2)] and unwrapper.lost == 2


def test_duplicates_and_late_counters_do_not_move_the_stream() -> None:
    unwrapper = CounterUnwrapper()
    assert [unwrapper.unwrap(c) for c in (65535, 0, 0, 65535, 1)] == [
        65535,
        65536,
        65536,
        65535,
        65537,
    ]
    assert unwrapper.duplicates == 1 and unwrapper.backward == 1 and unwrapper.gaps == []
    assert unwrapper.last == 65537


def test_resync_places_the_stream_after_a_long_loss() -> None:
    unwrapper = CounterUnwrapper(origin=0)
    assert unwrapper.unwrap(10) == 10
    unwrapper.resync(10 * 65536 + 3)
    assert unwrapper.unwrap(5) == 10 * 65536 + 5
    assert unwrapper.unwrap(6) == 10 * 65536 + 6
    with pytest.raises(ValueError, match="16-bit"):
        unwrapper.unwrap(65536)


def test_telemetry_is_packed_as_the_dbc_says() -> None:
    """Telemetry skips cantools on the way out and in; its bytes and values must be the
    ones cantools makes and reads from the DBC."""
    import random

    from micropush.hardware.rt import messages

    rng = random.Random(5)
    force_sig = database().get_message_by_name("TelemetryForce")
    for _ in range(300):
        msg = TelemetrySample(
            rng.randrange(0, 65536),
            rng.uniform(-2.1e-3, 2.1e-3),
            (rng.uniform(-8.3e-3, 8.3e-3), rng.uniform(-8.3e-3, 8.3e-3)),
            rng.uniform(-3.2e-6, 3.2e-6),
        )
        fast = encode(msg)
        slow = [messages._encode_frame(n, v) for n, v in messages._signals_of(msg)]
        assert [(f.arbitration_id, bytes(f.data)) for f in fast] == [
            (f.arbitration_id, bytes(f.data)) for f in slow
        ]
        (back,) = Decoder().decode_all(fast)
        raw = force_sig.decode(bytes(fast[0].data))
        assert back.counter == msg.counter and back.force_N == pytest.approx(raw["force"])
        assert back.force_N == pytest.approx(msg.force_N, abs=0.5e-12)
        assert back.stage_xy_m[0] == pytest.approx(msg.stage_xy_m[0], abs=0.5e-9)
        assert back.zero_drift_N == pytest.approx(msg.zero_drift_N, abs=0.5e-10)
    with pytest.raises(CanRangeError, match=r"TelemetryForce\.force"):
        encode(TelemetrySample(1, 3e-3, (0.0, 0.0)))
