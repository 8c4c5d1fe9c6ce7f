"""The backend registry: built-in kinds, a lab's own backend through the
``micropush.backends`` entry-point group, and the errors for unknown or missing ones."""

from __future__ import annotations

import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest
from repo_paths import REPO

from micropush.errors import ConfigError, HardwareError
from micropush.hardware import registry
from micropush.loader import load_experiment, load_profile

ROOT = REPO.root

BACKEND_MODULE = '''
from typing import ClassVar, Literal

from micropush.hardware.sim.rig import SimulatedRig
from micropush.spec.profile import SimulatedProfileSpec


class LabProfile(SimulatedProfileSpec):
    """A lab's rig: the simulator under another name, plus a field of its own."""

    kind: Literal["lab"]
    bench_id: str = "bench-1"
    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset({"stage", "force", "device_guard"})


class LabRig(SimulatedRig):
    kind = "lab"


class Backend:
    profile_spec = LabProfile
    rig = LabRig


class Broken:
    profile_spec = LabProfile
'''


@pytest.fixture
def lab_backend(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """An installed distribution that registers the kind ``lab`` (and a broken ``bad``)."""
    (tmp_path / "lab_backend.py").write_text(BACKEND_MODULE)
    dist = tmp_path / "lab_backend-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: lab-backend\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        textwrap.dedent(
            """\
            [micropush.backends]
            lab = lab_backend:Backend
            simulated = lab_backend:Backend
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    registry.backends.cache_clear()
    yield tmp_path
    registry.backends.cache_clear()


def test_builtin_kinds_and_which_are_installed() -> None:
    assert registry.kinds() == ["pi", "rt", "simulated"]
    for kind in ("simulated", "pi", "rt"):
        assert registry.backend(kind).installed()  # type: ignore[union-attr]
    assert registry.backend("nosuch") is None


def test_a_known_kind_whose_driver_is_missing(ghost_kind: str) -> None:
    entry = registry.backend(ghost_kind)
    assert entry is not None and not entry.installed()
    with pytest.raises(HardwareError, match="no backend for profile kind 'ghost' is installed"):
        entry.rig_class()


def test_a_labs_backend_from_its_entry_point(lab_backend: Path) -> None:
    assert "lab" in registry.kinds()
    assert registry.backend("simulated").origin == "micropush"  # type: ignore[union-attr]
    profile_path = lab_backend / "lab.yaml"
    profile_path.write_text("name: mine\nkind: lab\nbench_id: bench-7\ncamera: null\n")
    profile = load_profile(profile_path)
    assert profile.kind == "lab" and profile.bench_id == "bench-7"  # type: ignore[attr-defined]
    assert profile.capabilities() == {"stage", "force", "device_guard"}
    experiment = load_experiment(ROOT / "experiments" / "push_until_obstacle.yaml")
    rig = registry.make_rig(profile, experiment, seed=0)
    assert type(rig).__name__ == "LabRig" and rig.kind == "lab"
    with rig:
        assert len(rig.read(10)) == 10
    # an experiment with a goal needs a camera, which this profile has not
    experiment_path = lab_backend / "e.yaml"
    text = (ROOT / "experiments" / "push_once.yaml").read_text()
    experiment_path.write_text(text.replace("profile: simulated", "profile: lab.yaml"))
    with pytest.raises(
        ConfigError, match="needs the 'camera' capability; profile 'mine' \\(lab\\)"
    ):
        load_experiment(experiment_path)


def test_an_entry_point_without_a_rig_is_refused(
    lab_backend: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    dist = lab_backend / "lab_backend-0.1.dist-info"
    (dist / "entry_points.txt").write_text("[micropush.backends]\nbad = lab_backend:Broken\n")
    registry.backends.cache_clear()
    with pytest.raises(HardwareError, match="a backend needs 'profile_spec' and 'rig'"):
        registry.kinds()
