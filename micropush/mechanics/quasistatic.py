"""Quasi-static planar sliding of a rigid part on point supports (pure math, SI).

A part rests on supports ``p_i`` (m, object frame relative to the centre of mass, or
world-aligned offsets) with friction magnitudes ``a_i = mu_i * N_i`` (N). A *twist*
``q = (vx, vy, omega)`` (m/s, m/s, rad/s) is the part's velocity at its centre of mass;
a *wrench* ``w = (Fx, Fy, tau)`` (N, N, N m) is a force with its moment about the centre
of mass. The friction power of a twist is ``D(q) = sum a_i |v_i(q)|``; it is the support
function of the *limit surface*, the boundary of the set of wrenches the supports can
resist. Two equivalent formulations give the motion an applied wrench produces:

* minimum power (Mason): among twists with ``w . q = 1`` the motion minimises ``D``;
* force balance (Yoshikawa / paper 000 eqs. 8-12): the friction wrench of the twist,
  ``-sum a_i [u_i; r_i x u_i]`` with ``u_i = v_i/|v_i|``, balances ``w``.

The centre of rotation (COR) of a twist is ``(-vy/omega, vx/omega)``; the centre of
friction (COF) is ``sum a_i p_i / sum a_i``. A line of force through the COF
translates the part; otherwise the part turns away from the side the force passes on,
about a COR on the perpendicular from the COF to the line of force, on the far side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from micropush.errors import MechanicsError
from micropush.mechanics._kernels import gauge as _gauge
from micropush.mechanics.geometry import FloatArray


def _arrays(points: ArrayLike, a: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
    m = np.ascontiguousarray(np.asarray(a, dtype=float).reshape(-1))
    if len(p) != len(m) or len(p) == 0:
        raise MechanicsError("need one friction magnitude per support point")
    if np.any(m < 0) or m.sum() <= 0:
        raise MechanicsError("friction magnitudes must be >= 0 and not all zero")
    return p, m


def _char_length(p: FloatArray) -> float:
    r = float(np.sqrt((p**2).sum(axis=1).max()))
    return r if r > 0 else 1.0


def support_velocities(points: ArrayLike, twist: ArrayLike) -> FloatArray:
    """Velocity (m/s) of each support point under the twist (vx, vy, omega)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    vx, vy, om = (float(c) for c in np.asarray(twist, dtype=float))
    return np.stack([vx - om * p[:, 1], vy + om * p[:, 0]], axis=1)


def dissipation(points: ArrayLike, a: ArrayLike, twist: ArrayLike) -> float:
    """Friction power D(q) = sum a_i |v_i| (W): the limit surface's support function."""
    p, m = _arrays(points, a)
    return float((m * np.linalg.norm(support_velocities(p, twist), axis=1)).sum())


def friction_wrench(points: ArrayLike, a: ArrayLike, twist: ArrayLike) -> FloatArray:
    """Friction wrench (N, N, N m) on the part for a twist; supports at rest contribute 0."""
    p, m = _arrays(points, a)
    v = support_velocities(p, twist)
    speed = np.linalg.norm(v, axis=1)
    u = np.divide(v, speed[:, None], out=np.zeros_like(v), where=speed[:, None] > 0)
    f = -m[:, None] * u
    return np.array([f[:, 0].sum(), f[:, 1].sum(), (p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0]).sum()])


def center_of_friction(points: ArrayLike, a: ArrayLike) -> FloatArray:
    """COF (m): the friction-weighted mean of the support points (paper 000, eq. 20)."""
    p, m = _arrays(points, a)
    return (m[:, None] * p).sum(axis=0) / m.sum()


def center_of_rotation(twist: ArrayLike) -> FloatArray:
    """COR (m) of a twist; infinite components for a pure translation."""
    vx, vy, om = (float(c) for c in np.asarray(twist, dtype=float))
    if om == 0.0:
        return np.array([np.inf, np.inf])
    return np.array([-vy / om, vx / om])


def point_force_wrench(point: ArrayLike, force: ArrayLike) -> FloatArray:
    """Wrench (N, N, N m) of a force (N) applied at a point (m)."""
    c = np.asarray(point, dtype=float)
    f = np.asarray(force, dtype=float)
    return np.array([f[0], f[1], c[0] * f[1] - c[1] * f[0]])


@dataclass(frozen=True)
class Motion:
    """The quasi-static answer to an applied wrench.

    ``twist`` is normalised so that ``wrench . twist = 1``; ``gauge`` is how far the
    wrench reaches out of the limit surface (< 1: the part holds, 1: on the surface);
    ``cor`` is the centre of rotation (m).
    """

    twist: FloatArray
    gauge: float
    cor: FloatArray


def motion_for_wrench(points: ArrayLike, a: ArrayLike, wrench: ArrayLike) -> Motion:
    """Minimum-power motion of the part under ``wrench`` (see module docstring)."""
    p, m = _arrays(points, a)
    w = np.asarray(wrench, dtype=float)
    if not np.any(w):
        raise MechanicsError("a zero wrench produces no motion")
    L = _char_length(p)
    q = np.zeros(3)
    g = float(_gauge(p[:, 0].copy(), p[:, 1].copy(), m, L, w[0], w[1], w[2], q, 100))
    twist = np.array([q[0], q[1], q[2] / L])
    twist /= float(w @ twist)
    return Motion(twist=twist, gauge=g, cor=center_of_rotation(twist))


def motion_by_force_balance(points: ArrayLike, a: ArrayLike, wrench: ArrayLike) -> Motion:
    """The same motion found the other way: the twist whose friction wrench balances ``w``.

    Solves ``friction_wrench(q) / |.| = -w / |w|`` on the sphere of unit scaled twists
    (scipy least squares from several starts). Slower; used to cross-check.
    """
    p, m = _arrays(points, a)
    w = np.asarray(wrench, dtype=float)
    L = _char_length(p)
    ws = np.array([w[0], w[1], w[2] / L])
    target = -ws / np.linalg.norm(ws)

    def unit(angles: FloatArray) -> FloatArray:
        th, ph = angles
        return np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])

    def residual(angles: FloatArray) -> FloatArray:
        qs = unit(angles)
        f = friction_wrench(p / L, m, qs)
        f = np.array([f[0], f[1], f[2]])
        return f / np.linalg.norm(f) - target

    best = None
    for th0 in np.linspace(0.3, np.pi - 0.3, 5):
        for ph0 in np.linspace(0.0, 2 * np.pi, 6, endpoint=False):
            sol = least_squares(residual, [th0, ph0], xtol=1e-14, ftol=1e-14, gtol=1e-14)
            if best is None or sol.cost < best.cost:
                best = sol
    assert best is not None
    qs = unit(best.x)
    twist = np.array([qs[0], qs[1], qs[2] / L])
    twist /= float(w @ twist)
    gauge = float(w @ twist) / dissipation(p, m, twist)
    return Motion(twist=twist, gauge=gauge, cor=center_of_rotation(twist))


def breakaway_force(
    points: ArrayLike, a: ArrayLike, contact: ArrayLike, direction: ArrayLike
) -> float:
    """Smallest force (N) along ``direction`` at ``contact`` (m) that makes the part slide."""
    d = np.asarray(direction, dtype=float)
    w = point_force_wrench(contact, d / np.linalg.norm(d))
    return 1.0 / motion_for_wrench(points, a, w).gauge


@dataclass(frozen=True)
class PushMotion:
    """Quasi-static motion of a part pushed at a point by a kinematic pusher.

    ``twist`` (m/s, m/s, rad/s) at the centre of mass; ``force`` (N, world) the pusher
    force at the contact (its magnitude is the friction it overcomes); ``mode`` is
    ``"sticking"`` or ``"sliding"`` (the tip slides along the edge: the force lies on an
    edge of the friction cone).
    """

    twist: FloatArray
    force: FloatArray
    mode: str


def _moment_about(
    points: FloatArray, a: FloatArray, twist: FloatArray, c: FloatArray
) -> tuple[FloatArray, float]:
    w = friction_wrench(points, a, twist)
    return w[:2], float(w[2] - (c[0] * w[1] - c[1] * w[0]))


def push_motion(
    points: ArrayLike,
    a: ArrayLike,
    contact: ArrayLike,
    inward_normal: ArrayLike,
    pusher_velocity: ArrayLike,
    tip_friction: float,
) -> PushMotion:
    """Twist of a part pushed at ``contact`` (m, relative to its centre of mass, world
    axes) by a point moving at ``pusher_velocity`` (m/s), Mason's quasi-static pushing.

    Sticking is tried first: the contact point moves with the pusher and the part turns
    at the rate whose friction wrench has no moment about the contact. If that force
    leaves the friction cone ``|F_t| <= mu_c F_n`` (paper 001 eq. 4), the tip slides:
    the force lies on the cone's edge and only the normal velocity is imposed.
    """
    p, m = _arrays(points, a)
    c = np.asarray(contact, dtype=float)
    n = np.asarray(inward_normal, dtype=float)
    n = n / np.linalg.norm(n)
    t = np.array([-n[1], n[0]])
    vp = np.asarray(pusher_velocity, dtype=float)
    if vp @ n <= 0:
        raise MechanicsError("the pusher moves away from the edge: no pushing contact")

    def twist_of(om: float) -> FloatArray:
        return np.array([vp[0] + om * c[1], vp[1] - om * c[0], om])

    L = _char_length(p)
    scale = float(np.linalg.norm(vp)) / L

    def g(om: float) -> float:
        return _moment_about(p, m, twist_of(om), c)[1]

    lo, hi = -scale, scale
    while g(lo) * g(hi) > 0 and hi < 1e8 * scale:
        lo *= 4.0
        hi *= 4.0
    from scipy.optimize import brentq

    om = float(brentq(g, lo, hi, xtol=1e-14 * scale, rtol=1e-12, maxiter=200))
    q = twist_of(om)
    f_fric, _ = _moment_about(p, m, q, c)
    force = -f_fric
    fn, ft = float(force @ n), float(force @ t)
    if fn > 0 and abs(ft) <= tip_friction * fn * (1 + 1e-9):
        return PushMotion(q, force, "sticking")
    best: PushMotion | None = None
    for sign in (1.0, -1.0):
        d = n + sign * tip_friction * t
        d = d / np.linalg.norm(d)
        motion = motion_for_wrench(p, m, point_force_wrench(c, d))
        qs = motion.twist
        vc = np.array([qs[0] - qs[2] * c[1], qs[1] + qs[2] * c[0]])
        vn = float(vc @ n)
        if vn <= 0:
            continue
        qs = qs * float(vp @ n) / vn
        slip = float((vp - np.array([qs[0] - qs[2] * c[1], qs[1] + qs[2] * c[0]])) @ t)
        # the tangential force on the part points along the pusher's slip over the part
        if sign * slip >= -1e-12 * float(np.linalg.norm(vp)):
            mag = dissipation(p, m, qs) / float(d @ vc * float(vp @ n) / vn)
            best = PushMotion(qs, d * mag, "sliding")
            break
    if best is None:
        raise MechanicsError("no consistent sliding mode for this push")
    return best


def push_path(
    points: ArrayLike,
    a: ArrayLike,
    vertices: ArrayLike,
    edge: int,
    offset: float,
    pusher_velocity: ArrayLike,
    tip_friction: float,
    duration: float,
    steps: int = 2000,
    pose0: ArrayLike = (0.0, 0.0, 0.0),
) -> tuple[FloatArray, FloatArray]:
    """Integrate quasi-static pushing with a kinematic point pusher (pure math).

    The pusher starts touching ``edge`` of the part (object-frame ``vertices``, CCW) at
    ``offset`` (m) from the edge's middle and moves at ``pusher_velocity`` (m/s, world)
    for ``duration`` s. Returns times (s) and poses (x, y, theta) of the part. The tip
    slides along the edge when the cone requires it; the run ends early if it leaves
    the edge.
    """
    from micropush.mechanics.geometry import outward_normals, rotation

    v = np.asarray(vertices, dtype=float)
    pts = np.asarray(points, dtype=float)
    e0, e1 = v[edge], v[(edge + 1) % len(v)]
    tang = (e1 - e0) / np.linalg.norm(e1 - e0)
    s = 0.5 * float(np.linalg.norm(e1 - e0)) + offset
    n_body = -outward_normals(v)[edge]
    pose = np.asarray(pose0, dtype=float).copy()
    vp = np.asarray(pusher_velocity, dtype=float)
    dt = duration / steps
    times = [0.0]
    poses = [pose.copy()]
    edge_len = float(np.linalg.norm(e1 - e0))
    for k in range(steps):
        R = rotation(pose[2])
        c_world_rel = R @ (e0 + s * tang)
        motion = push_motion(pts @ R.T, a, c_world_rel, R @ n_body, vp, tip_friction)
        q = motion.twist
        vc = np.array([q[0] - q[2] * c_world_rel[1], q[1] + q[2] * c_world_rel[0]])
        s += float((vp - vc) @ (R @ tang)) * dt
        pose = pose + q * dt
        times.append((k + 1) * dt)
        poses.append(pose.copy())
        if not 0.0 <= s <= edge_len:
            break
    return np.array(times), np.array(poses)
