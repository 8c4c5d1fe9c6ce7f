"""What an experiment needs of a rig, found from its machine, its goal and its settings.

Every action needs the capabilities it uses (a tare the force sensor; approaches and
moves the stage, and the force sensor for their guards), nested macros what their
actions need, and a goal a camera (success is decided on the rig's pose estimate). The
runtime and the loader compare this with a profile's capabilities before anything moves,
and an experiment's ``settings:`` with the ranges the profile allows.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from micropush.mechanics.geometry import (
    EDGE_DIRECTIONS,
    edge_facing,
    inside_friction_cone,
    push_angle,
)
from micropush.spec.messages import Path

__all__ = [
    "ACTION_NEEDS",
    "actions",
    "capability_problems",
    "cone_problems",
    "press_problems",
    "required_capabilities",
    "run_problems",
    "settings_problems",
    "start_problems",
]

#: The capabilities each action kind uses.
ACTION_NEEDS: dict[str, tuple[str, ...]] = {
    "tare": ("force",),
    "wait": (),
    "move_to": ("stage", "force"),
    "approach": ("stage", "force"),
    "move": ("stage", "force"),
    "push": ("stage", "force"),
    "set": (),
    "probe": ("stage", "force"),
    "estimate": (),
    "rotate": ("rotation",),
    "stream": ("stage", "force", "streaming"),
}


def actions(
    experiment: Any, resolve_macro: Callable[[str], Any]
) -> list[tuple[Path, str, Any, set[str]]]:
    """Every action of the experiment's composed machine (its macros bound by their
    ``with:`` values): where in the experiment (a data path) it comes from, a name for
    it, the action spec (at the variables' initial values) and which of its fields a
    variable fills in when it runs."""
    found: list[tuple[Path, str, Any, set[str]]] = []
    machine = experiment.top_machine(resolve_macro)
    if experiment.machine() is None:
        via = f"macro {experiment.run.use!r}"
        _machine(machine, ("run", "use"), resolve_macro, found, via, depth=0)
    else:
        _machine(machine, ("run",), resolve_macro, found, "", depth=0)
    return found


def required_capabilities(
    experiment: Any, resolve_macro: Callable[[str], Any]
) -> dict[str, tuple[Path, str]]:
    """Each capability the experiment needs: where in the experiment (a data path) it is
    first needed, and by what."""
    found: dict[str, tuple[Path, str]] = {}
    for where, what, action, _ in actions(experiment, resolve_macro):
        needs = ACTION_NEEDS.get(action.kind, ())
        if action.kind == "estimate" and action.source == "camera":
            needs = ("camera",)
        for cap in needs:
            found.setdefault(cap, (where, what))
    if experiment.goal is not None:
        found.setdefault("camera", (("goal",), "the goal (judged on the camera's pose estimate)"))
    return found


def capability_problems(
    experiment: Any, profile: Any, resolve_macro: Callable[[str], Any]
) -> list[tuple[Path, str]]:
    """Each capability the experiment needs that the profile's rig lacks, as (data path
    where the experiment first needs it, what is wrong)."""
    has = profile.capabilities()
    return [
        (
            path,
            f"{what} needs the {cap!r} capability; profile {profile.name!r} ({profile.kind}) "
            f"has only: {', '.join(sorted(has))}",
        )
        for cap, (path, what) in required_capabilities(experiment, resolve_macro).items()
        if cap not in has
    ]


def run_problems(
    experiment: Any, profile: Any, resolve_macro: Callable[[str], Any]
) -> list[tuple[Path, str]]:
    """Everything that keeps ``experiment`` from running on ``profile``, found before
    anything moves, as (data path, what is wrong): a capability the rig lacks, a setting
    the profile does not allow, a simulated tip's start its stages cannot reach, a push
    outside its friction cone, a press at or above the force limit. The loader and the
    runtime both ask this."""
    return [
        *capability_problems(experiment, profile, resolve_macro),
        *settings_problems(experiment, profile),
        *start_problems(experiment, profile),
        *cone_problems(experiment, profile, resolve_macro),
        *press_problems(experiment, profile, resolve_macro),
    ]


def _machine(
    machine: Any,
    at: Path,
    resolve_macro: Callable[[str], Any],
    found: list[tuple[Path, str, Any, set[str]]],
    via: str,
    depth: int,
) -> None:
    if depth > 32:
        return
    for name, state in machine.states.items():
        where: Path = at if via else (*at, "states", name)
        if state.use is not None:
            inner = resolve_macro(state.use).bind(dict(state.with_))
            _machine(
                inner,
                (*where, "use") if not via else where,
                resolve_macro,
                found,
                via or f"macro {state.use!r}",
                depth + 1,
            )
            continue
        kind = state.action.kind
        what = f"{via}: state {name!r} ({kind})" if via else f"state {name!r} ({kind})"
        computed = machine.computed_fields(name)
        found.append((where, what, state.action, computed))


def cone_problems(
    experiment: Any, profile: Any, resolve_macro: Callable[[str], Any]
) -> list[tuple[Path, str]]:
    """Each push (``inside_cone``) whose constant alpha lies outside the friction cone
    of its edge on the nominal part, with the experiment's tip friction (its
    ``settings``, else the profile's); none where neither states one. An alpha a variable
    gives is the macro's to check when it runs."""
    mu = experiment.settings.tip_friction
    if mu is None:
        mu = profile.tip_friction()
    if mu is None:
        return []
    wp = experiment.workpiece
    vertices = wp.shape.vertices()
    pose = np.array([wp.nominal_pose.x, wp.nominal_pose.y, wp.nominal_pose.theta])
    out: list[tuple[Path, str]] = []
    for where, what, action, computed in actions(experiment, resolve_macro):
        if action.kind != "push" or not action.inside_cone or "alpha" in computed:
            continue
        edge = edge_facing(vertices, pose, EDGE_DIRECTIONS[action.edge])
        head_on = push_angle(vertices, pose, edge)
        if inside_friction_cone(action.alpha, head_on, mu):
            continue
        lo, hi = math.degrees(head_on - math.atan(mu)), math.degrees(head_on + math.atan(mu))
        own = len(where) >= 2 and where[-2] == "states"
        path = (*where, "action", "alpha") if own else where
        out.append(
            (
                path,
                f"{what}: alpha {math.degrees(action.alpha):g} deg is outside the friction "
                f"cone of the {action.edge} edge, {lo:.1f} to {hi:.1f} deg (tip friction "
                f"{mu:g}); the tip would slide along the edge (inside_cone: false allows it)",
            )
        )
    return out


def press_problems(
    experiment: Any, profile: Any, resolve_macro: Callable[[str], Any]
) -> list[tuple[Path, str]]:
    """Each move or push whose constant ``max_force`` is not below the run's force limit
    (the experiment's ``limits``, else the profile's): the supervisor would abort the run
    before the press ended."""
    limits = experiment.limits or profile.limits
    out: list[tuple[Path, str]] = []
    for where, what, action, computed in actions(experiment, resolve_macro):
        cap = getattr(action, "max_force", None)
        if cap is None or "max_force" in computed or cap < limits.force:
            continue
        own = len(where) >= 2 and where[-2] == "states"
        out.append(
            (
                (*where, "action", "max_force") if own else where,
                f"{what}: max_force {cap * 1e6:g} uN is not below the force limit "
                f"{limits.force * 1e6:g} uN; the supervisor would abort the run first",
            )
        )
    return out


def settings_problems(experiment: Any, profile: Any) -> list[tuple[Path, str]]:
    """Each of the experiment's ``settings`` that the profile does not allow, as (data
    path, what is wrong): one it takes none of, or a value outside its range."""
    allowed = profile.settable()
    out: list[tuple[Path, str]] = []
    for name, value in experiment.settings.given().items():
        if name not in allowed:
            takes = ", ".join(sorted(allowed)) or "none"
            out.append(
                (
                    ("settings", name),
                    f"profile {profile.name!r} ({profile.kind}) does not let an experiment "
                    f"set {name}; it allows: {takes}",
                )
            )
            continue
        lo, hi = allowed[name]
        if not lo <= value <= hi:
            out.append(
                (
                    ("settings", name),
                    f"expected {lo:g} to {hi:g} (profile {profile.name!r} allows that "
                    f"range), got {value:g}",
                )
            )
    return out


def start_problems(experiment: Any, profile: Any) -> list[tuple[Path, str]]:
    """The simulated tip's start (``scene.pusher_start``, m) where the profile's stages
    cannot reach, as (data path, what is wrong); nothing for a real rig's profile, whose
    tip starts wherever it is."""
    if getattr(profile, "kind", None) != "simulated":
        return []
    out: list[tuple[Path, str]] = []
    for i, (name, value) in enumerate(zip("xy", experiment.scene.pusher_start, strict=True)):
        lo, hi = getattr(profile.stages, name).travel
        if not lo <= value <= hi:
            out.append(
                (
                    ("scene", "pusher_start", i),
                    f"expected {lo * 1e6:g} to {hi * 1e6:g} um (the travel of stage axis "
                    f"{name} in profile {profile.name!r}), got {value * 1e6:g} um",
                )
            )
    return out
