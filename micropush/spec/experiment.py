"""Experiments (``experiments/*.yaml``): the part, the world, the limits, the plan.

``workpiece`` is what the macros may know (nominal geometry and pose); ``scene``
is the simulation's truth. ``run`` is either a macro by name (``use:`` with
parameter values in ``with:``) or an inline machine (``initial`` + ``states``).
SI units after validation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import Discriminator, Field, Tag

from micropush.resources import DEFAULT_PROFILE
from micropush.spec.base import SpecModel, written
from micropush.spec.detectors import DetectorSpec
from micropush.spec.geometry import Pose, ShapeSpec
from micropush.spec.limits import LimitsSpec
from micropush.spec.machine import MachineSpec
from micropush.spec.quantities import PositiveLength, Scalar
from micropush.spec.scene import SceneSpec
from micropush.units import Angle, Force, Length

if TYPE_CHECKING:
    from micropush.spec.macro import MacroSpec

__all__ = [
    "ExperimentSpec",
    "GoalSpec",
    "RunSpec",
    "RunUseSpec",
    "SettingsSpec",
    "WorkpieceSpec",
]


class WorkpieceSpec(SpecModel):
    """The nominal part: outline, thickness (m), weight (N) and expected pose."""

    shape: ShapeSpec
    thickness: PositiveLength = written("200 um")
    weight: Annotated[Force, Field(gt=0)] = written("1.1 uN")
    nominal_pose: Pose = Field(default_factory=Pose)


class GoalSpec(SpecModel):
    """Where the part should end up (m, rad) and how close counts as reached."""

    x: Length
    y: Length
    theta: Angle = written("0 deg")
    tolerance_position: Annotated[Length, Field(ge=0)] = written("10 um")
    tolerance_angle: Annotated[Angle, Field(ge=0)] = written("2 deg")


class SettingsSpec(SpecModel):
    """Physical settings a lab chooses per experiment, within what the profile allows
    (its ``settable()`` ranges): ``tip_friction`` is the tip/part friction
    coefficient µ_c of this experiment's tip and part."""

    tip_friction: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None

    def given(self) -> dict[str, float]:
        """The settings this experiment gives, by name."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class RunUseSpec(SpecModel):
    """Run a macro by name (or path) with parameter values."""

    use: str
    with_: dict[str, Scalar] = Field(default_factory=dict, alias="with")


def _run_kind(value: Any) -> str:
    if isinstance(value, RunUseSpec) or (isinstance(value, dict) and "use" in value):
        return "<macro>"
    return "<machine>"


#: ``run:`` — a macro reference or an inline machine.
RunSpec = Annotated[
    Annotated[RunUseSpec, Tag("<macro>")] | Annotated[MachineSpec, Tag("<machine>")],
    Discriminator(_run_kind),
]


class ExperimentSpec(SpecModel):
    """One experiment: which profile, which part, which world, which plan."""

    name: str
    description: str = ""
    profile: str = DEFAULT_PROFILE
    seed: Annotated[int, Field(ge=0)] = 0
    workpiece: WorkpieceSpec
    scene: SceneSpec = Field(default_factory=SceneSpec)
    limits: LimitsSpec | None = None
    detectors: dict[str, DetectorSpec] = Field(default_factory=dict)
    settings: SettingsSpec = Field(default_factory=SettingsSpec)
    goal: GoalSpec | None = None
    run: RunSpec

    def machine(self) -> MachineSpec | None:
        """The inline machine of ``run``, or None when ``run`` names a macro."""
        return self.run if isinstance(self.run, MachineSpec) else None

    def top_machine(self, resolve_macro: Callable[[str], MacroSpec]) -> MachineSpec:
        """The machine the run executes: the inline one, or the macro ``run`` names
        (resolved by ``resolve_macro``) bound by its ``with:`` values."""
        run = self.run
        if isinstance(run, MachineSpec):
            return run
        return resolve_macro(run.use).bind(dict(run.with_))
