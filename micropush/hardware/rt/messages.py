"""The CAN message set of the realtime target, as typed messages in SI units.

The frames are defined once, in ``micropush_rt.dbc`` beside this module (classic CAN,
1 Mbit/s, 11-bit identifiers; the lower the identifier, the more urgent). cantools reads
it and packs, scales and range-checks every signal; this module turns its signal dicts
into frozen dataclasses with SI floats (m, m/s, N) and names for enumerations, and back.

Two messages take two frames each:

- :class:`GuardedMove` is ``GuardedMoveTarget`` (where to) then ``GuardedMoveGo`` (how,
  and what ends it). Both carry the move id; the target starts the move only on a Go
  whose id matches the last Target frame, so a lost half can never start a wrong move.
- :class:`StreamMove` is ``StreamBounds`` (its box, timeout and duration) then
  ``StreamGo`` (its speed bound and what ends it), paired by move id in the same way.
- :class:`TelemetrySample` is ``TelemetryForce`` plus ``TelemetryPosition`` with the same
  16-bit counter (the low bits of the run-wide sample number).

:func:`encode` turns a message into its frames; a :class:`Decoder` turns frames back
into messages, pairing the halves. :class:`CounterUnwrapper` turns the wrapping counters
into run-wide sample numbers and reports the samples lost between them.

Errors (rooted in :class:`~micropush.errors.HardwareError`)::

    CanMessageError
    ├── CanRangeError       encode: a value outside its signal's range (or not a name
    │                       of its value table), named with its range in SI units
    └── CanFrameError       decode: an unknown id, a wrong length, a value outside the
        │                   signal's range or value table, not a classic data frame
        └── CanPairingError a second half (GuardedMoveGo, StreamGo) without its first
"""

from __future__ import annotations

import math
import numbers
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any, TypeAlias, cast

import can
import cantools
from cantools.database.can import Database
from cantools.database.can import Message as DbMessage
from cantools.database.can.signal import Signal
from cantools.database.errors import EncodeError

from micropush.errors import HardwareError

__all__ = [
    "COUNTER_BITS",
    "DBC_FILE",
    "CanFrameError",
    "CanMessageError",
    "CanPairingError",
    "CanRangeError",
    "Control",
    "CounterUnwrapper",
    "Decoder",
    "EventReport",
    "Fault",
    "Gap",
    "GuardedMove",
    "GuardedMoveAck",
    "HostHeartbeat",
    "ParamAck",
    "ParamSet",
    "RtMessage",
    "Setpoint",
    "Status",
    "Stop",
    "StreamMove",
    "Tare",
    "TareAck",
    "TargetHeartbeat",
    "TelemetrySample",
    "Velocity",
    "VisionPose",
    "database",
    "encode",
    "encode_all",
    "enum_names",
    "until_events",
    "unwrap_counters",
    "value_table",
]

#: The message database, shipped beside this module.
DBC_FILE = "micropush_rt.dbc"
#: Width of the telemetry and setpoint counters, bits.
COUNTER_BITS = 16


# ----------------------------------------------------------------------------- errors


class CanMessageError(HardwareError):
    """A message of the realtime target's set could not be encoded or decoded."""


class CanRangeError(CanMessageError):
    """A value cannot be encoded: outside its signal's range, not finite, not a whole
    number where one is expected, or not a name of the signal's value table.

    Attributes carry the DBC message and signal names, the value (SI), the range (SI) and
    the signal's unit (``""`` if it has none).
    """

    def __init__(
        self,
        text: str,
        *,
        message: str,
        signal: str,
        value: object,
        minimum: float | None = None,
        maximum: float | None = None,
        unit: str = "",
    ) -> None:
        self.message = message
        self.signal = signal
        self.value = value
        self.minimum = minimum
        self.maximum = maximum
        self.unit = unit
        super().__init__(text)


class CanFrameError(CanMessageError):
    """A received frame is not a valid frame of the message set.

    ``arbitration_id`` is the frame's identifier, ``message`` the DBC message name where
    the identifier is known (``None`` otherwise).
    """

    def __init__(self, text: str, *, arbitration_id: int, message: str | None = None) -> None:
        self.arbitration_id = arbitration_id
        self.message = message
        super().__init__(text)


class CanPairingError(CanFrameError):
    """The second half of a two-frame message came without its first (``move_id``)."""

    def __init__(self, text: str, *, arbitration_id: int, message: str, move_id: int) -> None:
        self.move_id = move_id
        super().__init__(text, arbitration_id=arbitration_id, message=message)


# --------------------------------------------------------------------------- database


@cache
def database() -> Database:
    """The message database (read once from the DBC file shipped with the package)."""
    text = resources.files(__package__).joinpath(DBC_FILE).read_text(encoding="ascii")
    return cast(Database, cantools.database.load_string(text, database_format="dbc", strict=True))


def _message(name: str) -> DbMessage:
    return database().get_message_by_name(name)


@cache
def enum_names(message: str, signal: str) -> tuple[str, ...]:
    """The names of a signal's value table, in code order (``enum_names("Fault", "code")``)."""
    sig = _message(message).get_signal_by_name(signal)
    if not sig.choices:
        raise KeyError(f"{message}.{signal} has no value table")
    return tuple(str(sig.choices[k]) for k in sorted(cast(Mapping[int, Any], sig.choices)))


@cache
def value_table(name: str) -> dict[str, int]:
    """A named value table of the DBC (``DetectorKind``, ``Direction``): name -> code, the
    codes a ``ParamSet`` of ``kind`` or ``direction`` takes as its value."""
    dbc = database().dbc
    tables = dbc.value_tables if dbc is not None else None
    if not tables or name not in tables:
        raise KeyError(f"no value table {name!r} in {DBC_FILE}")
    return {str(v): int(k) for k, v in sorted(tables[name].items())}


@cache
def until_events() -> tuple[str, ...]:
    """The events a guarded move can be told to end at, in bit order of its mask."""
    go = _message("GuardedMoveGo")
    bits = sorted((s.start, s.name) for s in go.signals if s.name.startswith("until_"))
    return tuple(name.removeprefix("until_") for _, name in bits)


def _unit(sig: Signal) -> str:
    return sig.unit or ""


def _with_unit(value: object, unit: str) -> str:
    if isinstance(value, float):
        return f"{value:.12g} {unit}" if unit else f"{value:.12g}"
    return repr(value) if isinstance(value, str) else f"{value}"


def _range_text(sig: Signal) -> str:
    unit = _unit(sig)
    lo = f"{sig.minimum:.12g}" if sig.minimum is not None else "-inf"
    hi = f"{sig.maximum:.12g}" if sig.maximum is not None else "inf"
    return f"[{lo}, {hi}]" + (f" {unit}" if unit else "")


def _outside(sig: Signal, value: float) -> bool:
    """Whether ``value`` (SI) lies outside the signal's range, with cantools' tolerance."""
    tol = abs(sig.conversion.scale) * 1e-6
    if sig.minimum is not None and value < sig.minimum - tol:
        return True
    return sig.maximum is not None and value > sig.maximum + tol


def _code(message: str, signal: str, name: str) -> int:
    """The code of ``name`` in a signal's value table; CanRangeError if it has none."""
    sig = _message(message).get_signal_by_name(signal)
    for code, named in cast(Mapping[int, Any], sig.choices).items():
        if str(named) == name:
            return int(code)
    raise CanRangeError(
        f"{message}.{signal}: {name!r} is not one of {', '.join(enum_names(message, signal))}",
        message=message,
        signal=signal,
        value=name,
    )


# --------------------------------------------------------------------------- messages


def _xy(value: Iterable[float]) -> tuple[float, float]:
    x, y = value
    return (float(x), float(y))


@dataclass(frozen=True)
class Stop:
    """Stop motion at once. ``reason``: ``host_request``, ``timeout``, ``interrupted``,
    ``abort``; ``move_id`` 0 stops whatever moves."""

    reason: str = "host_request"
    move_id: int = 0


@dataclass(frozen=True)
class Fault:
    """The target stopped on a fault (``code``, a name of ``Fault.code``'s table) found on
    run-wide ``sample``, during move ``move_id`` (0: none)."""

    code: str
    sample: int
    move_id: int = 0


@dataclass(frozen=True)
class EventReport:
    """An event of the fast loop (the DBC's ``Event``): its ``type``, the run-wide
    ``sample`` it fell on, the detector's value ``value_N`` (N, 1 nN steps, +-524 uN) and
    the move running (0: none)."""

    type: str
    sample: int
    value_N: float
    move_id: int = 0


@dataclass(frozen=True)
class GuardedMove:
    """Move straight to ``target_xy_m`` (m) at ``speed_m_per_s`` (m/s) until one of the
    events in ``until`` (see :func:`until_events`), the force limit or a fault; with
    ``max_force_N`` (N, >= 10 pN) the zeroed force reaching it is the ``pressed`` event.
    Positions in 1 nm steps within +-8.388608 mm, speeds in 1 nm/s steps up to 16.8 mm/s.
    """

    move_id: int
    target_xy_m: tuple[float, float]
    speed_m_per_s: float
    until: frozenset[str] = field(default_factory=frozenset)
    max_force_N: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "target_xy_m", _xy(self.target_xy_m))
        object.__setattr__(self, "until", frozenset(self.until))


@dataclass(frozen=True)
class GuardedMoveAck:
    """The target's answer to a guarded move: ``result`` ``accepted`` (the move started on
    run-wide ``start_sample`` and is planned to take ``planned_s``, s, in 1 ms steps) or why
    not (``busy``, ``no_target``, ``out_of_travel`` ...)."""

    move_id: int
    result: str
    start_sample: int
    planned_s: float = 0.0

    @property
    def accepted(self) -> bool:
        return self.result == "accepted"


@dataclass(frozen=True)
class Setpoint:
    """A position setpoint (m) the servo tracks at once; ``counter`` wraps at 65536."""

    counter: int
    target_xy_m: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "target_xy_m", _xy(self.target_xy_m))


@dataclass(frozen=True)
class StreamMove:
    """Start a streamed move (see :mod:`micropush.hardware.streams`) at rest from where
    the stage is: a travel box ``reach_xy_m`` (m, 1 um steps, up to 16.383 mm) to each
    side, at most ``timeout_s`` (s, 0.1 ms steps, up to 0.4095 s) between commands, at
    most ``duration_s`` (s, 10 ms steps, up to 655.35 s) in all, never faster than
    ``max_speed_m_per_s``; it ends on the events in ``until`` or, with ``max_force_N``,
    ``pressed``, as a :class:`GuardedMove` does. :class:`Velocity` and :class:`Setpoint`
    then steer it."""

    move_id: int
    reach_xy_m: tuple[float, float]
    timeout_s: float
    duration_s: float
    max_speed_m_per_s: float
    until: frozenset[str] = field(default_factory=frozenset)
    max_force_N: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "reach_xy_m", _xy(self.reach_xy_m))
        object.__setattr__(self, "until", frozenset(self.until))


@dataclass(frozen=True)
class Velocity:
    """A velocity (m/s, 1 nm/s steps, +-8.388608 mm/s) a running stream moves at from the
    next sample on; ``counter`` counts Velocity and Setpoint frames and wraps at 65536."""

    counter: int
    velocity_xy_m_per_s: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity_xy_m_per_s", _xy(self.velocity_xy_m_per_s))


@dataclass(frozen=True)
class Tare:
    """A new force zero ``offset_N`` (N, 1 pN steps, +-2.1 mN) from the next sample on, and
    the RMS noise ``noise_N`` (N, 0 to 16.8 uN) measured over the tare."""

    offset_N: float
    noise_N: float


@dataclass(frozen=True)
class TareAck:
    """The target's answer to a tare: ``accepted`` (first zeroed sample ``sample``) or why
    not."""

    result: str
    sample: int

    @property
    def accepted(self) -> bool:
        return self.result == "accepted"


@dataclass(frozen=True)
class ParamSet:
    """Set parameter ``param`` (a name of ``ParamSet.param``'s table) of ``slot`` (0: the
    rig, 1-16: a detector) to ``value`` in its SI unit; sent as float32."""

    param: str
    value: float
    slot: int = 0


@dataclass(frozen=True)
class ParamAck:
    """The target's answer to a ParamSet: ``applied`` (``value`` as applied, float32) or why
    not (``value`` the one in force)."""

    param: str
    slot: int
    result: str
    value: float

    @property
    def applied(self) -> bool:
        return self.result == "applied"


@dataclass(frozen=True)
class Control:
    """Run control: ``start_run``, ``end_run`` or ``reset_fault``."""

    command: str


@dataclass(frozen=True)
class TelemetrySample:
    """One telemetry sample: ``counter`` (the low 16 bits of its run-wide sample number),
    the force reading ``force_N`` (N, not zeroed, 1 pN steps, +-2.1 mN), the stage
    position ``stage_xy_m`` (m, 1 nm steps, +-8.388608 mm), and ``zero_drift_N`` (N, 0.1 nN
    steps, +-3.28 uN): the zero the detectors used less the last tare's offset."""

    counter: int
    force_N: float
    stage_xy_m: tuple[float, float]
    zero_drift_N: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "stage_xy_m", _xy(self.stage_xy_m))


@dataclass(frozen=True)
class Status:
    """The target's ``state``, the active or last move and its ``outcome``, and the
    run-wide sample of the last change."""

    state: str
    move_id: int
    outcome: str
    sample: int


@dataclass(frozen=True)
class HostHeartbeat:
    """The host is alive (``counter`` wraps at 256)."""

    counter: int


@dataclass(frozen=True)
class VisionPose:
    """A pose estimate ``(x, y, theta)`` (m, m, rad) of the part from the vision system,
    for the frame of the sample whose low 8 bits are ``counter``."""

    counter: int
    pose: tuple[float, float, float]


@dataclass(frozen=True)
class TargetHeartbeat:
    """The target is alive: its heartbeat ``counter``, ``state`` and run-wide ``sample``."""

    counter: int
    state: str
    sample: int


#: Any message of the set.
RtMessage: TypeAlias = (
    Stop
    | Fault
    | EventReport
    | GuardedMove
    | GuardedMoveAck
    | Setpoint
    | StreamMove
    | Velocity
    | Tare
    | TareAck
    | ParamSet
    | ParamAck
    | Control
    | TelemetrySample
    | VisionPose
    | Status
    | HostHeartbeat
    | TargetHeartbeat
)

_Frame: TypeAlias = tuple[str, dict[str, Any]]


# ---------------------------------------------------------------------------- encoding


def _signals_of(msg: RtMessage) -> list[_Frame]:
    """The DBC message names and signal values (SI, codes for names) of ``msg``."""
    match msg:
        case Stop():
            return [
                ("Stop", {"reason": _code("Stop", "reason", msg.reason), "move_id": msg.move_id})
            ]
        case Fault():
            code = _code("Fault", "code", msg.code)
            return [("Fault", {"code": code, "move_id": msg.move_id, "sample": msg.sample})]
        case EventReport():
            return [
                (
                    "Event",
                    {
                        "type": _code("Event", "type", msg.type),
                        "move_id": msg.move_id,
                        "sample": msg.sample,
                        "value": msg.value_N,
                    },
                )
            ]
        case GuardedMove():
            return _guarded_move_frames(msg)
        case GuardedMoveAck():
            result = _code("GuardedMoveAck", "result", msg.result)
            return [
                (
                    "GuardedMoveAck",
                    {
                        "move_id": msg.move_id,
                        "result": result,
                        "start_sample": msg.start_sample,
                        "planned": msg.planned_s,
                    },
                )
            ]
        case Setpoint():
            x, y = msg.target_xy_m
            return [("Setpoint", {"counter": msg.counter, "target_x": x, "target_y": y})]
        case StreamMove():
            return _stream_frames(msg)
        case Velocity():
            vx, vy = msg.velocity_xy_m_per_s
            return [("Velocity", {"counter": msg.counter, "vx": vx, "vy": vy})]
        case Tare():
            return [("Tare", {"offset": msg.offset_N, "noise": msg.noise_N})]
        case TareAck():
            return [
                (
                    "TareAck",
                    {"result": _code("TareAck", "result", msg.result), "sample": msg.sample},
                )
            ]
        case ParamSet():
            param = _code("ParamSet", "param", msg.param)
            return [("ParamSet", {"param": param, "slot": msg.slot, "value": msg.value})]
        case ParamAck():
            return [
                (
                    "ParamAck",
                    {
                        "param": _code("ParamAck", "param", msg.param),
                        "slot": msg.slot,
                        "result": _code("ParamAck", "result", msg.result),
                        "value": msg.value,
                    },
                )
            ]
        case Control():
            return [("Control", {"command": _code("Control", "command", msg.command)})]
        case TelemetrySample():
            x, y = msg.stage_xy_m
            return [
                (
                    "TelemetryForce",
                    {"counter": msg.counter, "force": msg.force_N, "zero_drift": msg.zero_drift_N},
                ),
                ("TelemetryPosition", {"counter": msg.counter, "x": x, "y": y}),
            ]
        case VisionPose():
            x, y, theta = msg.pose
            return [("VisionPose", {"counter": msg.counter, "x": x, "y": y, "theta": theta})]
        case Status():
            return [
                (
                    "Status",
                    {
                        "state": _code("Status", "state", msg.state),
                        "move_id": msg.move_id,
                        "outcome": _code("Status", "outcome", msg.outcome),
                        "sample": msg.sample,
                    },
                )
            ]
        case HostHeartbeat():
            return [("HostHeartbeat", {"counter": msg.counter})]
        case TargetHeartbeat():
            state = _code("TargetHeartbeat", "state", msg.state)
            return [
                ("TargetHeartbeat", {"counter": msg.counter, "state": state, "sample": msg.sample})
            ]
    raise TypeError(f"not a message of the realtime target's set: {msg!r}")


def _ends(go_name: str, until: frozenset[str], max_force_N: float | None) -> dict[str, Any]:
    """The ``until_*`` bits and ``max_force`` of a Go frame (``GuardedMoveGo``,
    ``StreamGo``), checked."""
    events = until_events()
    unknown = sorted(until - set(events))
    if unknown:
        raise CanRangeError(
            f"{go_name}.until: {', '.join(unknown)} cannot end a guarded move; it takes "
            f"{', '.join(events)} (the force limit and faults end every move)",
            message=go_name,
            signal="until",
            value=until,
        )
    max_force = _message(go_name).get_signal_by_name("max_force")
    if max_force_N is None:
        raw_force = 0.0
    else:
        raw_force = float(max_force_N)
        if math.isfinite(raw_force) and round(raw_force / max_force.conversion.scale) < 1:
            raise CanRangeError(
                f"{go_name}.max_force: {raw_force:g} N is below one step "
                f"({max_force.conversion.scale:g} N; 0 means none): give None or a force in "
                f"[{max_force.conversion.scale:g}, {max_force.maximum:.12g}] N",
                message=go_name,
                signal="max_force",
                value=raw_force,
                minimum=max_force.conversion.scale,
                maximum=max_force.maximum,
                unit="N",
            )
    values: dict[str, Any] = {"max_force": raw_force}
    values.update({f"until_{e}": int(e in until) for e in events})
    return values


def _guarded_move_frames(msg: GuardedMove) -> list[_Frame]:
    x, y = msg.target_xy_m
    go_values = {"move_id": msg.move_id, "speed": msg.speed_m_per_s}
    go_values |= _ends("GuardedMoveGo", msg.until, msg.max_force_N)
    return [
        ("GuardedMoveTarget", {"move_id": msg.move_id, "target_x": x, "target_y": y}),
        ("GuardedMoveGo", go_values),
    ]


def _stream_frames(msg: StreamMove) -> list[_Frame]:
    rx, ry = msg.reach_xy_m
    bounds = {
        "move_id": msg.move_id,
        "reach_x": rx,
        "reach_y": ry,
        "timeout": msg.timeout_s,
        "duration": msg.duration_s,
    }
    go_values = {"move_id": msg.move_id, "max_speed": msg.max_speed_m_per_s}
    go_values |= _ends("StreamGo", msg.until, msg.max_force_N)
    return [("StreamBounds", bounds), ("StreamGo", go_values)]


def _is_integer_signal(sig: Signal) -> bool:
    return not sig.is_float and sig.conversion.scale == 1 and sig.conversion.offset == 0


def _check_value(db_msg: DbMessage, sig: Signal, value: Any) -> None:
    """Refuse what cantools would pass or fail unclearly: non-numbers, non-finite values,
    fractions in whole-number signals."""

    def refuse(why: str) -> CanRangeError:
        return CanRangeError(
            f"{db_msg.name}.{sig.name}: {_with_unit(value, _unit(sig))} {why}",
            message=db_msg.name,
            signal=sig.name,
            value=value,
            minimum=sig.minimum,
            maximum=sig.maximum,
            unit=_unit(sig),
        )

    if not isinstance(value, numbers.Real):
        raise refuse("is not a number")
    if not math.isfinite(float(value)):
        raise refuse(f"is not finite; expected a value in {_range_text(sig)}")
    if _is_integer_signal(sig) and not (
        isinstance(value, numbers.Integral) or float(value).is_integer()
    ):
        raise refuse(f"is not a whole number; expected one in {_range_text(sig)}")


def _encode_frame(name: str, values: dict[str, Any]) -> can.Message:
    db_msg = _message(name)
    for sig_name, value in values.items():
        _check_value(db_msg, db_msg.get_signal_by_name(sig_name), value)
    try:
        data = db_msg.encode(values, scaling=True, strict=True)
    except (EncodeError, OverflowError, ValueError) as exc:
        for sig_name, value in values.items():
            sig = db_msg.get_signal_by_name(sig_name)
            if _outside(sig, float(value)):
                raise CanRangeError(
                    f"{name}.{sig_name}: {_with_unit(float(value), _unit(sig))} is out of "
                    f"range {_range_text(sig)}",
                    message=name,
                    signal=sig_name,
                    value=value,
                    minimum=sig.minimum,
                    maximum=sig.maximum,
                    unit=_unit(sig),
                ) from None
        raise CanRangeError(
            f"{name}: cannot encode {values}: {exc}", message=name, signal="", value=values
        ) from exc
    return can.Message(
        arbitration_id=db_msg.frame_id, data=data, is_extended_id=False, dlc=len(data)
    )


#: Telemetry frames' ids; they carry every sample, so they are packed and read directly
#: (the DBC's layout, checked against cantools by the tests), not through cantools.
TELEMETRY_FORCE_ID, TELEMETRY_POSITION_ID = 0x100, 0x101
_TELEMETRY_FORCE = struct.Struct("<Hih")
_I24 = 1 << 23


def _telemetry_frames(msg: TelemetrySample) -> list[can.Message] | None:
    """The two frames of a telemetry sample, or None when a value needs the checked path."""
    try:
        force = round(msg.force_N * 1e12)
        drift = round(msg.zero_drift_N * 1e10)
        x = round(msg.stage_xy_m[0] * 1e9)
        y = round(msg.stage_xy_m[1] * 1e9)
    except (ValueError, OverflowError):
        return None
    counter = msg.counter
    if not (
        0 <= counter <= 0xFFFF
        and -(1 << 31) <= force < 1 << 31
        and -(1 << 15) <= drift < 1 << 15
        and -_I24 <= x < _I24
        and -_I24 <= y < _I24
    ):
        return None
    first = _TELEMETRY_FORCE.pack(counter, force, drift)
    second = (
        counter.to_bytes(2, "little")
        + x.to_bytes(3, "little", signed=True)
        + y.to_bytes(3, "little", signed=True)
    )
    return [
        can.Message(arbitration_id=TELEMETRY_FORCE_ID, data=first, is_extended_id=False, dlc=8),
        can.Message(arbitration_id=TELEMETRY_POSITION_ID, data=second, is_extended_id=False, dlc=8),
    ]


def encode(message: RtMessage) -> list[can.Message]:
    """The frames of ``message``, in the order to send them (two for a guarded move and a
    telemetry sample). Raises :class:`CanRangeError` naming the signal, the value and its
    range (SI) for a value the frame cannot carry."""
    if isinstance(message, TelemetrySample):
        fast = _telemetry_frames(message)
        if fast is not None:
            return fast
    return [_encode_frame(name, values) for name, values in _signals_of(message)]


def encode_all(messages: Iterable[RtMessage]) -> list[can.Message]:
    """The frames of every message, in order."""
    return [frame for m in messages for frame in encode(m)]


# ---------------------------------------------------------------------------- decoding


def _scaled(sig: Signal, raw: int | float) -> int | float:
    """The SI value of a raw signal value. A scale of 1/k (k whole) divides by k, so that
    1000000 steps of 1 nm read 0.001 m exactly, not 0.0010000000000000002."""
    if sig.is_float or _is_integer_signal(sig):
        return raw
    scale, offset = float(sig.conversion.scale), float(sig.conversion.offset)
    inverse = round(1.0 / scale)
    if inverse > 1 and math.isclose(1.0 / inverse, scale, rel_tol=1e-12):
        return raw / inverse + offset
    return raw * scale + offset


@dataclass(frozen=True)
class _ForceHalf:
    counter: int
    force_N: float
    zero_drift_N: float


@dataclass(frozen=True)
class _PositionHalf:
    counter: int
    xy_m: tuple[float, float]


class Decoder:
    """Turns received frames into messages, pairing the halves of two-frame messages.

    A telemetry half waits for the other half with the same counter; a half whose partner
    never came is dropped when a half of another sample arrives (counted in
    :attr:`orphans`; the counter gap then shows the lost sample). A ``GuardedMoveGo`` whose
    move id differs from the last ``GuardedMoveTarget`` raises :class:`CanPairingError`;
    each Target frame starts at most one move. Frames are checked against the DBC: length,
    value tables and ranges; any violation raises :class:`CanFrameError`.
    """

    def __init__(self) -> None:
        self._force: _ForceHalf | None = None
        self._position: _PositionHalf | None = None
        self._target: tuple[int, tuple[float, float]] | None = None
        self._bounds: tuple[int, dict[str, Any]] | None = None
        self.orphans = 0

    @property
    def pending(self) -> int:
        """Halves waiting for their partner."""
        halves = (self._force, self._position, self._target, self._bounds)
        return sum(h is not None for h in halves)

    def reset(self) -> None:
        """Forget every waiting half."""
        self._force = self._position = None
        self._target = None
        self._bounds = None

    def decode_all(self, frames: Iterable[can.Message]) -> list[RtMessage]:
        """Decode frames in order, returning the complete messages."""
        out = []
        for frame in frames:
            message = self.decode(frame)
            if message is not None:
                out.append(message)
        return out

    def decode(self, frame: can.Message) -> RtMessage | None:
        """The message ``frame`` completes, or ``None`` if it is a first half."""
        fid = frame.arbitration_id
        plain = not (
            frame.is_error_frame or frame.is_remote_frame or frame.is_fd or frame.is_extended_id
        )
        if plain and len(frame.data) == 8 and fid in (TELEMETRY_FORCE_ID, TELEMETRY_POSITION_ID):
            data = bytes(frame.data)
            counter = data[0] | data[1] << 8
            if fid == TELEMETRY_FORCE_ID:
                _, force, drift = _TELEMETRY_FORCE.unpack(data)
                return self._telemetry(force=_ForceHalf(counter, force / 1e12, drift / 1e10))
            x = int.from_bytes(data[2:5], "little", signed=True) / 1e9
            y = int.from_bytes(data[5:8], "little", signed=True) / 1e9
            return self._telemetry(position=_PositionHalf(counter, (x, y)))
        if frame.is_error_frame or frame.is_remote_frame or frame.is_fd or frame.is_extended_id:
            kind = (
                "an error frame"
                if frame.is_error_frame
                else "a remote frame"
                if frame.is_remote_frame
                else "a CAN FD frame"
                if frame.is_fd
                else "an extended-id frame"
            )
            raise CanFrameError(
                f"frame 0x{fid:X} is {kind}; the set has classic data frames with 11-bit ids",
                arbitration_id=fid,
            )
        try:
            db_msg = database().get_message_by_frame_id(fid)
        except KeyError:
            raise CanFrameError(f"unknown arbitration id 0x{fid:03X}", arbitration_id=fid) from None
        name = db_msg.name
        data = bytes(frame.data)
        if len(data) != db_msg.length:
            raise CanFrameError(
                f"{name} (0x{fid:03X}) has {len(data)} data bytes, expected {db_msg.length}",
                arbitration_id=fid,
                message=name,
            )
        raw = cast(dict[str, Any], db_msg.decode(data, decode_choices=False, scaling=False))
        values = {sig.name: _scaled(sig, raw[sig.name]) for sig in db_msg.signals}
        self._check_decoded(db_msg, values)
        return self._build(db_msg, values)

    @staticmethod
    def _check_decoded(db_msg: DbMessage, values: dict[str, Any]) -> None:
        fid = db_msg.frame_id
        for sig in db_msg.signals:
            value = values[sig.name]
            if sig.choices:
                if int(value) not in sig.choices:
                    raise CanFrameError(
                        f"{db_msg.name}.{sig.name}: code {value} is not in its value table "
                        f"({', '.join(enum_names(db_msg.name, sig.name))})",
                        arbitration_id=fid,
                        message=db_msg.name,
                    )
            elif not math.isfinite(float(value)):
                raise CanFrameError(
                    f"{db_msg.name}.{sig.name}: {value} is not finite",
                    arbitration_id=fid,
                    message=db_msg.name,
                )
            elif _outside(sig, float(value)):
                raise CanFrameError(
                    f"{db_msg.name}.{sig.name}: {_with_unit(float(value), _unit(sig))} is out "
                    f"of range {_range_text(sig)}",
                    arbitration_id=fid,
                    message=db_msg.name,
                )

    def _build(self, db_msg: DbMessage, v: dict[str, Any]) -> RtMessage | None:
        name = db_msg.name

        def named(signal: str) -> str:
            return str(
                cast(Mapping[int, Any], db_msg.get_signal_by_name(signal).choices)[v[signal]]
            )

        match name:
            case "Stop":
                return Stop(reason=named("reason"), move_id=v["move_id"])
            case "Fault":
                return Fault(code=named("code"), sample=v["sample"], move_id=v["move_id"])
            case "Event":
                return EventReport(
                    type=named("type"),
                    sample=v["sample"],
                    value_N=float(v["value"]),
                    move_id=v["move_id"],
                )
            case "GuardedMoveTarget":
                if self._target is not None:
                    self.orphans += 1
                self._target = (v["move_id"], (float(v["target_x"]), float(v["target_y"])))
                return None
            case "GuardedMoveGo":
                return self._go(db_msg, v)
            case "GuardedMoveAck":
                return GuardedMoveAck(
                    move_id=v["move_id"],
                    result=named("result"),
                    start_sample=v["start_sample"],
                    planned_s=float(v["planned"]),
                )
            case "Setpoint":
                return Setpoint(counter=v["counter"], target_xy_m=(v["target_x"], v["target_y"]))
            case "Velocity":
                return Velocity(counter=v["counter"], velocity_xy_m_per_s=(v["vx"], v["vy"]))
            case "StreamBounds":
                if self._bounds is not None:
                    self.orphans += 1
                self._bounds = (v["move_id"], dict(v))
                return None
            case "StreamGo":
                return self._stream_go(db_msg, v)
            case "Tare":
                return Tare(offset_N=float(v["offset"]), noise_N=float(v["noise"]))
            case "TareAck":
                return TareAck(result=named("result"), sample=v["sample"])
            case "ParamSet":
                return ParamSet(param=named("param"), value=float(v["value"]), slot=v["slot"])
            case "ParamAck":
                return ParamAck(
                    param=named("param"),
                    slot=v["slot"],
                    result=named("result"),
                    value=float(v["value"]),
                )
            case "Control":
                return Control(command=named("command"))
            case "TelemetryForce":
                force = _ForceHalf(v["counter"], float(v["force"]), float(v["zero_drift"]))
                return self._telemetry(force=force)
            case "TelemetryPosition":
                pos = _PositionHalf(v["counter"], (float(v["x"]), float(v["y"])))
                return self._telemetry(position=pos)
            case "VisionPose":
                pose = (float(v["x"]), float(v["y"]), float(v["theta"]))
                return VisionPose(counter=v["counter"], pose=pose)
            case "Status":
                return Status(
                    state=named("state"),
                    move_id=v["move_id"],
                    outcome=named("outcome"),
                    sample=v["sample"],
                )
            case "HostHeartbeat":
                return HostHeartbeat(counter=v["counter"])
            case "TargetHeartbeat":
                return TargetHeartbeat(
                    counter=v["counter"], state=named("state"), sample=v["sample"]
                )
        raise CanFrameError(  # a message of the DBC this module does not know
            f"{name} has no decoder", arbitration_id=db_msg.frame_id, message=name
        )

    @staticmethod
    def _check_pair(
        db_msg: DbMessage, first: str, waiting: tuple[int, object] | None, move_id: int
    ) -> None:
        """Refuse a Go frame whose first half (``first``, the half ``waiting``) did not
        come last with its move id."""
        if waiting is None or waiting[0] != move_id:
            last = "none" if waiting is None else f"move {waiting[0]}"
            raise CanPairingError(
                f"{db_msg.name} of move {move_id} came without its {first} "
                f"(the last one waiting: {last})",
                arbitration_id=db_msg.frame_id,
                message=db_msg.name,
                move_id=move_id,
            )

    @staticmethod
    def _ends(v: dict[str, Any]) -> tuple[frozenset[str], float | None]:
        """The events and the force cap (None for 0) a Go frame ends its move on."""
        until = frozenset(e for e in until_events() if v[f"until_{e}"])
        return until, float(v["max_force"]) if v["max_force"] != 0 else None

    def _go(self, db_msg: DbMessage, v: dict[str, Any]) -> GuardedMove:
        move_id = int(v["move_id"])
        waiting = self._target
        self._check_pair(db_msg, "GuardedMoveTarget", waiting, move_id)
        assert waiting is not None
        self._target = None
        until, max_force = self._ends(v)
        return GuardedMove(
            move_id=move_id,
            target_xy_m=waiting[1],
            speed_m_per_s=float(v["speed"]),
            until=until,
            max_force_N=max_force,
        )

    def _stream_go(self, db_msg: DbMessage, v: dict[str, Any]) -> StreamMove:
        move_id = int(v["move_id"])
        waiting = self._bounds
        self._check_pair(db_msg, "StreamBounds", waiting, move_id)
        assert waiting is not None
        b = waiting[1]
        self._bounds = None
        until, max_force = self._ends(v)
        return StreamMove(
            move_id=move_id,
            reach_xy_m=(float(b["reach_x"]), float(b["reach_y"])),
            timeout_s=float(b["timeout"]),
            duration_s=float(b["duration"]),
            max_speed_m_per_s=float(v["max_speed"]),
            until=until,
            max_force_N=max_force,
        )

    def _telemetry(
        self, *, force: _ForceHalf | None = None, position: _PositionHalf | None = None
    ) -> TelemetrySample | None:
        counter = force.counter if force is not None else cast(_PositionHalf, position).counter
        if self._force is not None and self._force.counter != counter:
            self._force = None
            self.orphans += 1
        if self._position is not None and self._position.counter != counter:
            self._position = None
            self.orphans += 1
        if force is not None:
            if self._force is not None:
                self.orphans += 1
            self._force = force
        if position is not None:
            if self._position is not None:
                self.orphans += 1
            self._position = position
        if self._force is None or self._position is None:
            return None
        f, p = self._force, self._position
        self._force = self._position = None
        return TelemetrySample(
            counter=counter, force_N=f.force_N, stage_xy_m=p.xy_m, zero_drift_N=f.zero_drift_N
        )


# ----------------------------------------------------------------------------- counters


@dataclass(frozen=True)
class Gap:
    """Samples lost between two received ones: ``missing`` samples (of ``step``), the first
    of them at run-wide sample number ``first_missing``."""

    first_missing: int
    missing: int


class CounterUnwrapper:
    """Turns a wrapping counter (``bits`` wide) into run-wide sample numbers.

    Each received counter is taken as the next one at most half the counter's range
    ahead. The counter advances by ``step`` per received sample (the telemetry
    decimation); any other advance is a :class:`Gap` (in :attr:`gaps`; one that is no
    multiple of ``step`` is a gap too, of the whole steps missed). The same counter
    again is a duplicate (returned with the same number, counted in :attr:`duplicates`); a
    counter behind the last is returned with its earlier number and counted in
    :attr:`backward`, without moving the stream. More than half the range lost in one go
    cannot be told from the counters alone: resynchronise with :meth:`resync` (the
    target's heartbeat carries the run-wide sample number).

    ``origin`` is a run-wide sample number near the first counter (0 at a run's start);
    the first counter is placed at the nearest number with its low bits that is not
    negative.
    """

    def __init__(self, *, bits: int = COUNTER_BITS, step: int = 1, origin: int = 0) -> None:
        if bits < 2 or step < 1 or step > 1 << (bits - 1):
            raise ValueError(f"need bits >= 2 and 1 <= step <= 2**(bits-1), got {bits}, {step}")
        self.bits = bits
        self.step = step
        self._modulus = 1 << bits
        self._origin = origin
        self._last: int | None = None
        self.gaps: list[Gap] = []
        self.duplicates = 0
        self.backward = 0

    @property
    def last(self) -> int | None:
        """Run-wide number of the latest sample, or None before the first."""
        return self._last

    @property
    def lost(self) -> int:
        """Samples lost so far, summed over the gaps."""
        return sum(g.missing for g in self.gaps)

    def resync(self, sample: int) -> None:
        """Place the next counter near run-wide ``sample`` (after a long silence)."""
        self._origin = sample
        self._last = None

    def _nearest(self, counter: int, around: int) -> int:
        delta = (counter - around) % self._modulus
        if delta >= self._modulus // 2:
            delta -= self._modulus
        return around + delta

    def unwrap(self, counter: int) -> int:
        """The run-wide sample number of ``counter``."""
        if not 0 <= counter < self._modulus:
            raise ValueError(f"counter {counter} is not a {self.bits}-bit value")
        if self._last is None:
            first = self._nearest(counter, self._origin)
            self._last = first + self._modulus if first < 0 else first
            return self._last
        delta = (counter - self._last) % self._modulus
        if delta == 0:
            self.duplicates += 1
            return self._last
        if delta > self._modulus // 2:
            self.backward += 1
            return self._last - (self._modulus - delta)
        sample = self._last + delta
        if delta != self.step:
            missing = (delta - 1) // self.step
            self.gaps.append(Gap(first_missing=self._last + self.step, missing=missing))
        self._last = sample
        return sample


def unwrap_counters(
    counters: Iterable[int],
    *,
    bits: int = COUNTER_BITS,
    step: int = 1,
    origin: int = 0,
) -> tuple[list[int], list[Gap]]:
    """Run-wide sample numbers of a counter stream, and the gaps in it (see
    :class:`CounterUnwrapper`)."""
    unwrapper = CounterUnwrapper(bits=bits, step=step, origin=origin)
    samples = [unwrapper.unwrap(c) for c in counters]
    return samples, unwrapper.gaps
