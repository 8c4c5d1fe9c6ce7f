"""Poses and planar shapes of parts (metres and radians after validation).

A shape is given in the object frame. :meth:`ShapeSpec.vertices` returns the
vertices counter-clockwise and centred on the polygon's centroid, which is the
object frame's origin (the centre of mass of a uniform part).
"""

from __future__ import annotations

import math
from typing import Annotated, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from micropush.spec.base import SpecModel, written
from micropush.spec.quantities import Point2, PositiveLength
from micropush.units import Angle, Length

__all__ = ["MAX_VERTICES", "MIN_AREA", "Pose", "RectangleSpec", "RegularSpec", "ShapeSpec"]

#: Smallest accepted polygon area, m² (1 µm²): anything smaller is degenerate.
MIN_AREA = 1e-18
#: Most vertices an outline may have (a polygon's list, a regular polygon's sides).
MAX_VERTICES = 256
#: Relative tolerance for repeated and collinear vertices (of the polygon's size).
_REL_TOL = 1e-9


class Pose(SpecModel):
    """A planar pose: position of the object frame (m) and its rotation θ (rad)."""

    x: Length = written("0 um")
    y: Length = written("0 um")
    theta: Angle = written("0 deg")


class RectangleSpec(SpecModel):
    """An axis-aligned rectangle, width along x and height along y (m)."""

    width: PositiveLength
    height: PositiveLength


class RegularSpec(SpecModel):
    """A regular polygon with ``sides`` edges of length ``side`` (m), one edge facing -y."""

    sides: Annotated[int, Field(ge=3, le=MAX_VERTICES)]
    side: PositiveLength


def _signed_area(p: NDArray[np.float64]) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def check_convex_polygon(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Check a polygon is simple, convex and non-degenerate; return it CCW.

    Raises ``PydanticCustomError`` with a short message naming the offending vertex.
    """
    n = len(points)
    if n < 3:
        raise PydanticCustomError("polygon", "expected at least 3 vertices, got {n}", {"n": n})
    size = float(np.ptp(points, axis=0).max())
    for i in range(n):
        j = (i + 1) % n
        if np.hypot(*(points[j] - points[i])) <= _REL_TOL * size:
            raise PydanticCustomError(
                "polygon", "vertex [{j}] repeats vertex [{i}]", {"i": i, "j": j}
            )
    area = _signed_area(points)
    if abs(area) <= MIN_AREA:
        raise PydanticCustomError("polygon", "polygon has (almost) zero area")
    if area < 0:
        points = points[::-1].copy()
        index = [n - 1 - k for k in range(n)]
    else:
        index = list(range(n))
    turning = 0.0
    for k in range(n):
        a, b, c = points[k - 1], points[k], points[(k + 1) % n]
        e1, e2 = b - a, c - b
        cross = float(e1[0] * e2[1] - e1[1] * e2[0])
        if abs(cross) <= _REL_TOL * float(np.hypot(*e1) * np.hypot(*e2)):
            raise PydanticCustomError(
                "polygon",
                "vertex [{k}] is collinear with its neighbours",
                {"k": index[k]},
            )
        if cross < 0:
            raise PydanticCustomError(
                "polygon", "polygon is not convex at vertex [{k}]", {"k": index[k]}
            )
        turning += math.atan2(cross, float(np.dot(e1, e2)))
    if turning > 2 * math.pi + 1e-6:
        raise PydanticCustomError("polygon", "polygon crosses itself")
    return points


class ShapeSpec(SpecModel):
    """A part outline: exactly one of ``rectangle``, ``polygon`` or ``regular``.

    ``polygon`` lists the vertices (m) in the object frame: at least 3, convex, no
    repeated or collinear consecutive vertices, area above 1 µm². Clockwise input
    is accepted and stored counter-clockwise.
    """

    rectangle: RectangleSpec | None = None
    polygon: Annotated[list[Point2], Field(max_length=MAX_VERTICES)] | None = None
    regular: RegularSpec | None = None

    @field_validator("polygon")
    @classmethod
    def _convex(cls, value: list[tuple[float, float]] | None) -> list[tuple[float, float]] | None:
        if value is None:
            return None
        ccw = check_convex_polygon(np.asarray(value, dtype=float).reshape(-1, 2))
        return [(float(x), float(y)) for x, y in ccw]

    @model_validator(mode="after")
    def _exactly_one(self) -> Self:
        given = [k for k in ("rectangle", "polygon", "regular") if getattr(self, k) is not None]
        if len(given) != 1:
            raise PydanticCustomError(
                "shape", "expected exactly one of: rectangle, polygon, regular"
            )
        return self

    def vertices(self) -> NDArray[np.float64]:
        """Vertices as an (n, 2) array in metres, counter-clockwise, centroid at 0."""
        if self.rectangle is not None:
            w, h = self.rectangle.width / 2, self.rectangle.height / 2
            p = np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=float)
        elif self.regular is not None:
            n = self.regular.sides
            radius = self.regular.side / (2 * math.sin(math.pi / n))
            angles = -math.pi / 2 - math.pi / n + 2 * math.pi * np.arange(n) / n
            p = radius * np.column_stack([np.cos(angles), np.sin(angles)])
        else:
            assert self.polygon is not None
            p = np.asarray(self.polygon, dtype=float)
        return p - _centroid(p)


def _centroid(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Area centroid of a simple polygon (m)."""
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    cx = ((x + xn) * cross).sum() / (6 * area)
    cy = ((y + yn) * cross).sum() / (6 * area)
    return np.array([cx, cy])
