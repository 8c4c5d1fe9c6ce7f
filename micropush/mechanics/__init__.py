"""Pure mechanics of planar pushing: geometry, supports, quasi-static sliding, the world.

Frames (see the README's figure): the world frame O lies on the substrate, the nominal
pushing direction is +y; an object frame sits at each part's centre of mass; a pose
``(x, y, theta)`` is in metres and radians, theta counter-clockwise from world x (the
angle of the part's first edge). Twists ``(vx, vy, omega)`` and wrenches
``(Fx, Fy, tau)`` are taken at the centre of mass. Everything is SI.
"""

from micropush.mechanics.geometry import (
    EDGE_DIRECTIONS,
    as_ccw_about_centroid,
    edge_facing,
    edge_point,
    fit_edge,
    inside_friction_cone,
    is_convex,
    outward_normals,
    point_in_convex,
    polygon_area,
    polygon_centroid,
    pose_from_edge,
    push_angle,
    rotation,
    to_body,
    to_world,
)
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
from micropush.mechanics.quasistatic import (
    Motion,
    PushMotion,
    breakaway_force,
    center_of_friction,
    center_of_rotation,
    dissipation,
    friction_wrench,
    motion_by_force_balance,
    motion_for_wrench,
    point_force_wrench,
    push_motion,
    push_path,
    support_velocities,
)
from micropush.mechanics.supports import Supports, make_supports

__all__ = [
    "EDGE_DIRECTIONS",
    "BodyParams",
    "FieldParams",
    "FrictionParams",
    "Motion",
    "PushBlock",
    "PushMotion",
    "PusherParams",
    "PushingWorld",
    "Supports",
    "WallParams",
    "WorldParams",
    "as_ccw_about_centroid",
    "breakaway_force",
    "center_of_friction",
    "center_of_rotation",
    "dissipation",
    "edge_facing",
    "edge_point",
    "fit_edge",
    "friction_wrench",
    "inside_friction_cone",
    "is_convex",
    "make_supports",
    "motion_by_force_balance",
    "motion_for_wrench",
    "outward_normals",
    "point_force_wrench",
    "point_in_convex",
    "polygon_area",
    "polygon_centroid",
    "pose_from_edge",
    "push_angle",
    "push_motion",
    "push_path",
    "rotation",
    "support_velocities",
    "to_body",
    "to_world",
]
