"""Whole runs on the simulated rig against the quasi-static model: the stages' dynamics
and the slip damper do not make the result depend on the push speed, and oblique pushes
(the pushing paper's Table 1) keep the part."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.mechanics.geometry import edge_facing, to_body
from micropush.mechanics.quasistatic import push_path
from micropush.mechanics.supports import make_supports
from micropush.record import read_truth
from micropush.runtime import run_experiment

ROOT = REPO.root
PUSH_ONCE = ROOT / "experiments" / "push_once.yaml"
OBLIQUE = ROOT / "tests" / "fixtures" / "oblique_push.yaml"


def orienting_push(
    path: Path,
    *,
    theta0_deg: float,
    offset: float,
    alpha_deg: float,
    dy: float,
    speed: float = 0.2e-3,
    quasi_static: bool = False,
) -> Any:
    """An experiment that approaches the near edge at ``offset`` (m) and pushes along
    ``alpha`` until the pusher has moved ``dy`` (m) along +y."""
    e = load_experiment(path).model_copy(deep=True)
    theta0 = math.radians(theta0_deg)
    e.workpiece.nominal_pose.theta = theta0
    e.scene.pose.theta = theta0
    e.goal = None
    if quasi_static:  # a uniform substrate, no static excess or ageing: no stick-slip
        e.scene.field.variation = e.scene.field.roughness = e.scene.field.jump_rate = 0.0
        e.scene.friction.static_ratio, e.scene.friction.ageing = 1.0, 0.0
    states = e.run.states
    states["approach"].action.offset = offset
    alpha = math.radians(alpha_deg)
    push = states["push"].action
    push.alpha, push.distance, push.speed = alpha, dy / math.cos(alpha), speed
    return e


def quasi_static_theta(e: Any, truth: dict[str, np.ndarray], speed: float, alpha: float) -> float:
    """The final angle (rad) push_path predicts for the tip's path while it touched."""
    contact = truth["contact"] > 0
    k0, k1 = int(np.argmax(contact)), int(np.flatnonzero(contact)[-1])
    base, pose = truth["stage_actual"], truth["pose_workpiece"]
    # where the tip truly touched the edge (the x stage's backlash shifts it): the
    # contact point's coordinate along the near edge, in the part's frame
    offset = float(to_body(base[k0][None, :], pose[k0])[0, 0])
    travel = float(np.hypot(*(base[k1] - base[k0]))) - truth["force_true"][k1] / 8.0
    sc = e.scene
    v = e.workpiece.shape.vertices()
    sup = make_supports(
        v,
        model=sc.supports.model,
        count=sc.supports.count,
        concentration=sc.supports.concentration,
        seed=sc.supports.seed,
    )
    a = sc.friction.kinetic * sup.shares * (e.workpiece.weight + sc.friction.adhesion)
    edge = edge_facing(v, tuple(pose[0]), (0.0, -1.0))
    vp = speed * np.array([math.sin(alpha), math.cos(alpha)])
    _, poses = push_path(
        sup.points, a, v, edge, offset, vp, 0.25, travel / speed, steps=3000, pose0=tuple(pose[0])
    )
    return float(poses[-1, 2])


@pytest.mark.parametrize("speed", [0.05e-3, 0.2e-3, 1e-3])
def test_an_off_centre_push_turns_the_part_as_push_path_does_at_any_speed(
    tmp_path: Path, speed: float
) -> None:
    e = orienting_push(
        PUSH_ONCE,
        theta0_deg=0.0,
        offset=100e-6,
        alpha_deg=0.0,
        dy=100e-6,
        speed=speed,
        quasi_static=True,
    )
    e.run.states["push"].action.until = []
    result = run_experiment(e, resolve_profile("simulated"), resolve_macro, out_dir=tmp_path / "r")
    assert result.summary.status == "succeeded", result.summary.reason
    truth = read_truth(result.run_dir)
    theta = float(truth["pose_workpiece"][np.flatnonzero(truth["contact"] > 0)[-1], 2])
    expected = quasi_static_theta(e, truth, speed, 0.0)
    assert abs(expected) > math.radians(10)
    assert theta == pytest.approx(expected, rel=0.01)


def test_an_oblique_push_follows_the_quasi_static_model(tmp_path: Path) -> None:
    e = orienting_push(
        OBLIQUE, theta0_deg=-30.0, offset=200e-6, alpha_deg=30.0, dy=100e-6, quasi_static=True
    )
    result = run_experiment(e, resolve_profile("simulated"), resolve_macro, out_dir=tmp_path / "r")
    assert result.summary.status == "succeeded", result.summary.reason
    truth = read_truth(result.run_dir)
    theta = float(truth["pose_workpiece"][np.flatnonzero(truth["contact"] > 0)[-1], 2])
    expected = quasi_static_theta(e, truth, 0.2e-3, math.radians(30.0))
    assert theta == pytest.approx(expected, abs=math.radians(0.5))


@pytest.mark.parametrize("alpha_deg", [30.0, 45.0])
@pytest.mark.parametrize("theta0_deg", [-30.0, 30.0])
def test_oblique_pushes_keep_the_part_and_turn_it(
    tmp_path: Path, alpha_deg: float, theta0_deg: float
) -> None:
    # side pushes at |d| = 0.2 mm towards theta = 0; loss of the object fails the run
    side = -1.0 if theta0_deg > 0 else 1.0
    for seed in range(3):
        e = orienting_push(
            OBLIQUE,
            theta0_deg=theta0_deg,
            offset=side * 200e-6,
            alpha_deg=side * alpha_deg,
            dy=100e-6,
        )
        out = tmp_path / f"s{seed}"
        result = run_experiment(
            e, resolve_profile("simulated"), resolve_macro, seed=seed, out_dir=out
        )
        assert result.summary.status == "succeeded", result.summary.reason
        assert "loss_of_object" not in result.summary.events
        final = result.summary.final_pose_true
        assert final is not None and abs(final.theta_deg) < abs(theta0_deg) - 15.0
