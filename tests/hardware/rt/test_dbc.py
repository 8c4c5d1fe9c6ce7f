"""The DBC file of the realtime target: it loads, is documented, and fits the design."""

from __future__ import annotations

from importlib import resources

import cantools
import pytest

from micropush.events import MOVE_EVENTS, SIGNAL_EVENTS
from micropush.hardware.rt import COUNTER_BITS, DBC_FILE, database, enum_names, until_events
from micropush.signals.detectors import DETECTOR_KINDS
from micropush.spec.limits import LimitsSpec, TravelSpec
from micropush.spec.profile import BaselineSpec

# The order of urgency the design asks for (lower id = more urgent).
PRIORITY = [
    "Stop",
    "Fault",
    "Event",
    "GuardedMoveTarget",
    "GuardedMoveGo",
    "Setpoint",
    "ParamSet",
    "ParamAck",
    "TelemetryForce",
    "TelemetryPosition",
    "Status",
    "HostHeartbeat",
    "TargetHeartbeat",
]
ENUMS = {"reason", "code", "type", "result", "param", "command", "state", "outcome"}


def test_the_shipped_file_loads_strictly_with_cantools() -> None:
    text = resources.files("micropush.hardware.rt").joinpath(DBC_FILE).read_text("ascii")
    db = cantools.database.load_string(text, database_format="dbc", strict=True)
    assert {m.name for m in db.messages} == {m.name for m in database().messages}
    assert database() is database()


def test_every_message_signal_and_node_has_a_comment() -> None:
    db = database()
    missing = [m.name for m in db.messages if not m.comment]
    missing += [f"{m.name}.{s.name}" for m in db.messages for s in m.signals if not s.comment]
    missing += [n.name for n in db.nodes if not n.comment]
    assert not missing


def test_frames_are_classic_with_standard_ids_and_known_senders() -> None:
    db = database()
    nodes = {n.name for n in db.nodes}
    assert nodes == {"Host", "Target"}
    for m in db.messages:
        assert not m.is_extended_frame and m.frame_id <= 0x7FF, m.name
        assert 1 <= m.length <= 8, m.name
        assert set(m.senders) <= nodes and m.senders, m.name
    ids = [m.frame_id for m in db.messages]
    assert len(ids) == len(set(ids))


def test_ids_follow_the_order_of_urgency() -> None:
    ids = [database().get_message_by_name(name).frame_id for name in PRIORITY]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)


def test_enumerations_have_value_tables() -> None:
    for m in database().messages:
        for s in m.signals:
            if s.name in ENUMS:
                assert s.choices, f"{m.name}.{s.name} has no VAL_ table"


def test_event_names_are_those_of_the_signals_package() -> None:
    moves = SIGNAL_EVENTS + MOVE_EVENTS
    assert enum_names("Event", "type") == moves
    assert until_events() == moves
    outcomes = set(enum_names("Status", "outcome"))
    assert set(moves) | {"done", "stopped", "force_limit", "fault"} <= outcomes
    assert enum_names("Status", "state") == enum_names("TargetHeartbeat", "state")


def test_fault_codes_cover_what_stops_a_target() -> None:
    wanted = {"heartbeat_lost", "force_limit", "travel_limit", "sensor_stall", "nan"}
    assert wanted | {"bus_error", "bad_frame"} <= set(enum_names("Fault", "code"))


def test_parameters_cover_every_detector_setting_and_the_rig_limits() -> None:
    params = set(enum_names("ParamSet", "param"))
    assert enum_names("ParamSet", "param") == enum_names("ParamAck", "param")
    fields = {f for kind in DETECTOR_KINDS.values() for f in kind.spec.model_fields}
    assert fields - params == set(), "detector settings without a parameter id"
    baseline = {f"baseline_{f}" for f in BaselineSpec.model_fields}
    assert baseline - params == set()
    assert {"force_limit", "fault_stall", "heartbeat_timeout", "telemetry_decimation"} <= params


def _frame_bits(length: int) -> int:
    """Bits of a classic frame with an 11-bit id and ``length`` data bytes, worst-case
    stuffing included (34 + 8n bits are stuffed, one bit per four)."""
    return 47 + 8 * length + (34 + 8 * length - 1) // 4


def test_telemetry_fits_the_bus_at_2_kHz() -> None:
    db = database()
    bits = sum(_frame_bits(db.get_message_by_name(n).length) for n in PRIORITY[8:10])
    assert 2000 * bits < 0.6 * 1_000_000


def test_telemetry_halves_share_a_16_bit_counter() -> None:
    db = database()
    for name in ("TelemetryForce", "TelemetryPosition", "Setpoint"):
        counter = db.get_message_by_name(name).get_signal_by_name("counter")
        assert counter.length == COUNTER_BITS == 16 and not counter.is_signed


@pytest.mark.parametrize(
    ("message", "signal"),
    [
        ("TelemetryPosition", "x"),
        ("TelemetryPosition", "y"),
        ("GuardedMoveTarget", "target_x"),
        ("GuardedMoveTarget", "target_y"),
        ("Setpoint", "target_x"),
        ("Setpoint", "target_y"),
    ],
)
def test_positions_are_nanometres_over_the_default_travel(message: str, signal: str) -> None:
    s = database().get_message_by_name(message).get_signal_by_name(signal)
    assert s.unit == "m" and s.scale == 1e-9 and s.length == 24 and s.is_signed
    travel = TravelSpec()
    low = min(travel.x[0], travel.y[0])
    high = max(travel.x[1], travel.y[1])
    assert s.minimum <= low and s.maximum >= high
    assert s.maximum == pytest.approx(8.388607e-3)


def test_forces_cover_the_default_force_limit() -> None:
    db = database()
    limit = LimitsSpec().force
    force = db.get_message_by_name("TelemetryForce").get_signal_by_name("force")
    assert force.scale == 1e-12 and force.maximum > 100 * limit
    for message, signal in [("Event", "value"), ("GuardedMoveGo", "max_force")]:
        s = db.get_message_by_name(message).get_signal_by_name(signal)
        assert s.unit == "N" and s.maximum > 5 * limit, f"{message}.{signal}"
