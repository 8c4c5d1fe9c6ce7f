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
    vx, vy, om = (float(c) for c in twist)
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
    vx, vy, om = (float(c) for c in twist)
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
