"""Events: what detectors report and the state machines react to.

Every event name micropush knows is defined here, once; the YAML contract
(:mod:`micropush.spec.actions`) and the runtime take them from this module.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal, get_args

__all__ = [
    "ACTION_OUTCOMES",
    "EVENT_TYPES",
    "MACRO_OUTCOMES",
    "MOVE_EVENTS",
    "RECORD_EVENTS",
    "SAFETY_EVENTS",
    "SIGNAL_EVENTS",
    "TERMINAL_STATES",
    "Event",
    "RunStatus",
]

#: Events detectors find in the force signal.
SIGNAL_EVENTS: tuple[str, ...] = ("contact", "loss_of_object", "obstacle", "break_away")
#: Events of a move's own guard: ``pressed``, the force reached its ``max_force``.
MOVE_EVENTS: tuple[str, ...] = ("pressed",)
#: Events of the safety supervision: they end any move, wherever it runs, and abort the run.
SAFETY_EVENTS: tuple[str, ...] = ("force_limit", "fault")
#: How an action ends without an event in the signal: it arrived (``done``), an approach
#: met nothing within its distance (``distance``), or it ran out of time (``timeout``).
ACTION_OUTCOMES: tuple[str, ...] = ("done", "distance", "timeout")
#: How a state machine ends, and so how a run ends: its terminal states.
RunStatus = Literal["succeeded", "failed", "aborted"]
TERMINAL_STATES: tuple[RunStatus, ...] = get_args(RunStatus)
#: How a nested macro ends, as an event of the state that ran it (an abort ends the run).
MACRO_OUTCOMES: tuple[str, ...] = ("succeeded", "failed")
#: Every event a state machine can react to.
EVENT_TYPES: tuple[str, ...] = (
    SIGNAL_EVENTS + MOVE_EVENTS + SAFETY_EVENTS + ACTION_OUTCOMES + MACRO_OUTCOMES
)
#: Events written to the run record only: a tare took a new zero (``value`` the offset,
#: ``noise`` its RMS noise); a tare found far more noise than the sensor states; a move
#: began (``value`` its force rate in N/s, ``detail`` the events it waits for), so that a
#: record can be replayed through other detectors (:mod:`micropush.signals.replay`); a
#: move ended (``sample`` its last, ``value`` the distance moved in m, ``detail`` how:
#: arrived, stopped, timeout); a stop was requested by a signal and motion has stopped
#: (``detail`` the reason, ``interrupted (SIGTERM)``); the supervisor refused a move whose
#: target lies outside the travel box (``detail`` which axis and by how much); a write of
#: the run record failed and motion has stopped (``detail`` why: a full disk); a streamed
#: move took a command (``detail`` its mode, velocity or setpoint, ``value`` its size in
#: m/s or m, ``sample`` the first sample it applies to); a probe
#: fitted an edge to its touches (``value`` its angle in rad, with its point, extent and
#: touches); the plan's pose estimate was updated (``value`` its angle, ``detail`` from
#: what); the rotation stage turned the substrate (``value`` the commanded turn, rad).
RECORD_EVENTS: tuple[str, ...] = (
    "tare",
    "probe",
    "estimate",
    "rotate",
    "noise_warning",
    "move",
    "move_end",
    "interrupted",
    "travel_limit",
    "record_failed",
    "command",
)


@dataclass(frozen=True)
class Event:
    """One event: its type, time (s), the detector that fired, its value (SI) and sample.

    ``sample`` is the index of the sample the event fell on: within the block a detector
    was given, or run-wide where a rig or the runtime reports it. ``detail`` says more
    where there is more to say (the kind of a sensor fault).
    """

    type: str
    t: float
    detector: str
    value: float
    sample: int
    detail: str = ""

    def as_record(self) -> dict[str, Any]:
        return asdict(self)
