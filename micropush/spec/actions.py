"""Action primitives a machine state can ask for, told apart by ``kind``.

Actions only describe what to do; the runtime (or the lowest device layer that
can) executes them as guarded moves that end at the first event named in
``until``. Directions: +y is the nominal pushing direction; ``alpha`` is measured
from +y towards +x, so a move goes along ``(sin alpha, cos alpha)``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Self

from pydantic import Field, PlainValidator, WithJsonSchema, model_validator
from pydantic_core import PydanticCustomError

from micropush.events import EVENT_TYPES
from micropush.spec.base import SpecModel, written
from micropush.spec.quantities import Scalar
from micropush.units import Angle, Force, Length, Time, Velocity

__all__ = [
    "EVENTS",
    "ActionSpec",
    "ApproachAction",
    "EstimateAction",
    "EventName",
    "MoveAction",
    "MoveToAction",
    "ProbeAction",
    "PushAction",
    "RotateAction",
    "SetAction",
    "StreamAction",
    "TareAction",
    "WaitAction",
]

#: Event names a state may react to (``succeeded``/``failed`` end a ``use:`` state).
EVENTS: tuple[str, ...] = EVENT_TYPES
#: Final outcomes of a machine; valid targets of ``on`` besides its own states.


def _event_name(value: object) -> str:
    if not isinstance(value, str) or value not in EVENTS:
        raise PydanticCustomError(
            "event",
            "unknown event {value}; expected one of: {known}",
            {"value": repr(value), "known": ", ".join(EVENTS)},
        )
    return value


#: One of :data:`EVENTS`.
EventName = Annotated[
    str,
    PlainValidator(_event_name),
    WithJsonSchema({"type": "string", "enum": list(EVENTS)}),
]

PositiveVelocity = Annotated[Velocity, Field(gt=0)]
PositiveForce = Annotated[Force, Field(gt=0)]
Duration = Annotated[Time, Field(ge=0)]


class TareAction(SpecModel):
    """Average the force signal for ``duration`` (s) and take it as zero."""

    kind: Literal["tare"] = "tare"
    duration: Duration = written("20 ms")


class WaitAction(SpecModel):
    """Hold still for ``duration`` (s)."""

    kind: Literal["wait"] = "wait"
    duration: Duration


class MoveToAction(SpecModel):
    """Move the pusher to the world position (``x``, ``y``) (m) at ``speed`` (m/s)."""

    kind: Literal["move_to"] = "move_to"
    x: Length
    y: Length
    speed: PositiveVelocity = written("1 mm/s")


class ApproachAction(SpecModel):
    """Go to ``standoff`` (m) off an edge of the nominal part, then advance until contact.

    ``edge`` is seen from the pusher looking along +y; ``offset`` (m) is along the
    edge from its middle. The advance stops after ``max_distance`` (m) with the
    ``distance`` event if none of ``until`` came first.
    """

    kind: Literal["approach"] = "approach"
    edge: Literal["near", "far", "left", "right"] = "near"
    offset: Length = written("0 um")
    standoff: Annotated[Length, Field(ge=0)] = written("50 um")
    speed: PositiveVelocity = written("0.2 mm/s")
    max_distance: Annotated[Length, Field(gt=0)] = written("200 um")
    until: list[EventName] = Field(default_factory=lambda: ["contact"])


class MoveAction(SpecModel):
    """Move ``distance`` (m) along direction ``alpha`` (rad from +y towards +x), until
    one of ``until``, or, with ``max_force`` (N), until the force reaches it (the
    ``pressed`` event: a press that must not push harder, against a reference say)."""

    kind: Literal["move"] = "move"
    distance: Annotated[Length, Field(gt=0)]
    speed: PositiveVelocity = written("0.2 mm/s")
    alpha: Angle = written("0 deg")
    until: list[EventName] = Field(default_factory=list)
    max_force: PositiveForce | None = None


class PushAction(SpecModel):
    """Touch ``edge`` of the nominal part at ``offset`` (d, m) from its middle (an
    approach, as :class:`ApproachAction`), then push along ``alpha`` (rad from +y towards
    +x) by ``travel`` (m of stage travel) or by ``dy`` (m along +y: the travel is
    dy / cos alpha, and the pusher moves dx = dy tan alpha sideways), until one of
    ``until``, or, with ``max_force`` (N), until the force reaches it (``pressed``).

    With ``inside_cone`` (the default) an ``alpha`` outside the contact's friction cone
    on the part's nominal edge, -mu_c <= tan(alpha - the edge's head-on angle) <= mu_c
    with mu_c the experiment's tip friction, is refused at load: the tip would slide
    along the edge instead of carrying it. Outcomes: ``done``, ``distance`` (no contact
    within ``max_distance``), or the event that ended the push.
    """

    kind: Literal["push"] = "push"
    edge: Literal["near", "far", "left", "right"] = "near"
    offset: Length = written("0 um")
    alpha: Angle = written("0 deg")
    travel: Annotated[Length, Field(gt=0)] | None = None
    dy: Annotated[Length, Field(gt=0)] | None = None
    speed: PositiveVelocity = written("0.2 mm/s")
    standoff: Annotated[Length, Field(ge=0)] = written("50 um")
    max_distance: Annotated[Length, Field(gt=0)] = written("200 um")
    until: list[EventName] = Field(default_factory=list)
    max_force: PositiveForce | None = None
    inside_cone: bool = True

    @model_validator(mode="after")
    def _one_distance(self) -> Self:
        if (self.travel is None) == (self.dy is None):
            raise PydanticCustomError("push", "expected exactly one of: travel, dy")
        if self.dy is not None and math.cos(self.alpha) < 0.05:
            raise PydanticCustomError(
                "push",
                "dy needs a push along +y (|alpha| below 87 deg); give the travel instead",
            )
        return self

    def distance(self) -> float:
        """The stage travel of the push after the touch (m)."""
        if self.travel is not None:
            return self.travel
        assert self.dy is not None
        return self.dy / math.cos(self.alpha)


class ProbeAction(SpecModel):
    """Find ``edge`` without vision: touch it at each of ``offsets`` (m from the middle of
    the nominal edge) as an approach does, backing off by ``standoff`` after each touch,
    and fit a straight edge to the touches. Expressions see the fit as ``edge.x``,
    ``edge.y`` (its point nearest the touches' centroid, m), ``edge.theta`` (its angle
    against x, rad), ``edge.extent`` (the span of the touches along it, m) and
    ``edge.touches``. Outcomes: ``done`` with two touches or more, else ``distance``.
    """

    kind: Literal["probe"] = "probe"
    edge: Literal["near", "far", "left", "right"] = "near"
    offsets: Annotated[list[Length], Field(min_length=2, max_length=16)] = written(
        ["-150 um", "0 um", "150 um"]
    )
    standoff: Annotated[Length, Field(gt=0)] = written("30 um")
    speed: PositiveVelocity = written("0.2 mm/s")
    max_distance: Annotated[Length, Field(gt=0)] = written("150 um")


class EstimateAction(SpecModel):
    """Update the pose the plan aims by (``pose.*`` in expressions; approaches, probes and
    pushes aim at its edges), from ``source``: ``camera``, the mean of the rig's last
    camera frames, or ``probe``, the last probed edge (its angle, and the part's
    position across that edge; along it the estimate keeps what it had). Starts as the
    workpiece's nominal pose. Outcomes: ``done``, or ``failed`` with nothing to
    estimate from."""

    kind: Literal["estimate"] = "estimate"
    source: Literal["camera", "probe"] = "probe"


class SetAction(SpecModel):
    """Assign the machine's ``variables``: each value is a quantity (``"50 um"``), a
    number, or an expression (:mod:`micropush.spec.expressions`), evaluated in order, so
    a later one sees the earlier ones set. Outcome: ``done``."""

    kind: Literal["set"] = "set"
    values: Annotated[dict[str, Scalar], Field(min_length=1, max_length=32)]


class RotateAction(SpecModel):
    """Turn the substrate by ``angle`` (rad, counter-clockwise seen from above) with the
    rig's rotation stage: the part, and everything resting on the substrate, turns with
    it about the stage's axis, and the plan's pose estimate with them. The pusher must
    touch nothing (back it off first). Outcome: ``done``."""

    kind: Literal["rotate"] = "rotate"
    angle: Annotated[Angle, Field(ge=-math.pi, le=math.pi)]


class StreamAction(SpecModel):
    """Move at ``speed`` along each direction of ``alphas`` in turn (rad from +y towards
    +x), ``every`` s each, cycling, for ``duration`` s: one streamed move, so the stage
    turns from one direction to the next without stopping and the detectors are armed
    once, at its start. It ends on one of ``until`` (or, with ``max_force``, ``pressed``),
    or when ``duration`` has passed (``done``). ``reach`` bounds the travel on each side
    of the start, along x and along y; ``timeout`` is the longest the stage goes on
    without a command. A stream that reaches the edge of its reach, or whose commands
    stop coming, stops the stage and aborts the run. Needs the ``streaming`` capability.
    """

    kind: Literal["stream"] = "stream"
    alphas: Annotated[list[Angle], Field(min_length=1, max_length=64)]
    speed: PositiveVelocity = written("0.2 mm/s")
    every: Annotated[Time, Field(gt=0)] = written("33 ms")
    duration: Annotated[Time, Field(gt=0, le=600)]
    reach: Annotated[Length, Field(gt=0)] = written("500 um")
    timeout: Annotated[Time, Field(gt=0, le=10)] = written("100 ms")
    until: list[EventName] = Field(default_factory=list)
    max_force: PositiveForce | None = None


#: Any action, told apart by its ``kind``.
ActionSpec = Annotated[
    TareAction
    | WaitAction
    | MoveToAction
    | ApproachAction
    | MoveAction
    | PushAction
    | ProbeAction
    | EstimateAction
    | SetAction
    | RotateAction
    | StreamAction,
    Field(discriminator="kind"),
]
