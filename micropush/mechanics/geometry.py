"""Planar geometry of convex polygons and rigid poses (pure math, SI units).

Frames: the world frame O lies on the substrate with the nominal pushing direction +y.
An object frame sits at the part's centre of mass; a pose ``(x, y, theta)`` places the
object frame in the world (metres, metres, radians, theta counter-clockwise from the
world x axis). Polygon vertices are stored counter-clockwise in the object frame.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from micropush.errors import MechanicsError

FloatArray = NDArray[np.float64]


def polygon_area(vertices: ArrayLike) -> float:
    """Signed area (m^2) by the shoelace formula; positive for counter-clockwise order."""
    v = np.asarray(vertices, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def polygon_centroid(vertices: ArrayLike) -> FloatArray:
    """Area centroid (m) of a simple polygon: the centre of mass of a uniform plate."""
    v = np.asarray(vertices, dtype=float)
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    if abs(area) < 1e-300:
        raise MechanicsError("degenerate polygon: zero area")
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def is_convex(vertices: ArrayLike, rel_tol: float = 1e-9) -> bool:
    """True if the polygon turns the same way at every vertex (collinear turns are not convex)."""
    v = np.asarray(vertices, dtype=float)
    if len(v) < 3:
        return False
    e = np.roll(v, -1, axis=0) - v
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    scale = float(np.max(np.linalg.norm(e, axis=1))) ** 2
    if scale == 0.0:
        return False
    tol = rel_tol * scale
    return bool(np.all(cross > tol) or np.all(cross < -tol))


def as_ccw_about_centroid(vertices: ArrayLike) -> FloatArray:
    """Vertices reordered counter-clockwise and shifted so the centroid is the origin."""
    v = np.asarray(vertices, dtype=float)
    if polygon_area(v) < 0:
        v = v[::-1]
    return v - polygon_centroid(v)


def rotation(theta: float) -> FloatArray:
    """2x2 rotation matrix for an angle theta (rad)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def to_world(points: ArrayLike, pose: ArrayLike) -> FloatArray:
    """Object-frame points (m) expressed in the world frame for pose (x, y, theta)."""
    p = np.asarray(pose, dtype=float)
    return np.asarray(points, dtype=float) @ rotation(p[2]).T + p[:2]


def to_body(points: ArrayLike, pose: ArrayLike) -> FloatArray:
    """World points (m) expressed in the object frame of pose (x, y, theta)."""
    p = np.asarray(pose, dtype=float)
    return (np.asarray(points, dtype=float) - p[:2]) @ rotation(p[2])


def outward_normals(vertices: ArrayLike) -> FloatArray:
    """Unit outward normal of each edge i (from vertex i to i+1) of a CCW polygon."""
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1)
    return n / np.linalg.norm(n, axis=1)[:, None]


def edge_facing(vertices: ArrayLike, pose: ArrayLike, direction: ArrayLike) -> int:
    """Index of the edge whose outward normal (in the world) points most along ``direction``.

    The part's "near" edge for pushing along +y is ``edge_facing(v, pose, (0, -1))``.
    """
    n_world = outward_normals(vertices) @ rotation(float(np.asarray(pose)[2])).T
    return int(np.argmax(n_world @ np.asarray(direction, dtype=float)))


#: The world direction each named edge's outward normal points most along, as seen by a
#: pusher looking along +y: the ``near`` edge faces it.
EDGE_DIRECTIONS: dict[str, tuple[float, float]] = {
    "near": (0.0, -1.0),
    "far": (0.0, 1.0),
    "left": (-1.0, 0.0),
    "right": (1.0, 0.0),
}


def push_angle(vertices: ArrayLike, pose: ArrayLike, edge: int) -> float:
    """The direction that pushes straight into ``edge`` (its inward normal in the world),
    as an angle from +y towards +x (rad): the ``alpha`` of a head-on push."""
    n = -(outward_normals(vertices)[edge] @ rotation(float(np.asarray(pose)[2])).T)
    return float(np.arctan2(n[0], n[1]))


def inside_friction_cone(alpha: float, normal_angle: float, mu: float) -> bool:
    """Whether a push along ``alpha`` (rad from +y towards +x) into an edge whose head-on
    push is ``normal_angle`` stays inside the contact's friction cone, so the tip sticks
    to the edge: -mu <= tan(alpha - normal_angle) <= mu, pushing into the edge."""
    d = alpha - normal_angle
    return math.cos(d) > 0.0 and abs(math.tan(d)) <= mu * (1.0 + 1e-12)


def fit_edge(points: ArrayLike, near_angle: float) -> tuple[FloatArray, float, float]:
    """The straight edge through touched ``points`` (world, m; at least two): its point
    nearest their centroid, its angle against world x (rad, the one of the two
    directions nearest ``near_angle``) and the span of the points along it (m). A total
    least-squares fit: every touch has the same error, across the edge."""
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        raise MechanicsError("an edge needs at least two touched points")
    centre = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - centre)
    d = vt[0]
    theta = math.atan2(d[1], d[0])
    turn = (theta - near_angle + math.pi / 2) % math.pi - math.pi / 2
    theta = near_angle + turn
    along = (p - centre) @ np.array([math.cos(theta), math.sin(theta)])
    return centre, theta, float(along.max() - along.min())


def pose_from_edge(
    vertices: ArrayLike, prior: ArrayLike, edge: int, point: ArrayLike, angle: float
) -> FloatArray:
    """The part's pose (x, y, theta) that puts ``edge`` on a measured straight edge
    through ``point`` (world, m) at ``angle`` (rad against x), nearest to ``prior``: the
    angle from the measurement, the position moved from the prior across the edge only
    (one edge tells nothing of where along it the part lies)."""
    v = np.asarray(vertices, dtype=float)
    p = np.asarray(prior, dtype=float)
    a, b = v[edge], v[(edge + 1) % len(v)]
    body = math.atan2(b[1] - a[1], b[0] - a[0])
    theta = angle - body
    theta = p[2] + (theta - p[2] + math.pi) % (2 * math.pi) - math.pi
    trial = np.array([p[0], p[1], theta])
    mid = to_world(0.5 * (a + b), trial)
    normal = outward_normals(v)[edge] @ rotation(theta).T
    shift = float((np.asarray(point, dtype=float) - mid) @ normal) * normal
    return np.array([p[0] + shift[0], p[1] + shift[1], theta])


def edge_point(vertices: ArrayLike, pose: ArrayLike, edge: int, offset: float) -> FloatArray:
    """World point on ``edge`` at ``offset`` (m) from its middle, towards its end vertex."""
    v = np.asarray(vertices, dtype=float)
    a, b = v[edge], v[(edge + 1) % len(v)]
    t = (b - a) / np.linalg.norm(b - a)
    return to_world(0.5 * (a + b) + offset * t, pose)


def point_in_convex(point: ArrayLike, vertices: ArrayLike) -> bool:
    """True if ``point`` lies strictly inside the CCW convex polygon (same frame)."""
    v = np.asarray(vertices, dtype=float)
    p = np.asarray(point, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    d = p - v
    return bool(np.all(e[:, 0] * d[:, 1] - e[:, 1] * d[:, 0] > 0))
