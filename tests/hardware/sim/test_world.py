"""The simulated world built from a profile and a scene: support sets per run."""

from __future__ import annotations

import numpy as np

from micropush.hardware.sim.world import support_seed, world_params
from micropush.loader import resolve_profile
from micropush.spec import ExperimentSpec

PART = {"shape": {"rectangle": {"width": "500 um", "height": "500 um"}}}
REFERENCE = {
    "kind": "part",
    "name": "reference",
    "shape": {"regular": {"sides": 6, "side": "530 um"}},
    "pose": {"x": "0 um", "y": "800 um", "theta": "0 deg"},
    "weight": "6.3 uN",
}


def _supports(scene: dict[str, object], seed: int) -> list[np.ndarray]:
    e = ExperimentSpec.model_validate(
        {"name": "e", "workpiece": PART, "scene": scene, "run": {"use": "find"}}
    )
    params = world_params(resolve_profile("simulated"), e, seed)
    return [b.supports.points for b in params.bodies]


def test_without_a_seed_each_run_draws_its_own_support_sets() -> None:
    scene = {"objects": [REFERENCE]}
    a, b, a_again = _supports(scene, 1), _supports(scene, 2), _supports(scene, 1)
    assert not np.allclose(a[0], b[0])
    assert not np.allclose(a[1], b[1])
    assert not np.allclose(a[0][: len(a[1])], a[1][: len(a[0])])  # each body its own
    for x, y in zip(a, a_again, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_seed_in_the_scene_fixes_the_support_set() -> None:
    scene = {"supports": {"seed": 7}, "objects": [{**REFERENCE, "supports": {"seed": 11}}]}
    a, b = _supports(scene, 1), _supports(scene, 2)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert support_seed(7, 123, 0) == 7
    assert support_seed(None, 123, 0) != support_seed(None, 123, 1)
