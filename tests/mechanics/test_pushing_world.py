"""The compliant simulated world: holding, break-away, ageing, stick-slip, contacts.

A uniform friction field is used unless a test says otherwise, so the friction of each
support is known exactly and the quasi-static limit surface (:mod:`.quasistatic`)
predicts what the world must do.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from micropush.errors import MechanicsError
from micropush.mechanics.geometry import edge_facing, to_body, to_world
from micropush.mechanics.pushing import (
    BodyParams,
    FieldParams,
    FrictionParams,
    PushBlock,
    PusherParams,
    PushingWorld,
    WallParams,
    WorldParams,
)
from micropush.mechanics.quasistatic import breakaway_force, center_of_friction, push_path
from micropush.mechanics.supports import Supports, make_supports

Array = NDArray[np.float64]

H = 250e-6
SQUARE = np.array([[-H, -H], [H, -H], [H, H], [-H, H]])
WEIGHT = 1.1e-6  # N
DT = 1e-4  # s, the world's default sample period
SPEED = 0.2e-3  # m/s
UNIFORM = FieldParams(variation=0.0, roughness_variation=0.0, jump_rate_Hz=0.0)
SUPPORTS = make_supports(SQUARE)
KY = PusherParams().axial_stiffness


def make_world(
    *,
    friction: FrictionParams | None = None,
    rest: float = 30.0,
    start: tuple[float, float] = (0.0, -H - 1e-9),
    bodies: tuple[BodyParams, ...] | None = None,
    walls: tuple[WallParams, ...] = (),
    pusher: PusherParams | None = None,
    field: FieldParams = UNIFORM,
    seed: int = 0,
    supports: Supports = SUPPORTS,
) -> PushingWorld:
    if bodies is None:
        bodies = (
            BodyParams(
                SQUARE, supports, WEIGHT, friction=friction or FrictionParams(), initial_rest_s=rest
            ),
        )
    params = WorldParams(
        bodies=bodies, walls=walls, pusher=pusher or PusherParams(), field=field, pusher_start=start
    )
    return PushingWorld(params, np.random.default_rng(seed))


def line(p0: tuple[float, float], p1: tuple[float, float], speed: float = SPEED) -> Array:
    """Base positions, one per sample, from p0 (excluded) to p1 at constant speed."""
    a, b = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    n = max(1, round(float(np.linalg.norm(b - a)) / speed / DT))
    u = np.arange(1, n + 1)[:, None] / n
    return a + u * (b - a)


def kinetic_magnitudes(fr: FrictionParams, supports: Supports = SUPPORTS) -> Array:
    return fr.kinetic * supports.shares * (WEIGHT + fr.adhesion_N)


def onsets(slipping: np.ndarray) -> int:
    return int(np.sum(np.diff(slipping.astype(int)) == 1))


# -- 9. inside the static limit surface nothing moves; break-away at the limit ---------


def test_hold_inside_static_limit_then_break_away() -> None:
    fr = FrictionParams(ageing=0.0)
    world = make_world(friction=fr, rest=0.0)
    a_k = kinetic_magnitudes(fr)
    contact = (0.0, -H)
    f_kinetic = breakaway_force(SUPPORTS.points, a_k, contact, (0, 1))
    f_static = breakaway_force(SUPPORTS.points, fr.static_ratio * a_k, contact, (0, 1))
    # press with a force ramp to 0.9 of the static limit: force = stiffness x deflection
    force = np.linspace(0.0, 0.9 * f_static, 3000)[1:]
    base = np.stack([np.zeros_like(force), -H + force / KY], axis=1)
    blk = world.step(base)
    pts, ak_world = world.support_friction()
    np.testing.assert_allclose(pts, SUPPORTS.points)
    np.testing.assert_allclose(ak_world, a_k, rtol=1e-12)  # the uniform field is exact
    assert np.all(blk.contact == 1)
    assert not blk.slipping.any()
    assert np.max(np.abs(blk.poses[:, 0, :2])) <= 1e-15
    assert np.max(np.abs(blk.poses[:, 0, 2])) <= 1e-15
    np.testing.assert_allclose(blk.force[:, 1], force, rtol=1e-9, atol=1e-15)
    # ramp beyond: the part slips only once the force leaves the static limit surface
    force = np.linspace(0.9 * f_static, 1.5 * f_static, 6000)[1:]
    blk = world.step(np.stack([np.zeros_like(force), -H + force / KY], axis=1))
    assert blk.slipping.any()
    k = int(np.argmax(blk.slipping))
    assert np.max(np.abs(blk.poses[:k, 0, :])) <= 1e-15
    assert blk.force[k, 1] >= 0.97 * f_static
    assert blk.force[k, 1] <= 1.03 * f_static
    peak = float(blk.force[: k + 1, 1].max())
    assert peak > f_kinetic  # static above kinetic
    assert f_static / f_kinetic == pytest.approx(fr.static_ratio, rel=1e-9)


def test_support_friction_is_known_before_the_first_step() -> None:
    fr = FrictionParams()
    _, ak = make_world(friction=fr).support_friction()
    np.testing.assert_allclose(ak, kinetic_magnitudes(fr), rtol=1e-12)


# -- 10. contact ageing -----------------------------------------------------------------


def first_breakaway(world: PushingWorld, speed: float) -> tuple[float, int]:
    """Load at constant stage speed from touching; (peak force, index of first slip)."""
    blk = world.step(line((0.0, -H), (0.0, -H + 5e-6), speed))
    assert blk.slipping.any()
    k = int(np.argmax(blk.slipping))
    return float(blk.force[: k + 1, 1].max()), k


def test_contact_ageing_raises_the_breakaway_peak() -> None:
    fr = FrictionParams()
    f_kinetic = breakaway_force(SUPPORTS.points, kinetic_magnitudes(fr), (0.0, -H), (0, 1))
    speed = 0.02e-3  # slow loading: the peak is resolved to ~0.1 %

    def ratio(age: float) -> float:
        return fr.static_ratio + fr.ageing * math.log1p(age / fr.ageing_time_s)

    peaks, predicted = [], []
    for dwell in (0.0, 30.0):
        peak, k = first_breakaway(make_world(friction=fr, rest=dwell), speed)
        age = dwell + (k + 1) * DT  # it keeps ageing while the force builds up
        peaks.append(peak)
        predicted.append(ratio(age) * f_kinetic)
        assert peak == pytest.approx(predicted[-1], rel=0.05)
    assert peaks[1] / peaks[0] == pytest.approx(predicted[1] / predicted[0], rel=0.05)
    assert peaks[1] > 1.3 * peaks[0]


# -- 11. stick-slip emerges from a steady push -----------------------------------------


def test_stick_slip_emerges_from_a_steady_push() -> None:
    world = make_world()
    base = line((0.0, -H - 1e-9), (0.0, -H + 100e-6))
    blk = world.step(base)
    # the tip may lose the part for a moment when it jumps ahead in a slip
    assert blk.contact[0] == 1 and blk.contact[-1] == 1 and blk.contact.mean() > 0.9
    f = blk.force[:, 1]
    start = int(np.argmax(blk.slipping))  # after the first break-away
    slip = blk.slipping[start:]
    assert onsets(slip) >= 20
    assert 0.05 < 1.0 - slip.mean() < 0.95
    df = np.diff(f[start:])
    rising, falling = df[df > 0], df[df < 0]
    # force builds at the stage speed times the cantilever stiffness while stuck and
    # drops fast in a slip: a saw-tooth with nothing periodic in the inputs
    assert np.abs(falling).mean() > 2.0 * rising.mean()
    assert rising.max() <= KY * float(np.diff(base[:, 1]).max()) * (1 + 1e-6)
    # the part advances with the stage on average
    assert blk.poses[-1, 0, 1] == pytest.approx(100e-6, abs=5e-6)


# -- 12. contact loss -------------------------------------------------------------------


@pytest.mark.parametrize("speed", [0.05e-3, 0.2e-3, 1e-3])
def test_off_centre_rotation_is_rate_independent(speed: float) -> None:
    # With stick-slip minimised (no static excess, no ageing) the part slides steadily and
    # turns as the quasi-static model says, at any pushing speed: the slip damper acts
    # only on the part's motion relative to the pusher, and the contact forces are taken
    # at one instant.
    offset, travel = 100e-6, 100e-6
    friction = FrictionParams(static_ratio=1.0, ageing=0.0)
    world = make_world(friction=friction, rest=0.0, start=(offset, -H - 1e-9))
    blk = world.step(line((offset, -H - 1e-9), (offset, -H - 1e-9 + travel), speed))
    k0 = int(np.argmax(blk.contact > 0))
    assert np.all(blk.contact[k0:] > 0)
    pushed = travel - k0 * speed * DT - blk.force[-1, 1] / KY  # less the cantilever's bend
    edge = edge_facing(SQUARE, (0.0, 0.0, 0.0), (0.0, -1.0))
    _, poses = push_path(
        SUPPORTS.points,
        kinetic_magnitudes(friction),
        SQUARE,
        edge,
        offset,
        (0.0, speed),
        PusherParams().tip_friction,
        pushed / speed,
        steps=2000,
    )
    expected = poses[-1, 2]
    assert abs(expected) > math.radians(10)
    assert blk.poses[-1, 0, 2] == pytest.approx(expected, rel=0.01)


def test_retracting_loses_contact() -> None:
    world = make_world()
    push = world.step(line((0.0, -H - 1e-9), (0.0, -H + 50e-6)))
    assert push.contact[-1] == 1 and push.force[-1, 1] > 0
    back = world.step(line((0.0, -H + 50e-6), (0.0, -H - 50e-6)))
    k = int(np.argmax(back.contact == 0))
    assert k > 0
    assert np.all(back.contact[k:] == 0)
    assert np.all(back.force[k:] == 0.0)
    assert np.all(back.force[:k, 1] > 0)
    # nothing pushes any more: the part stays where it came to rest
    assert np.all(back.poses[k + 50 :, 0] == back.poses[-1, 0])


def test_frictionless_tip_slides_off_the_corner() -> None:
    alpha = math.radians(60)
    world = make_world(start=(100e-6, -H - 50e-6), pusher=PusherParams(tip_friction=0.0))
    base = line(
        (100e-6, -H - 50e-6),
        (100e-6 + 400e-6 * math.sin(alpha), -H - 50e-6 + 400e-6 * math.cos(alpha)),
    )
    blk = world.step(base)
    touching = np.nonzero(blk.contact)[0]
    assert len(touching) > 100
    last = int(touching[-1])
    assert last < len(base) - 1
    assert np.all(blk.contact[last + 1 :] == 0)
    assert np.all(blk.force[last + 1 :] == 0.0)
    # the tip left over the corner (x = +H in the part), not by pulling away
    tip_in_part = to_body(base[last : last + 2], blk.poses[last, 0])
    assert tip_in_part[0, 0] > 0.99 * H
    assert tip_in_part[1, 0] > H
    # without tip friction the force on the part is normal to the pushed edge
    theta = blk.poses[touching, 0, 2]
    f = blk.contact_force[touching]
    ft = f[:, 0] * np.cos(theta) + f[:, 1] * np.sin(theta)
    fn = -f[:, 0] * np.sin(theta) + f[:, 1] * np.cos(theta)
    assert np.all(fn > 0)
    assert np.all(np.abs(ft) <= 1e-9 * fn.max())


@pytest.mark.parametrize("mu_c", [0.5, 1.0])
def test_tip_force_stays_in_its_friction_cone(mu_c: float) -> None:
    # Pushing nearly along the edge: the tip sticks while the part can follow inside the
    # cone and slides along the edge when the force reaches the cone's edge.
    alpha = math.radians(75)
    pusher = PusherParams(tip_friction=mu_c)
    world = make_world(pusher=pusher, start=(0.0, -H - 1e-6))
    base = line((0.0, -H - 1e-6), (300e-6 * math.sin(alpha), -H - 1e-6 + 300e-6 * math.cos(alpha)))
    blk = world.step(base)
    on = blk.contact > 0
    theta = blk.poses[:, 0, 2]
    # the cone holds for the force the tip puts on the part (spring and slip damper)
    fc = blk.contact_force
    ft = fc[:, 0] * np.cos(theta) + fc[:, 1] * np.sin(theta)
    fn = -fc[:, 0] * np.sin(theta) + fc[:, 1] * np.cos(theta)
    assert np.all(fn[on] >= 0)
    loaded = on & (fn > 1e-9)
    ratio = np.zeros(len(fc))
    ratio[loaded] = np.abs(ft[loaded]) / fn[loaded]
    assert ratio.max() <= mu_c * (1 + 1e-9)
    assert ratio.max() >= mu_c * (1 - 1e-6)  # and the tip did slide along the edge
    # where the tip touches the part, in the part's frame: base minus spring deflection
    f = blk.force
    k = np.array([pusher.lateral_stiffness, pusher.axial_stiffness])
    tip = base - f / k
    rel = tip - blk.poses[:, 0, :2]
    along = rel[:, 0] * np.cos(theta) + rel[:, 1] * np.sin(theta)
    both = loaded[1:] & loaded[:-1]
    step = np.abs(np.diff(along))
    moved = step > 1e-15  # rounding of the tip position is some 1e-20 m
    on_edge = ratio[1:] >= mu_c * (1 - 1e-6)
    # the tip slides along the edge in this push (pushing 75 deg off the normal) ...
    assert step[both].sum() > 1e-6
    # ... and the force sits on the cone's edge only where the tip has just slid: a
    # sticking tip is strictly inside. (Within a sample, the part's own slip moves the
    # force back inside the cone after the tip slid, so the converse holds only at the
    # resolution of the slip sub-steps.)
    assert np.any(both & on_edge)
    assert not np.any(both & on_edge & ~moved)


# -- 13. a fixed wall stops the part ----------------------------------------------------


def push_until_obstacle(
    world: PushingWorld, y0: float, limit: float
) -> tuple[list[PushBlock], Array]:
    blocks, bases = [], []
    y = y0
    while y < limit:
        base = line((0.0, y), (0.0, y + 2e-6))
        blocks.append(world.step(base))
        bases.append(base)
        y = float(base[-1, 1])
        if blocks[-1].obstacle.any():
            break
    return blocks, np.concatenate(bases)


def test_fixed_wall_stops_the_part() -> None:
    wall_y = 300e-6
    world = make_world(walls=(WallParams((0.0, wall_y), (0.0, -1.0)),))
    blocks, base = push_until_obstacle(world, -H - 1e-9, 200e-6)
    assert blocks[-1].obstacle.any()
    y_stage = float(base[-1, 1])
    blocks.append(world.step(line((0.0, y_stage), (0.0, y_stage + 4e-6))))
    base = np.concatenate([base, line((0.0, y_stage), (0.0, y_stage + 4e-6))])
    force = np.concatenate([b.force[:, 1] for b in blocks])
    poses = np.concatenate([b.poses[:, 0] for b in blocks])
    obstacle = np.concatenate([b.obstacle for b in blocks])
    k = int(np.argmax(obstacle))
    assert np.all(obstacle[k:] == 1)
    # the part reached the wall (its front met y = wall) ...
    front = np.array([to_world(SQUARE, p)[:, 1].max() for p in poses])
    assert front[k] == pytest.approx(wall_y, abs=1e-6)
    # ... and stays there, pressed only into the wall's compliance
    assert np.max(np.abs(poses[k:, 1] - poses[k, 1])) < 1e-6
    assert front.max() - wall_y < 1e-6
    # free pushing level: after the first break-away, before the wall
    free = float(force[np.searchsorted(base[:, 1], -H + 20e-6) : k].mean())
    j = int(np.searchsorted(base[:, 1], base[k, 1] + 2e-6))
    assert force[j] > 5.0 * free


# -- 14. a movable reference part -------------------------------------------------------

# paper 001 sec. 4.3: R was a silicon hexagon of 530 um side; also an identical block
HEXAGON = 530e-6 * np.array([[math.cos(a), math.sin(a)] for a in np.arange(6) * math.pi / 3])
REFERENCES = {"hexagon": (HEXAGON, 530e-6 * math.sin(math.pi / 3)), "square": (SQUARE, H)}
GAP = 100e-6


def work_and_dissipation_bound(
    base: Array, blk: PushBlock, k: int, parts: list[tuple[Supports, float]]
) -> tuple[float, float]:
    """Stage work on the pusher from sample k on, and a lower bound of the friction loss.

    Friction on a part dissipates D = sum a_i |v_i| >= a_total |v_COF| (the velocity is
    affine in position), so over a path the loss is at least a_total times the
    distance between the end positions of its centre of friction. Spring and kinetic
    energy are negligible against it here.
    """
    work = float(np.sum(blk.force[k + 1 :, 1] * np.diff(base[k:, 1])))
    bound = 0.0
    for b, (sup, a_total) in enumerate(parts):
        cof = center_of_friction(sup.points, sup.shares)
        moved = to_world(cof, blk.poses[-1, b]) - to_world(cof, blk.poses[k, b])
        bound += a_total * float(np.linalg.norm(moved))
    return work, bound


@pytest.mark.parametrize(("reference", "seed"), [("hexagon", 3), ("hexagon", 11), ("square", 11)])
def test_pushing_into_a_movable_part_displaces_it(reference: str, seed: int) -> None:
    fr = FrictionParams()
    vertices, half_depth = REFERENCES[reference]
    r0 = H + GAP + half_depth
    sup_r = make_supports(vertices, seed=seed)
    bodies = (
        BodyParams(SQUARE, SUPPORTS, WEIGHT, friction=fr),
        BodyParams(vertices, sup_r, WEIGHT, pose=(0.0, r0, 0.0), friction=fr),
    )
    world = make_world(bodies=bodies)
    base = line((0.0, -H - 1e-9), (0.0, -H + 250e-6))
    blk = world.step(base)
    k = int(np.argmax(blk.obstacle))
    assert blk.obstacle[k] == 1
    w_pose, r_pose = blk.poses[:, 0], blk.poses[:, 1]
    # the gap closes first; R is untouched until then
    assert w_pose[k, 1] == pytest.approx(GAP, abs=3e-6)
    assert np.all(r_pose[:k] == [0.0, r0, 0.0])
    # then W carries R along: rigid parts do not pass through each other
    w_travel = w_pose[-1, 1] - w_pose[k, 1]
    r_travel = r_pose[-1, 1] - r0
    assert w_travel > 100e-6
    assert r_travel == pytest.approx(w_travel, abs=5e-6)
    # the stage's work covers the friction of both parts
    a_w = float(kinetic_magnitudes(fr).sum())
    a_r = fr.kinetic * (WEIGHT + fr.adhesion_N)
    work, bound = work_and_dissipation_bound(base, blk, k, [(SUPPORTS, a_w), (sup_r, a_r)])
    assert work >= 0.97 * bound
    # and the pusher force rises to about W's plus R's friction
    force = blk.force[:, 1]
    free = float(force[np.searchsorted(base[:, 1], -H + 20e-6) : k].mean())
    j = int(np.searchsorted(base[:, 1], base[k, 1] + 20e-6))
    both = float(force[j:].mean())
    assert 0.9 * (a_w + a_r) < both < 1.5 * (a_w + a_r)
    assert both > 1.6 * free


def test_free_push_work_covers_friction() -> None:
    fr = FrictionParams()
    world = make_world(friction=fr)
    base = line((0.0, -H - 1e-9), (0.0, -H + 150e-6))
    blk = world.step(base)
    a_w = float(kinetic_magnitudes(fr).sum())
    work, bound = work_and_dissipation_bound(base, blk, 0, [(SUPPORTS, a_w)])
    assert bound > 0.9 * a_w * 150e-6
    assert work >= bound


# -- 15. determinism ---------------------------------------------------------------------


FIELDS = FieldParams()  # the default, random, drifting field with jumps


def field_world(seed: int) -> PushingWorld:
    return make_world(field=FIELDS, seed=seed, start=(0.0, -H - 2e-6))


def concat(blocks: list[PushBlock]) -> dict[str, np.ndarray]:
    keys = ("force", "poses", "contact", "obstacle", "slipping")
    return {k: np.concatenate([getattr(b, k) for b in blocks]) for k in keys}


DET_BASE = line((0.0, -H - 2e-6), (0.0, -H + 58e-6))[:3000]


def assert_identical(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_same_seed_same_samples() -> None:
    a = concat([field_world(3).step(DET_BASE)])
    b = concat([field_world(3).step(DET_BASE)])
    assert_identical(a, b)
    assert onsets(a["slipping"]) >= 5  # the run does exercise stick-slip
    c = concat([field_world(4).step(DET_BASE)])
    assert not np.array_equal(a["force"], c["force"])


@pytest.mark.parametrize("seed", [0, 1])
def test_block_partition_does_not_matter(seed: int) -> None:
    whole = concat([field_world(seed).step(DET_BASE)])
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, len(DET_BASE)), size=25, replace=False))
    world = field_world(seed)
    parts = concat([world.step(chunk) for chunk in np.split(DET_BASE, cuts)])
    assert_identical(whole, parts)


# -- bad inputs -------------------------------------------------------------------------


def test_bad_world_inputs_raise() -> None:
    l_shape = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float) * 1e-4
    with pytest.raises(MechanicsError):
        BodyParams(l_shape, SUPPORTS, WEIGHT)
    with pytest.raises(MechanicsError):
        BodyParams(SQUARE, SUPPORTS, 0.0)
    with pytest.raises(MechanicsError):
        PushingWorld(WorldParams(bodies=()), np.random.default_rng(0))
    bodies = (
        BodyParams(SQUARE, SUPPORTS, WEIGHT, friction=FrictionParams(ageing_time_s=1e-3)),
        BodyParams(
            SQUARE,
            SUPPORTS,
            WEIGHT,
            pose=(0.0, 1e-3, 0.0),
            friction=FrictionParams(ageing_time_s=2e-3),
        ),
    )
    with pytest.raises(MechanicsError):
        make_world(bodies=bodies)


def _field(world: PushingWorld, p: Array) -> float:
    """The substrate's friction field at world point ``p`` (its modes at t = 0)."""
    return float(np.sum(world.famp * np.cos(world.fk @ p + world.fphi)))


def test_turning_the_substrate_turns_what_rests_on_it_and_its_friction() -> None:
    wall = WallParams(point=(0.0, 2 * H), normal=(0.0, -1.0))
    world = make_world(field=FieldParams(), walls=(wall,), start=(0.0, -3 * H), seed=4)
    world.step(line((0.0, -3 * H), (0.0, -2 * H)))  # the tip stays clear of the part
    axis = np.array([100e-6, -50e-6])
    delta = math.radians(12.0)
    c, s = math.cos(delta), math.sin(delta)
    rot = np.array([[c, -s], [s, c]])
    substrate = [np.array([30e-6, 40e-6]), np.array([-200e-6, 150e-6])]
    before = [_field(world, p) for p in substrate]
    pose = world.poses()[0]
    world.rotate_substrate(delta, tuple(axis))
    after = [_field(world, rot @ (p - axis) + axis) for p in substrate]
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-12)
    turned = world.poses()[0]
    np.testing.assert_allclose(turned[:2], rot @ (pose[:2] - axis) + axis, atol=1e-15)
    assert turned[2] == pytest.approx(pose[2] + delta)
    np.testing.assert_allclose(world.walls[0, 2:4], rot @ np.array([0.0, -1.0]), atol=1e-15)


def test_the_substrate_does_not_turn_under_a_touching_tip() -> None:
    world = make_world()
    world.step(line((0.0, -H - 1e-9), (0.0, -H + 2e-6)))
    with pytest.raises(MechanicsError, match="touches a part"):
        world.rotate_substrate(0.01, (0.0, 0.0))
