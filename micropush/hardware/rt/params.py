"""The fast loop's settings as ``ParamSet`` frames, and back.

:meth:`Guard.configure <micropush.hardware.protocols.Guard.configure>` hands
the target its detectors, the force limit, the fault stall time and the zero's drift
tracking. On the bus they travel as one ``ParamSet`` per number (float32, SI units): slot 0
carries the rig-wide ones (``force_limit``, ``fault_stall``, ``baseline_*``), slots 1 to 16
one detector each (``kind``, ``event``, ``direction`` as codes of the DBC's value tables,
then every field of its spec under the spec's own name; the slots left over get ``kind``
``off``, since a target keeps its settings from one load, and one run, to the next).
:func:`guard_params` writes them; :class:`GuardParams` collects them on the target,
acknowledges each, and rebuilds the specs. A detector's name does not travel: the host
knows which name it gave each slot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, get_args

from pydantic import ValidationError

from micropush.hardware.rt.messages import ParamAck, ParamSet, enum_names, value_table
from micropush.signals.detectors import DETECTOR_KINDS
from micropush.spec.profile import BaselineSpec

__all__ = ["MAX_DETECTORS", "GuardParams", "GuardSettings", "guard_params"]

#: Detector slots of the message set.
MAX_DETECTORS = 16

_CODED = ("kind", "event", "direction")
_BASELINE = tuple(BaselineSpec.model_fields)


def _codes(table: str) -> dict[str, int]:
    return value_table(table)


def _event_codes() -> dict[str, int]:
    return {name: i for i, name in enumerate(enum_names("Event", "type"))}


def _rig_wide_in_range(param: str, value: float) -> bool:
    """Whether a rig-wide value is one its spec allows: a force limit and a stall time
    above 0, drift tracking as :class:`BaselineSpec` takes it. (A detector's values are
    checked together, when the fast loop builds its detectors.)"""
    if param in ("force_limit", "fault_stall"):
        return value > 0
    name = param.removeprefix("baseline_")
    if name == param or name == "track":
        return True
    try:
        BaselineSpec.model_validate({name: value}, context={"si": True})
    except ValidationError:
        return False
    return True


def _number(value: Any) -> float:
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    return float(value)


def guard_params(
    detectors: Mapping[str, Any],
    *,
    force_limit_N: float,
    fault_stall_s: float,
    baseline: BaselineSpec,
) -> list[ParamSet]:
    """The frames that load these settings into the fast loop, slot 0 first.

    Raises:
        ValueError: more detectors than :data:`MAX_DETECTORS`, or a detector whose
            event the message set cannot report.
    """
    if len(detectors) > MAX_DETECTORS:
        raise ValueError(
            f"the realtime target takes at most {MAX_DETECTORS} detectors, got {len(detectors)}"
        )
    out = [
        ParamSet("force_limit", force_limit_N, 0),
        ParamSet("fault_stall", fault_stall_s, 0),
    ]
    out += [ParamSet(f"baseline_{f}", _number(getattr(baseline, f)), 0) for f in _BASELINE]
    kinds, directions, events = _codes("DetectorKind"), _codes("Direction"), _event_codes()
    for slot, (name, spec) in enumerate(detectors.items(), start=1):
        if spec.event not in events:
            raise ValueError(
                f"detector {name!r}: the realtime target reports {', '.join(events)}, "
                f"not {spec.event!r}"
            )
        out.append(ParamSet("kind", float(kinds[spec.kind]), slot))
        out.append(ParamSet("event", float(events[spec.event]), slot))
        for f in type(spec).model_fields:
            if f in ("kind", "event"):
                continue
            value = getattr(spec, f)
            number = float(directions[value]) if f == "direction" else _number(value)
            out.append(ParamSet(f, number, slot))
    # the detectors of an earlier load must not go on in the slots this one leaves free
    off = float(kinds["off"])
    out += [ParamSet("kind", off, s) for s in range(len(detectors) + 1, MAX_DETECTORS + 1)]
    return out


@dataclass
class GuardSettings:
    """Settings rebuilt from the frames: detectors by slot name (``slot1`` ...), the force
    limit (N), the fault stall time (s) and the drift tracking."""

    detectors: dict[str, Any]
    force_limit_N: float
    fault_stall_s: float
    baseline: BaselineSpec


@dataclass
class GuardParams:
    """The target's side: collects ``ParamSet`` frames, answers each with a ``ParamAck``."""

    values: dict[int, dict[str, float]] = field(default_factory=dict)
    changed: bool = False

    def apply(self, msg: ParamSet) -> ParamAck:
        """Take one frame; refuse a slot past :data:`MAX_DETECTORS`, a parameter that has
        no place in its slot, a value that is not finite, or a rig-wide value its spec
        does not allow (a force limit or stall time of 0 or less ...)."""
        if not 0 <= msg.slot <= MAX_DETECTORS:
            return ParamAck(msg.param, msg.slot, "bad_slot", msg.value)
        rig_wide = msg.param in (
            "force_limit",
            "fault_stall",
            "tip_friction",
        ) or msg.param.startswith("baseline_")
        if (msg.slot == 0) != rig_wide:
            return ParamAck(msg.param, msg.slot, "unknown_param", msg.value)
        if msg.value != msg.value or abs(msg.value) == float("inf"):
            return ParamAck(msg.param, msg.slot, "out_of_range", msg.value)
        if rig_wide and not _rig_wide_in_range(msg.param, msg.value):
            return ParamAck(msg.param, msg.slot, "out_of_range", msg.value)
        if msg.param == "kind":
            self.values[msg.slot] = {}  # a detector's kind starts its slot afresh
        self.values.setdefault(msg.slot, {})[msg.param] = msg.value
        self.changed = True
        return ParamAck(msg.param, msg.slot, "applied", msg.value)

    def settings(self) -> GuardSettings:
        """The specs the frames describe.

        Raises:
            ValueError: a setting is missing, or the values do not make a valid spec.
        """
        rig = self.values.get(0, {})
        missing = [p for p in ("force_limit", "fault_stall") if p not in rig]
        if missing:
            raise ValueError(f"the guard is not configured: missing {', '.join(missing)}")
        baseline_data: dict[str, Any] = {}
        for f in _BASELINE:
            key = f"baseline_{f}"
            if key in rig:
                baseline_data[f] = bool(rig[key]) if f == "track" else rig[key]
        baseline = BaselineSpec.model_validate(baseline_data, context={"si": True})
        kinds = {v: k for k, v in _codes("DetectorKind").items()}
        directions = {v: k for k, v in _codes("Direction").items()}
        events = enum_names("Event", "type")
        detectors: dict[str, Any] = {}
        for slot in sorted(s for s in self.values if s > 0):
            v = self.values[slot]
            kind = kinds.get(round(v.get("kind", -1)))
            if kind == "off":
                continue
            if kind is None or kind not in DETECTOR_KINDS:
                raise ValueError(f"detector slot {slot}: no valid kind")
            cls = DETECTOR_KINDS[kind].spec
            data: dict[str, Any] = {"kind": kind, "event": events[round(v["event"])]}
            for f, info in cls.model_fields.items():
                if f in ("kind", "event") or f not in v:
                    continue
                if f == "direction":
                    data[f] = directions[round(v[f])]
                elif info.annotation is bool or bool in get_args(info.annotation):
                    data[f] = bool(v[f])
                elif info.annotation is int or int in get_args(info.annotation):
                    data[f] = round(v[f])
                else:
                    data[f] = v[f]
            detectors[f"slot{slot}"] = cls.model_validate(data, context={"si": True})
        self.changed = False
        return GuardSettings(detectors, rig["force_limit"], rig["fault_stall"], baseline)
