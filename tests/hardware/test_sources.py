"""Force sources: a PI profile's ``force:`` names one, the registry builds it, and a lab's
own (a DAQ, a camera) plugs in through the ``micropush.sources`` entry point without the
PI driver knowing of it."""

from __future__ import annotations

import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.errors import ConfigError, HardwareError
from micropush.hardware.protocols import ForceSource, check_supports
from micropush.hardware.sources import make_source
from micropush.loader import load_experiment, load_profile, resolve_macro, resolve_profile
from micropush.runtime.check import check_profile
from micropush.runtime.session import run_experiment
from micropush.spec import SimulatedSourceSpec, source_kind, source_kinds

ROOT = REPO.root
PUSH_ONCE = ROOT / "experiments" / "push_once.yaml"

SOURCE_MODULE = '''
from typing import Literal

from micropush.hardware.sim.follower import FollowingSimulation
from micropush.spec.profile import SimulatedSourceSpec


class BenchDaqSpec(SimulatedSourceSpec):
    """A lab's DAQ: here the simulated cantilever under another kind, with a channel."""

    kind: Literal["bench_daq"] = "bench_daq"
    channel: str = "ai0"


class BenchDaq(FollowingSimulation):
    def __init__(self, spec, **kwargs):
        super().__init__(spec, **kwargs)
        self.channel = spec.channel

    def identify(self):
        return f"bench DAQ on {self.channel}"


class Source:
    profile_spec = BenchDaqSpec
    source = BenchDaq


def nothing(spec, **kwargs):
    return object()


class Hollow:
    profile_spec = BenchDaqSpec
    source = nothing
'''


@pytest.fixture
def lab_source(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """An installed distribution that registers the source kinds ``bench_daq`` (and a
    ``hollow`` one, whose factory builds something that is no source)."""
    (tmp_path / "lab_source.py").write_text(SOURCE_MODULE)
    dist = tmp_path / "lab_source-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: lab-source\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        textwrap.dedent(
            """\
            [micropush.sources]
            bench_daq = lab_source:Source
            hollow = lab_source:Hollow
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    source_kinds.cache_clear()
    yield tmp_path
    source_kinds.cache_clear()


def _pi_profile(tmp_path: Path, force: str, port: int) -> Any:
    text = (ROOT / "hardware_profiles" / "pi_p611_e727.yaml").read_text()
    head, _, _ = text.partition("\nforce:\n")
    path = tmp_path / "pi_lab.yaml"
    path.write_text(head.replace("port: 50000", f"port: {port}") + "\nforce:\n" + force)
    return load_profile(path)


def test_the_built_in_source_is_the_simulated_cantilever() -> None:
    assert sorted(source_kinds()) == ["simulated"]
    entry = source_kind("simulated")
    assert entry is not None and entry.profile_spec() is SimulatedSourceSpec
    experiment = load_experiment(PUSH_ONCE)
    source = make_source(
        SimulatedSourceSpec(), name="p", sample_rate_Hz=1e4, experiment=experiment, seed=1
    )
    check_supports(source, ForceSource)
    assert source.start_xy == tuple(experiment.scene.pusher_start)
    assert source.frame_rate_Hz == 30.0 and source.facts.stiffness_N_per_m == 8.0
    force, frames = source.step(0, np.tile(source.start_xy, (400, 1)))
    assert force.shape == (400,) and np.all(np.isfinite(force))
    assert [round(f.t * 1e4) for f in frames] == [1, 335]  # 30 Hz, the first at t = 0


def test_an_unknown_source_kind_is_one_located_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as e:
        _pi_profile(tmp_path, "  kind: daq\n", 50000)
    (issue,) = e.value.issues
    assert issue.field == "force"
    assert "unknown source kind 'daq'; expected one of: simulated" in issue.message


def test_a_labs_source_from_its_entry_point_runs_on_the_pi_rig(
    lab_source: Path, emulator: Any, tmp_path: Path
) -> None:
    profile = _pi_profile(tmp_path, '  kind: bench_daq\n  channel: "ai3"\n', emulator.port)
    assert type(profile.force).__name__ == "BenchDaqSpec" and profile.force.channel == "ai3"
    assert profile.capabilities() == {"stage", "force", "camera", "streaming"}
    experiment = load_experiment(PUSH_ONCE)
    report = check_profile(profile, experiment)
    assert report.ok, report.lines()
    assert "  force: ok: bench DAQ on ai3" in report.lines()
    result = run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "run")
    assert result.summary.status == "succeeded", result.summary.reason


def test_a_source_that_is_not_one_is_refused_by_name(lab_source: Path) -> None:
    spec = source_kind("hollow")
    assert spec is not None
    experiment = load_experiment(PUSH_ONCE)
    with pytest.raises(HardwareError, match="does not support ForceSource: missing facts"):
        make_source(
            spec.profile_spec().model_construct(kind="hollow"),
            name="p",
            sample_rate_Hz=1e4,
            experiment=experiment,
            seed=1,
        )


def test_the_pi_profile_states_its_sources_facts() -> None:
    pi = resolve_profile("pi_p611_e727")
    assert pi.sensor_facts() == pi.force.sensor_facts(pi.sample_rate)
