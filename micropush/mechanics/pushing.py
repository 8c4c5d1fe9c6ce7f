"""The simulated pushing world: rigid parts, a compliant pusher, friction that drifts.

This is the physics the simulated hardware profile runs (pure math, no I/O, no clock:
time enters only as the sample index). It models, per sample of ``dt`` seconds:

* **Parts** are rigid convex polygons on point supports (:mod:`.supports`). Support i
  carries the friction magnitude ``a_i = mu_k * share_i * (weight + adhesion) * field``.
* **Stick and slip.** A part at rest holds while the applied wrench lies inside its
  *static* limit surface, the kinetic one scaled by ``static_ratio + ageing *
  ln(1 + t_stuck / ageing_time)`` (contact ageing: the longer it rests, the harder it
  sticks; paper 001's break-away peak after the approach). Once outside, the part slips
  along the limit-surface normal (the minimum-power motion, :mod:`.quasistatic`) under
  kinetic friction and its own mass and rotational inertia, and sticks again when its
  velocity returns to zero. Stick-slip, break-away peaks and separation from the tip are
  the result, not an input.
* **The pusher** is a cantilever: a spring of stiffness ``(lateral, axial)`` between
  the stage (the base) and a point tip. In contact the tip sticks to the edge while
  ``|F_t| <= mu_c F_n`` (paper 001 eq. 4) and slides along it otherwise; it loses
  contact when the normal force would pull, or when it slides off a corner. While the
  touched part slips, a damper along the contact normal (damping ratio ``damping_ratio``
  of the part on the cantilever) acts on the velocity of the pusher relative to the
  part's contact point: it calms the release after a slip and is zero while the part
  follows the pusher, so a steady push is not slowed by it and turns the part as the
  quasi-static model does at any speed. Within a sample the contact forces are taken
  with the pusher and the part at the same instant (the start of each sub-step).
* **Other objects**: movable parts (same model) and fixed walls (half planes) touch
  the parts through stiff compliant contacts; walls add Coulomb friction while sliding.
* **The substrate friction field** multiplies each support's friction by
  ``exp(sum_j A_j cos(k_j . x + w_j t + phi_j) - s^2/2)``: a broad drifting component
  (correlation length, drift time) that moves the centre of friction, a fine static one
  (the rough back side, a few micrometres) that makes the stick-slip irregular, and
  rare sudden jumps of single supports (a Poisson process) that move the COF abruptly.

Everything random is drawn once, from the seed, when the world is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from micropush.errors import MechanicsError
from micropush.mechanics._pushing_kernel import PAR, WorldArrays, _update_friction, step_block
from micropush.mechanics.geometry import FloatArray, as_ccw_about_centroid, is_convex
from micropush.mechanics.supports import Supports
from micropush.slots import pack

GRAVITY = 9.80665  # m/s^2


@dataclass(frozen=True)
class FrictionParams:
    """Support friction: kinetic coefficient, static/kinetic ratio and contact ageing."""

    kinetic: float = 0.35
    static_ratio: float = 1.35
    ageing: float = 0.14
    ageing_time_s: float = 1e-3
    adhesion_N: float = 4.9e-6


@dataclass(frozen=True)
class BodyParams:
    """A movable rigid part: CCW vertices about its centre of mass (m), weight (N)."""

    vertices: FloatArray
    supports: Supports
    weight_N: float
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction: FrictionParams = field(default_factory=FrictionParams)
    initial_rest_s: float = 30.0

    def __post_init__(self) -> None:
        if not is_convex(self.vertices):
            raise MechanicsError("a part must be a convex, non-degenerate polygon")
        if self.weight_N <= 0:
            raise MechanicsError("a part's weight must be positive")


@dataclass(frozen=True)
class WallParams:
    """A fixed wall: a point on its face (m), the unit normal into free space, mu."""

    point: tuple[float, float]
    normal: tuple[float, float]
    friction: float = 0.3


@dataclass(frozen=True)
class PusherParams:
    """Cantilever: lateral (x) and axial (y, sensitive) stiffness (N/m), tip friction, and
    the damping ratio of the tip's release after a slip (see the module docstring)."""

    axial_stiffness: float = 8.0
    lateral_stiffness: float = 80.0
    tip_friction: float = 0.25
    damping_ratio: float = 0.15


@dataclass(frozen=True)
class FieldParams:
    """Substrate friction field: relative spread, scales, drift and COF jumps."""

    variation: float = 0.15
    correlation_length_m: float = 40e-6
    drift_time_s: float = 20.0
    modes: int = 8
    roughness_variation: float = 0.2
    roughness_length_m: float = 5e-6
    jump_rate_Hz: float = 0.12
    jump_size: float = 0.5
    horizon_s: float = 3600.0


@dataclass(frozen=True)
class WorldParams:
    """Everything the world needs: the pushed part first, then the other objects."""

    bodies: tuple[BodyParams, ...]
    walls: tuple[WallParams, ...] = ()
    pusher: PusherParams = field(default_factory=PusherParams)
    field: FieldParams = field(default_factory=FieldParams)
    dt_s: float = 1e-4
    thickness_m: float = 200e-6
    density_kg_m3: float | None = None
    object_stiffness: float = 50.0
    object_friction: float = 0.3
    field_every: int = 10
    pusher_start: tuple[float, float] = (0.0, -600e-6)


@dataclass
class PushBlock:
    """What the world did over one block of samples (all SI)."""

    force: FloatArray  # (n, 2) the cantilever's spring force (its deflection times stiffness), N
    poses: FloatArray  # (n, nbodies, 3) x, y, theta
    contact: np.ndarray  # (n,) int8: 0 no tip contact, else 1 + index of the touched body
    obstacle: np.ndarray  # (n,) int8: the pushed part touches another object or a wall
    slipping: np.ndarray  # (n,) int8: the pushed part is slipping
    contact_force: FloatArray  # (n, 2) force of the tip on the part (spring and damper), N


def _second_moment_per_area(v: FloatArray) -> float:
    """Polar second moment of area about the centroid divided by the area (m^2)."""
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    area = 0.5 * cr.sum()
    jx = (cr * (y * y + y * yn + yn * yn)).sum() / 12.0
    jy = (cr * (x * x + x * xn + xn * xn)).sum() / 12.0
    return float((jx + jy) / area)


class PushingWorld:
    """Sample-by-sample simulation of the pushing scene; :meth:`step` takes blocks."""

    def __init__(self, params: WorldParams, rng: np.random.Generator) -> None:
        if not params.bodies:
            raise MechanicsError("the world needs the pushed part")
        self.params = params
        nb = len(params.bodies)
        verts: list[tuple[float, float]] = []
        vstart: list[int] = []
        vcount: list[int] = []
        sup_i = []
        sup_f = []
        self.body_f = np.zeros((nb, 10))
        self.body_i = np.zeros((nb, 2), dtype=np.int64)
        self.body_p = np.zeros((nb, 6))
        m_min = math.inf
        for b, body in enumerate(params.bodies):
            v = as_ccw_about_centroid(body.vertices)
            vstart.append(sum(vcount))
            vcount.append(len(v))
            verts.extend(v)
            mass = body.weight_N / GRAVITY
            inertia = mass * _second_moment_per_area(v)
            m_min = min(m_min, mass)
            L = float(np.sqrt((body.supports.points**2).sum(axis=1).max())) or 1e-6
            c = 2 * params.pusher.damping_ratio * math.sqrt(mass)
            fr = body.friction
            self.body_p[b] = (mass, inertia, L, c, fr.static_ratio, fr.ageing)
            self.body_f[b, :3] = body.pose
            self.body_f[b, 6] = body.initial_rest_s
            load = body.weight_N + fr.adhesion_N
            for p, share in zip(body.supports.points, body.supports.shares, strict=True):
                sup_i.append(b)
                sup_f.append((p[0], p[1], share * load, fr.kinetic))
        ages = {float(b.friction.ageing_time_s) for b in params.bodies}
        if len(ages) != 1:
            raise MechanicsError("all parts must share one ageing time")
        self.verts = np.ascontiguousarray(np.array(verts, dtype=np.float64))
        self.vstart = np.array(vstart, dtype=np.int64)
        self.vcount = np.array(vcount, dtype=np.int64)
        self.sup_i = np.array(sup_i, dtype=np.int64)
        self.scount = np.bincount(self.sup_i, minlength=nb).astype(np.int64)
        self.sstart = np.concatenate([[0], np.cumsum(self.scount)[:-1]]).astype(np.int64)
        self.sup_f = np.array(sup_f, dtype=float)
        self.walls = np.array(
            [
                (
                    w.point[0],
                    w.point[1],
                    *(np.asarray(w.normal) / np.linalg.norm(w.normal)),
                    w.friction,
                )
                for w in params.walls
            ],
            dtype=float,
        ).reshape(-1, 5)
        self.tip_f = np.array([0.0, params.pusher_start[0], params.pusher_start[1], 0.0])
        self.tip_i = np.array([-1, 0], dtype=np.int64)
        self._build_field(params.field, rng)
        ns = len(self.sup_i)
        self.jm = np.ones(ns)
        self.ak = np.zeros(ns)
        self.fbroad = np.zeros(ns)
        self.qwarm = np.zeros((nb, 3))
        self.counters = np.zeros(2, dtype=np.int64)
        # Sub-steps resolve the fastest contact oscillation while a part slips: the tip
        # alone, or two parts pressed together at two vertices (half the mass each).
        k_tip = max(params.pusher.axial_stiffness, params.pusher.lateral_stiffness)
        period = 2 * math.pi * math.sqrt(m_min / k_tip)
        nsub = max(1, math.ceil(params.dt_s / (period / 6)))
        period_touch = 2 * math.pi * math.sqrt(m_min / max(k_tip, 4.0 * params.object_stiffness))
        nsub_touch = max(nsub, math.ceil(params.dt_s / (period_touch / 6)))
        pu = params.pusher
        self.par = pack(
            PAR,
            dt=params.dt_s,
            kx=pu.lateral_stiffness,
            ky=pu.axial_stiffness,
            mu_c=pu.tip_friction,
            k_obj=params.object_stiffness,
            mu_obj=params.object_friction,
            field_every=params.field_every,
            nsub=nsub,
            ageing_time=ages.pop(),
            v_reg=1e-6,
            field_norm=self._field_norm,
            v_stick=5e-6,
            nsub_touch=nsub_touch,
        )
        self.samples = 0
        _update_friction(
            self.body_f,
            self.sup_i,
            self.sup_f,
            self.fk,
            self.fw,
            self.fphi,
            self.famp,
            self.jm,
            self.ak,
            self.fbroad,
            0.0,
            self._field_norm,
            True,
        )

    def _build_field(self, fp: FieldParams, rng: np.random.Generator) -> None:
        m = max(1, fp.modes)
        ang = rng.uniform(0, 2 * np.pi, size=2 * m)
        mag = np.concatenate(
            [
                rng.rayleigh(1.0, size=m) / fp.correlation_length_m,
                rng.rayleigh(1.0, size=m) / fp.roughness_length_m,
            ]
        )
        self.fk = np.stack([mag * np.cos(ang), mag * np.sin(ang)], axis=1)
        drift = 2 * np.pi / fp.drift_time_s * rng.uniform(0.5, 1.5, size=m)
        self.fw = np.concatenate([drift * rng.choice([-1.0, 1.0], size=m), np.zeros(m)])
        self.fphi = rng.uniform(0, 2 * np.pi, size=2 * m)
        amp_broad = fp.variation * math.sqrt(2.0 / m)
        amp_fine = fp.roughness_variation * math.sqrt(2.0 / m)
        self.famp = np.concatenate([np.full(m, amp_broad), np.full(m, amp_fine)])
        self._field_norm = 0.5 * (fp.variation**2 + fp.roughness_variation**2)
        n_jumps = rng.poisson(fp.jump_rate_Hz * fp.horizon_s) if fp.jump_rate_Hz > 0 else 0
        self.jt = np.sort(rng.uniform(0, fp.horizon_s, size=n_jumps))
        self.js = rng.integers(0, len(self.sup_i), size=n_jumps).astype(np.int64)
        self.jf = np.exp(rng.normal(0.0, fp.jump_size, size=n_jumps) + 0.0)

    def rotate_substrate(self, delta: float, axis: tuple[float, float]) -> None:
        """Turn the substrate by ``delta`` (rad, counter-clockwise) about ``axis`` (m):
        the bodies resting on it and the walls fixed to it turn with it, and so does its
        friction field (each point of the substrate keeps its friction). The tip must
        touch nothing: raises :class:`MechanicsError` while it does."""
        if self.tip_i[0] >= 0:
            raise MechanicsError("the substrate cannot turn while the tip touches a part")
        c, s = math.cos(delta), math.sin(delta)
        rot = np.array([[c, -s], [s, c]])
        centre = np.asarray(axis, dtype=float)
        self.body_f[:, :2] = (self.body_f[:, :2] - centre) @ rot.T + centre
        self.body_f[:, 2] += delta
        self.body_f[:, 3:6] = 0.0
        if len(self.walls):
            self.walls[:, :2] = (self.walls[:, :2] - centre) @ rot.T + centre
            self.walls[:, 2:4] = self.walls[:, 2:4] @ rot.T
        # cos(k . p' + phi) at p' = R(-delta)(p - c) + c is cos(k' . p + phi') with
        # k' = R(delta) k and phi' = phi + (k - k') . c
        turned = self.fk @ rot.T
        self.fphi += (self.fk - turned) @ centre
        self.fk[:] = turned

    @property
    def n_bodies(self) -> int:
        return len(self.body_f)

    def poses(self) -> FloatArray:
        """Current poses (x, y, theta) of all bodies, shape (nbodies, 3)."""
        return self.body_f[:, :3].copy()

    def support_friction(self, body: int = 0) -> tuple[FloatArray, FloatArray]:
        """Support points (object frame, m) and current kinetic friction magnitudes (N)."""
        sel = self.sup_i == body
        return self.sup_f[sel, :2].copy(), self.ak[sel].copy()

    def step(self, base: ArrayLike) -> PushBlock:
        """Advance one sample per row of ``base`` (pusher base positions, m, shape (n, 2))."""
        b = np.ascontiguousarray(np.asarray(base, dtype=float).reshape(-1, 2))
        n = len(b)
        nb = self.n_bodies
        out_force = np.empty((n, 2))
        out_contact_force = np.empty((n, 2))
        out_pose = np.empty((n, nb, 3))
        out_contact = np.empty(n, dtype=np.int8)
        out_touch = np.empty(n, dtype=np.int8)
        out_slip = np.empty(n, dtype=np.int8)
        step_block(
            b,
            self.samples,
            self.state_arrays(),
            out_force,
            out_contact_force,
            out_pose,
            out_contact,
            out_touch,
            out_slip,
        )
        self.samples += n
        return PushBlock(out_force, out_pose, out_contact, out_touch, out_slip, out_contact_force)

    def state_arrays(self) -> WorldArrays:
        """The world's state and parameter arrays, by name, as the compiled
        :func:`~micropush.mechanics._pushing_kernel.world_sample` takes them; it updates
        them in place."""
        return WorldArrays(**{name: getattr(self, name) for name in WorldArrays._fields})
