"""Support points of a part resting on the substrate, and their load shares.

A micro-part's rough back side does not touch the substrate everywhere: it rests on a
few asperities. Their normal loads are uneven and, for a part that is slightly convex
or bowed, larger near the middle than at the rim. The default ``asperities`` model
draws ``count`` contact points uniformly over the footprint (a fixed seed: a property
of the part, not of the day) and gives each a load share

    w_i  proportional to  h_i * exp(-concentration * (r_i / R)^2),

with ``h_i`` a log-normal asperity height factor (sigma 0.3), ``r_i`` the distance from
the centre of mass and ``R = sqrt(area) / 2``. With ``concentration = 4`` a 500 um
square pushed by a frictionless point needs 0.43 of the central force 0.2 mm off centre
(the compliant simulated pusher with tip friction 0.25 needs about 0.57; paper 001,
section 3: about half); four equal corner supports would give 0.82 and uniform pressure
0.65, too stiff against turning for a part pushed near its corner. ``corners`` puts
equal loads on the polygon's vertices, ``uniform`` a regular grid of equal loads,
``points`` takes them as given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from micropush.errors import MechanicsError
from micropush.mechanics.geometry import FloatArray, point_in_convex, polygon_area


@dataclass(frozen=True)
class Supports:
    """Support points in the object frame (m, shape (n, 2)) and load shares (sum 1)."""

    points: FloatArray
    shares: FloatArray

    def __post_init__(self) -> None:
        if self.points.ndim != 2 or self.points.shape[1] != 2 or len(self.points) == 0:
            raise MechanicsError("supports need at least one (x, y) point")
        if self.shares.shape != (len(self.points),) or np.any(self.shares <= 0):
            raise MechanicsError("every support needs a positive load share")


def make_supports(
    vertices: ArrayLike,
    model: str = "asperities",
    count: int = 12,
    concentration: float = 4.0,
    seed: int = 7,
    points: ArrayLike | None = None,
    weights: ArrayLike | None = None,
) -> Supports:
    """Build the support set of a CCW polygon (object frame, m) by the named model."""
    v = np.asarray(vertices, dtype=float)
    if model == "corners":
        pts = v.copy()
        shares = np.ones(len(v))
    elif model == "uniform":
        side = max(2, round(np.sqrt(count)))
        lo, hi = v.min(axis=0), v.max(axis=0)
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], side), np.linspace(lo[1], hi[1], side))
        cand = np.stack([gx.ravel(), gy.ravel()], axis=1)
        shrunk = v * (1 - 1e-9)
        pts = np.array([p for p in cand if point_in_convex(p, shrunk)] or [np.zeros(2)])
        shares = np.ones(len(pts))
    elif model == "asperities":
        rng = np.random.default_rng(seed)
        lo, hi = v.min(axis=0), v.max(axis=0)
        inner = v * 0.95
        found: list[FloatArray] = []
        while len(found) < count:
            p = lo + (hi - lo) * rng.random(2)
            if point_in_convex(p, inner):
                found.append(p)
        pts = np.array(found)
        radius = np.sqrt(abs(polygon_area(v))) / 2.0
        heights = rng.lognormal(0.0, 0.3, size=count)
        r2 = (pts**2).sum(axis=1) / radius**2
        shares = heights * np.exp(-concentration * r2)
    elif model == "points":
        if points is None:
            raise MechanicsError("the 'points' support model needs points")
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        shares = np.ones(len(pts)) if weights is None else np.asarray(weights, dtype=float)
    else:
        raise MechanicsError(f"unknown support model {model!r}")
    shares = np.asarray(shares, dtype=float)
    return Supports(points=pts, shares=shares / shares.sum())
