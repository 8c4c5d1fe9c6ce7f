"""The simulated world: true pose, support points, friction, obstacles (SI units).

These are the simulation's ground truth; the macros see only the nominal
workpiece (:class:`~micropush.spec.experiment.WorkpieceSpec`) and the sensors.
Defaults are calibrated against the silicon-block experiments of the design.
"""

from __future__ import annotations

from typing import Annotated, Literal, Self

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from micropush.spec.base import SpecModel, written
from micropush.spec.geometry import Pose, ShapeSpec
from micropush.spec.quantities import Point2
from micropush.units import Force, Frequency, Length, Time

__all__ = [
    "FieldSpec",
    "FrictionSpec",
    "ObjectSpec",
    "PartSpec",
    "SceneSpec",
    "SupportPointSpec",
    "SupportsSpec",
    "WallSpec",
]


class SupportPointSpec(SpecModel):
    """One explicit support point in the object frame (m) with a relative load weight."""

    x: Length
    y: Length
    weight: Annotated[float, Field(gt=0)] = 1.0


#: Upper bounds of counts: the simulator's work per sample grows with each (a support
#: point is one more contact in the 10 kHz loop, a mode one more term of the field).
MAX_SUPPORTS = 1000
MAX_MODES = 256
#: Fastest friction jumps (Hz): the world draws its jumps for an hour ahead.
MAX_JUMP_RATE_HZ = 100.0


class SupportsSpec(SpecModel):
    """Where the part rests on the substrate and how its load is shared.

    ``asperities``: ``count`` random contact points, loaded more near the middle by
    ``concentration``, drawn from ``seed``, or, without one, from the run's seed (a part
    rests on other asperities each time it is put down); ``corners``: the polygon's
    vertices; ``uniform``: ``count`` points on a grid; ``points``: the explicit list
    ``points``.
    """

    model: Literal["asperities", "corners", "uniform", "points"] = "asperities"
    count: Annotated[int, Field(ge=1, le=MAX_SUPPORTS)] = 12
    concentration: Annotated[float, Field(ge=0)] = 4.0
    seed: Annotated[int, Field(ge=0)] | None = None
    points: Annotated[list[SupportPointSpec], Field(max_length=MAX_SUPPORTS)] | None = None

    @model_validator(mode="after")
    def _points_iff_model_points(self) -> Self:
        if self.model == "points" and not self.points:
            raise PydanticCustomError("supports", "model 'points' needs a list of points")
        if self.model != "points" and self.points is not None:
            raise PydanticCustomError("supports", "points are only allowed with model 'points'")
        return self


class FrictionSpec(SpecModel):
    """Part/substrate friction: Coulomb with static excess, ageing and adhesion.

    The static coefficient is ``kinetic * static_ratio`` after long rest; it grows
    with rest time as ``ageing * log(1 + t / ageing_time)``. ``adhesion`` (N) adds
    to the normal load.
    """

    kinetic: Annotated[float, Field(gt=0)] = 0.35
    static_ratio: Annotated[float, Field(ge=1)] = 1.35
    ageing: Annotated[float, Field(ge=0)] = 0.14
    ageing_time: Annotated[Time, Field(gt=0)] = written("1 ms")
    adhesion: Annotated[Force, Field(ge=0)] = written("4.9 uN")


class FieldSpec(SpecModel):
    """Spatial and temporal variation of the substrate friction coefficient.

    A smooth random field of ``modes`` Fourier modes with relative standard
    deviation ``variation`` and ``correlation_length`` (m), drifting over
    ``drift_time`` (s); sudden jumps of relative size ``jump_size`` occur at
    ``jump_rate`` (Hz, at most :data:`MAX_JUMP_RATE_HZ`: faster, they are noise, not
    jumps). A fine static component of relative spread ``roughness`` and
    length ``roughness_length`` (m) stands for the rough back side of the part.
    """

    variation: Annotated[float, Field(ge=0)] = 0.15
    correlation_length: Annotated[Length, Field(gt=0)] = written("40 um")
    drift_time: Annotated[Time, Field(gt=0)] = written("20 s")
    modes: Annotated[int, Field(ge=1, le=MAX_MODES)] = 8
    jump_rate: Annotated[Frequency, Field(ge=0)] = written("0.12 Hz")
    jump_size: Annotated[float, Field(ge=0)] = 0.5
    roughness: Annotated[float, Field(ge=0)] = 0.2
    roughness_length: Annotated[Length, Field(gt=0)] = written("5 um")

    @field_validator("jump_rate")
    @classmethod
    def _jumps_not_noise(cls, value: float) -> float:
        if value > MAX_JUMP_RATE_HZ:
            raise PydanticCustomError(
                "jump_rate", f"expected at most {MAX_JUMP_RATE_HZ:g} Hz, got {value:g} Hz"
            )
        return value


class WallSpec(SpecModel):
    """A straight fixed wall through ``point`` (m); ``normal`` points to free space."""

    kind: Literal["wall"] = "wall"
    name: str = "wall"
    point: Point2
    normal: tuple[float, float]
    friction: Annotated[float, Field(ge=0)] = 0.3

    @field_validator("normal")
    @classmethod
    def _unit_normal(cls, value: tuple[float, float]) -> tuple[float, float]:
        norm = (value[0] ** 2 + value[1] ** 2) ** 0.5
        if norm < 1e-12:
            raise PydanticCustomError("normal", "expected a non-zero direction [nx, ny]")
        return (value[0] / norm, value[1] / norm)


class PartSpec(SpecModel):
    """Another movable part in the scene (e.g. a reference part to align against)."""

    kind: Literal["part"] = "part"
    name: str
    shape: ShapeSpec
    pose: Pose
    weight: Annotated[Force, Field(gt=0)]
    supports: SupportsSpec = Field(default_factory=SupportsSpec)
    friction: FrictionSpec = Field(default_factory=FrictionSpec)


#: A scene object, told apart by its ``kind``.
ObjectSpec = Annotated[WallSpec | PartSpec, Field(discriminator="kind")]


class SceneSpec(SpecModel):
    """Simulation truth: the workpiece's real pose and contact, and other objects."""

    pose: Pose = Field(default_factory=Pose)
    supports: SupportsSpec = Field(default_factory=SupportsSpec)
    friction: FrictionSpec = Field(default_factory=FrictionSpec)
    field: FieldSpec = Field(default_factory=FieldSpec)
    objects: list[ObjectSpec] = Field(default_factory=list)
    initial_dwell: Annotated[Time, Field(ge=0)] = written("30 s")
    pusher_start: Point2 = written(("0 um", "-600 um"))
