"""The pushing world of a simulated rig, built from a profile and an experiment's scene.

The profile gives the devices' physics (cantilever, contacts), the experiment's scene the
simulation truth (the part's real pose, supports and friction, other objects and walls).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from micropush.mechanics.geometry import FloatArray
from micropush.mechanics.pushing import (
    BodyParams,
    FieldParams,
    FrictionParams,
    PusherParams,
    WallParams,
    WorldParams,
)
from micropush.mechanics.supports import Supports, make_supports


def support_seed(spec_seed: int | None, run_seed: int, body: int) -> int:
    """The seed of body ``body``'s support set: the scene's, else one drawn from the run's
    seed (its own stream per body, apart from the world's)."""
    if spec_seed is not None:
        return spec_seed
    state = np.random.SeedSequence([run_seed, 0x5B, body]).generate_state(1)
    return int(state[0])


def _supports(spec: Any, vertices: FloatArray, seed: int) -> Supports:
    pts = weights = None
    if spec.points:
        pts = [(p.x, p.y) for p in spec.points]
        weights = [p.weight for p in spec.points]
    return make_supports(
        vertices,
        model=spec.model,
        count=spec.count,
        concentration=spec.concentration,
        seed=seed,
        points=pts,
        weights=weights,
    )


def _friction(spec: Any) -> FrictionParams:
    return FrictionParams(
        kinetic=spec.kinetic,
        static_ratio=spec.static_ratio,
        ageing=spec.ageing,
        ageing_time_s=spec.ageing_time,
        adhesion_N=spec.adhesion,
    )


def _body(
    shape: Any,
    supports: Any,
    weight: float,
    pose: Any,
    friction: Any,
    rest: float,
    seed: int,
) -> BodyParams:
    v = shape.vertices()
    return BodyParams(
        vertices=v,
        supports=_supports(supports, v, seed),
        weight_N=weight,
        pose=(pose.x, pose.y, pose.theta),
        friction=_friction(friction),
        initial_rest_s=rest,
    )


def world_params(profile: Any, experiment: Any, seed: int) -> WorldParams:
    """Translate a profile and an experiment's scene into :class:`WorldParams`; ``seed``
    (the run's) draws the support sets the scene does not fix."""
    scene = experiment.scene
    wp = experiment.workpiece
    rest = scene.initial_dwell
    first = support_seed(scene.supports.seed, seed, 0)
    bodies = [_body(wp.shape, scene.supports, wp.weight, scene.pose, scene.friction, rest, first)]
    walls = []
    for i, obj in enumerate(scene.objects, start=1):
        if obj.kind == "wall":
            walls.append(
                WallParams(point=tuple(obj.point), normal=tuple(obj.normal), friction=obj.friction)
            )
        else:
            at = support_seed(obj.supports.seed, seed, i)
            bodies.append(
                _body(obj.shape, obj.supports, obj.weight, obj.pose, obj.friction, rest, at)
            )
    f = scene.field
    pu = profile.pusher
    return WorldParams(
        bodies=tuple(bodies),
        walls=tuple(walls),
        pusher=PusherParams(
            axial_stiffness=pu.stiffness,
            lateral_stiffness=pu.lateral_stiffness,
            tip_friction=pu.tip_friction,
            damping_ratio=pu.slip_damping,
        ),
        field=FieldParams(
            variation=f.variation,
            correlation_length_m=f.correlation_length,
            drift_time_s=f.drift_time,
            modes=f.modes,
            roughness_variation=f.roughness,
            roughness_length_m=f.roughness_length,
            jump_rate_Hz=f.jump_rate,
            jump_size=f.jump_size,
        ),
        dt_s=1.0 / profile.sample_rate,
        thickness_m=wp.thickness,
        object_stiffness=profile.contacts.object_stiffness,
        object_friction=profile.contacts.object_friction,
        pusher_start=tuple(scene.pusher_start),
    )


__all__ = ["support_seed", "world_params"]
