"""Event detector configurations, told apart by ``kind``.

Each kind matches a detector in :mod:`micropush.signals.detectors`; the defaults are
the settings the detector benchmark measured (``micropush bench detectors``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Literal

from pydantic import Field, ValidationInfo, field_validator
from pydantic_core import PydanticCustomError

from micropush.spec.actions import EventName
from micropush.spec.base import SpecModel, written
from micropush.units import Force, Length, Time

__all__ = [
    "BreakAwayDetectorSpec",
    "CusumDetectorSpec",
    "DetectorSpec",
    "EnvelopeDetectorSpec",
    "LevelDetectorSpec",
    "RatioDetectorSpec",
    "ThresholdDetectorSpec",
    "default_detectors",
]

PositiveTime = Annotated[Time, Field(gt=0)]
NonNegativeTime = Annotated[Time, Field(ge=0)]
PositiveForce = Annotated[Force, Field(gt=0)]
Direction = Literal["rising", "falling"]


def _after(low: str, *, strict: bool) -> Callable[[float, ValidationInfo], float]:
    """A validator of a time that must be longer than (``strict``) or at least the time
    ``low`` given before it."""

    def check(value: float, info: ValidationInfo) -> float:
        other = info.data.get(low)
        if other is not None and (value <= other if strict else value < other):
            rule = f"must be longer than {low}" if strict else f"must not be below {low}"
            raise PydanticCustomError(
                str(info.field_name),
                rule + " ({value} s against {other} s)",
                {"value": value, "other": other},
            )
        return value

    return check


class ThresholdDetectorSpec(SpecModel):
    """Fires ``event`` when the tared force (unfiltered) rises above ``threshold`` (N)."""

    kind: Literal["threshold"] = "threshold"
    event: EventName = "contact"
    threshold: Annotated[Force, Field(ge=0)] = written("0.5 uN")


class _AdaptiveSpec(SpecModel):
    """What every adaptive detector shares: its filter and when it holds a contact.

    The filter's time constant is chosen per move within [``tau_min``, ``tau_max``] so
    that a force ramp at the move's rate is seen soonest. A contact begins when the
    filtered force passes the touch level, ``k_sigma`` times its noise (the tare's noise
    through the filter) and at least ``floor``; it ends when the force has stayed below
    ``release`` times the touch level for ``hold_travel`` of stage travel and at least
    ``hold``: a slip that lets the tip lose the part for less is part of the push.
    """

    k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 6.0
    k_zero: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0
    floor: PositiveForce = written("0.1 uN")
    release: Annotated[float, Field(gt=0, lt=1)] = 0.5
    hold: NonNegativeTime = written("0.5 ms")
    hold_travel: Annotated[Length, Field(ge=0)] = written("1.5 um")
    tau_min: PositiveTime = written("0.1 ms")
    tau_max: PositiveTime = written("5 ms")

    _tau_range = field_validator("tau_max")(_after("tau_min", strict=False))


class LevelDetectorSpec(_AdaptiveSpec):
    """A contact's beginning (``rising``: contact) or its end (``falling``: loss of the
    object), once per contact (see :class:`_AdaptiveSpec`)."""

    kind: Literal["level"] = "level"
    event: EventName = "contact"
    direction: Direction = "rising"


class RatioDetectorSpec(SpecModel):
    """The pushing paper's fast/slow low-pass ratio test (its 2 ms and 50 ms filters)."""

    kind: Literal["ratio"] = "ratio"
    event: EventName = "obstacle"
    tau_fast: PositiveTime = written("2 ms")
    tau_slow: PositiveTime = written("50 ms")
    ratio: Annotated[float, Field(gt=1)] = 2.0
    floor: PositiveForce = written("0.3 uN")
    direction: Direction = "rising"
    arm_after: NonNegativeTime = written("150 ms")
    refractory: NonNegativeTime = written("50 ms")

    _slow = field_validator("tau_slow")(_after("tau_fast", strict=True))


class EnvelopeDetectorSpec(_AdaptiveSpec):
    """An obstacle: the force rising past the envelope of the push's own peaks.

    A peak counts once the force has fallen from it by ``drop`` of it and by
    ``drop_k_sigma`` times the filtered noise (a slip); the envelope keeps the highest
    of them, decaying by e over ``envelope_travel`` of stage travel, and never below the
    force's mean over ``mean_travel`` (where stick-slip is faster than the sensor shows,
    no slip confirms a peak and the mean is the reference). The detector arms at the
    first slip after the touch (the break-away), or after ``arm_travel``, and ignores
    the first ``settle_travel`` after the touch. It fires when the force exceeds the
    envelope by ``margin`` - 1 of it or ``spread_k_sigma`` times the spread of the slip
    peaks less the filtered noise's share of it (whichever is more; the noise has its
    own term), and passes the mean slip peak plus ``peak_k_sigma`` times
    their spread (from the third slip on), plus ``offset_k_sigma`` times the noise (at
    least ``offset``), for ``fire_hold``, while it rises at least ``rate`` times as fast as
    the move builds force against a blocked part (stiffness x speed; 0: any rise).

    Where the sensor shows regular stick-slip (at least ``stop_slips`` slips, their
    intervals varying by less than ``stop_cv`` of their mean, which is at least
    ``stop_periods`` periods of the sensor's bandwidth, their mean drop at least
    ``stop_drop`` of the mean slip peak), two rules read its rhythm. *Stopped
    stick-slip*: the force has stood above the mean force plus ``stop_level`` of the way
    to the mean slip peak for ``stop_intervals`` mean slip intervals without a slip, as
    when the pushed part meets a movable one and both slide on together; it fires
    without the margin. *A stick is no obstacle yet*: within ``stick_intervals`` mean
    intervals of the last slip (at most ``stick_travel`` of travel) the force may still
    slip, so it must pass ``stick_margin`` x the reference to fire.

    *A plateau*, where the sensor shows stick-slip (at least ``plateau_slips`` slips,
    a mean interval of at least ``plateau_periods`` periods of its bandwidth, mean drops
    of at least ``stop_drop`` of the mean slip peak, and that peak above the mean force
    by a quarter of the mean drop), need not be regular: the force averaged over
    ``plateau_intervals`` mean slip intervals stands above the envelope and the mean slip
    peak plus twice the peaks' spread (as the stick-slip left them, before the plateau)
    times
    ``plateau_margin``, by ``plateau_k_sigma`` times that average's noise. This is a
    pushed part that met a movable one in noise that hides the margin: both slide on at
    the sum of their friction, above the old peaks, with no slip. 0 turns it off.

    The calm rule is a second opinion, off by default: with ``calm`` > 0 a force above
    every recent slip peak whose sample-to-sample change has fallen below ``calm`` of its
    usual (over ``calm_travel``, against ten times that), where the usual was ``visible``
    times the noise's, for ``sustain_travel``, fires without the margin. Stopped
    stick-slip and irregular sliding look alike to it at stiff cantilevers and fast
    pushes (``micropush bench detectors --conditions``), so it never fires below the
    envelope (see :class:`micropush.signals.detectors.EnvelopeDetector`)."""

    kind: Literal["envelope"] = "envelope"
    event: EventName = "obstacle"
    drop: Annotated[float, Field(gt=0, lt=1)] = 0.1
    drop_k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 4.0
    margin: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 1.1
    spread_k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0
    peak_k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    offset_k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 4.0
    offset: PositiveForce = written("0.05 uN")
    envelope_travel: Annotated[Length, Field(gt=0)] = written("100 um")
    mean_travel: Annotated[Length, Field(gt=0)] = written("10 um")
    arm_travel: Annotated[Length, Field(gt=0)] = written("20 um")
    settle_travel: Annotated[Length, Field(ge=0)] = written("2 um")
    fire_hold: NonNegativeTime = written("0 ms")
    sustain_travel: Annotated[Length, Field(ge=0)] = written("0 um")
    calm: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.0
    calm_travel: Annotated[Length, Field(gt=0)] = written("0.3 um")
    visible: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 4.0
    rate: Annotated[float, Field(ge=0, lt=1)] = 0.3
    stop_intervals: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0
    stop_level: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.8
    stop_slips: Annotated[int, Field(ge=2)] = 12
    stop_cv: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 0.5
    stop_drop: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.3
    stop_periods: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0
    stick_intervals: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 2.0
    stick_travel: Annotated[Length, Field(ge=0)] = written("0.5 um")
    stick_margin: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 1.3
    rate_k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 4.0
    tau_rate_max: PositiveTime = written("50 ms")
    plateau_intervals: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1.0
    plateau_margin: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 1.0
    plateau_k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 4.0
    plateau_slips: Annotated[int, Field(ge=2)] = 3
    plateau_periods: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1.25


class CusumDetectorSpec(SpecModel):
    """One-sided CUSUM of the relative fast/slow residual (Page's test)."""

    kind: Literal["cusum"] = "cusum"
    event: EventName = "obstacle"
    tau_fast: PositiveTime = written("0.5 ms")
    tau_slow: PositiveTime = written("50 ms")
    drift: Annotated[float, Field(ge=0)] = 0.5
    limit: Annotated[float, Field(gt=0)] = 10.0
    floor: PositiveForce = written("0.3 uN")
    direction: Direction = "rising"
    arm_after: NonNegativeTime = written("150 ms")
    refractory: NonNegativeTime = written("50 ms")

    _slow = field_validator("tau_slow")(_after("tau_fast", strict=True))


class BreakAwayDetectorSpec(_AdaptiveSpec):
    """Once per contact, the first fall of the force from its peak by ``drop`` of it and
    by ``drop_k_sigma`` times the filtered noise: the part began to slide."""

    kind: Literal["break_away"] = "break_away"
    event: EventName = "break_away"
    drop: Annotated[float, Field(gt=0, lt=1)] = 0.2
    drop_k_sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 4.0


#: Any detector configuration.
DetectorSpec = Annotated[
    ThresholdDetectorSpec
    | LevelDetectorSpec
    | RatioDetectorSpec
    | EnvelopeDetectorSpec
    | CusumDetectorSpec
    | BreakAwayDetectorSpec,
    Field(discriminator="kind"),
]


def default_detectors() -> dict[str, DetectorSpec]:
    """The detectors a profile runs unless it names its own (measured by ``micropush
    bench detectors --conditions``): contact when the filtered force passes six times its
    noise; an obstacle when the force rises past the envelope of the push's own slips;
    loss of the object when the contact has ended for 1.5 um of travel; break-away at the
    first slip of a contact. Their levels follow each tare's noise, their times each
    move's speed and force rate."""
    return {
        "contact": LevelDetectorSpec(event="contact"),
        "obstacle": EnvelopeDetectorSpec(event="obstacle"),
        "loss_of_object": LevelDetectorSpec(event="loss_of_object", direction="falling"),
        "break_away": BreakAwayDetectorSpec(),
    }
