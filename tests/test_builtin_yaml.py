"""Every built-in YAML file loads and validates; the built-ins resolve by name."""

from __future__ import annotations

from pathlib import Path

import pytest
from repo_paths import REPO

from micropush.loader import load_any, load_profile
from micropush.resources import builtin_dir, builtin_file, builtin_names
from micropush.spec import ExperimentSpec, MacroSpec, ProfileSpec, SimulatedProfileSpec
from micropush.spec.detectors import default_detectors

ROOT = REPO.root
FOLDERS = {"experiments": ExperimentSpec, "macros": MacroSpec, "hardware_profiles": ProfileSpec}
FILES = sorted(p for folder in FOLDERS for p in (ROOT / folder).glob("*.yaml"))


def test_there_are_builtin_files() -> None:
    assert {p.parent.name for p in FILES} == set(FOLDERS)


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_builtin_file_validates(path: Path) -> None:
    kind, spec = load_any(path)
    assert isinstance(spec, FOLDERS[path.parent.name])
    assert spec.name == path.stem, "a built-in file is named after its 'name:'"
    assert kind in ("experiment", "macro", "profile")


@pytest.mark.parametrize("folder", sorted(FOLDERS))
def test_builtin_names_match_the_repository(folder: str) -> None:
    assert builtin_names(folder) == sorted(p.stem for p in (ROOT / folder).glob("*.yaml"))  # type: ignore[arg-type]
    assert builtin_dir(folder).is_dir()  # type: ignore[arg-type]


def test_builtin_file_refuses_paths() -> None:
    assert builtin_file("macros", "approach_push_retract") is not None
    assert builtin_file("macros", "../experiments/push_once") is None
    assert builtin_file("macros", "nosuch") is None


def test_simulated_profile_writes_out_every_default_but_the_detectors() -> None:
    loaded = load_profile(ROOT / "hardware_profiles" / "simulated.yaml")
    defaults = SimulatedProfileSpec(
        name=loaded.name, kind="simulated", description=loaded.description
    )
    assert loaded == defaults
    text = (ROOT / "hardware_profiles" / "simulated.yaml").read_text()
    for key in SimulatedProfileSpec.model_fields:
        if key in ("detectors", "faults"):
            # the detectors' settings live once, in the spec's defaults; no faults played
            assert f"\n{key}:" not in text, key
            continue
        assert f"\n{key}:" in text or text.startswith(f"{key}:"), key
    assert loaded.detectors == default_detectors()


def test_push_once_scene_is_the_default_scene() -> None:
    spec = load_any(ROOT / "experiments" / "push_once.yaml")[1]
    assert isinstance(spec, ExperimentSpec)
    # the defaults written out, but for the support set it fixes (seed 7) where the
    # default draws one from the run's seed
    default = type(spec.scene)()
    assert spec.scene.supports.seed == 7 and default.supports.seed is None
    fixed = default.model_copy(update={"supports": spec.scene.supports})
    assert spec.scene == fixed
    assert spec.scene.supports.model_copy(update={"seed": None}) == default.supports
    assert spec.goal is not None and spec.goal.y == pytest.approx(300e-6)
