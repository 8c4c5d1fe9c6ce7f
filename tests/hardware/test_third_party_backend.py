"""A lab's own rig, written as a third party would write it against micropush's public
seam (RigBase, the move tracker, the host guard, a force source), registered through the
``micropush.backends`` entry point: ``check-profile`` reaches it and ``push_once`` runs
on it. A backend that does not meet the protocol is refused at ``make_rig`` in one line."""

from __future__ import annotations

import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest
from repo_paths import REPO

from micropush.cli import main
from micropush.errors import HardwareError
from micropush.hardware import registry
from micropush.loader import load_experiment, load_profile

ROOT = REPO.root

LAB_RIG = '''
"""The bench rig of a lab: its own stage controller (an ideal one here: the setpoint
runs at the asked speed and the stage is where its setpoint is) and a simulated
cantilever following it until the lab's sensor is wired in."""

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from micropush.hardware import (
    Frame,
    HostGuard,
    MoveEnd,
    RigBase,
    RigDevice,
    SampleBlock,
    StatedForceSensor,
    make_source,
)
from micropush.spec import GuardSpec, ProfileSpec, SimulatedSourceSpec


class BenchProfile(ProfileSpec):
    kind: Literal["bench"]
    controller: str = "bench-ctl-1"
    guard: GuardSpec = Field(default_factory=lambda: GuardSpec(site="host"))
    force: SimulatedSourceSpec = Field(default_factory=SimulatedSourceSpec)
    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset({"stage", "force"})

    def capabilities(self):
        return self.KIND_CAPABILITIES | self.force.capabilities()

    def sensor_facts(self):
        return self.force.sensor_facts(self.sample_rate)

    def tip_friction(self):
        return self.force.tip_friction()


class BenchStage(RigDevice):
    def identify(self):
        return f"bench stage on {self._rig.profile.controller}"

    def move(self, target_xy, speed_m_per_s):
        return self._rig.start_move(target_xy, speed_m_per_s)

    def stop(self):
        self._rig.stop_move("host_request")

    def position(self):
        return (float(self._rig.xy[0]), float(self._rig.xy[1]))


class BenchCamera(RigDevice):
    @property
    def frame_rate_Hz(self):
        return self._rig.source.frame_rate_Hz


class BenchRig(RigBase):
    def __init__(self, profile, experiment, seed, truth=None):
        super().__init__(profile)
        self.source = make_source(
            profile.force,
            name=profile.name,
            sample_rate_Hz=self.sample_rate_Hz,
            experiment=experiment,
            seed=seed,
            truth=truth,
        )
        self.xy = np.array(self.source.start_xy, dtype=float)
        self.stage = BenchStage(self, "stage")
        self.force = StatedForceSensor(self, "force", self.source.facts, self.source.identify())
        self.camera = BenchCamera(self, "camera")
        self.rotation = None
        self.guard = HostGuard(
            self.stage, self.moves, self.source.facts, profile.guard.link_latency
        )
        self._target = self.xy.copy()
        self._step = 0.0

    def devices(self):
        return {"stage": self.stage, "force": self.force, "camera": self.camera}

    def start_move(self, target_xy, speed_m_per_s):
        self._target = np.array(target_xy, dtype=float)
        distance = float(np.hypot(*(self._target - self.xy)))
        self._step = speed_m_per_s * self.dt
        status = self.moves.begin(target_xy, speed_m_per_s, self.samples, distance / speed_m_per_s)
        if distance == 0.0:
            self.moves.ended(MoveEnd("arrived", self.samples - 1))
            self.moves.update(self.samples)
        return status

    def stop_move(self, reason):
        self._target = self.xy.copy()
        if self.moves.running:
            self.moves.ended(MoveEnd("stopped", self.samples))

    def read_samples(self, first_sample, n):
        xy = np.empty((n, 2))
        for k in range(n):
            gap = self._target - self.xy
            far = float(np.hypot(*gap))
            if far > self._step:
                self.xy = self.xy + gap * (self._step / far)
            elif far > 0.0:
                self.xy = self._target.copy()
                if self.moves.running:
                    self.moves.ended(MoveEnd("arrived", first_sample + k))
            xy[k] = self.xy
        force, frames = self.source.step(first_sample, xy)
        return SampleBlock(first_sample, self.times(first_sample, n), force, xy, frames)


class Backend:
    profile_spec = BenchProfile
    rig = BenchRig


class NoRig:
    """A rig class that forgot most of the protocol."""

    def __init__(self, profile, experiment, seed, truth=None):
        self.name = profile.name
        self.stage = None

    def read(self, n):
        return None


class BrokenProfile(BenchProfile):
    kind: Literal["broken"]


class Broken:
    profile_spec = BrokenProfile
    rig = NoRig
'''

PROFILE = """\
name: bench_lab
kind: bench
controller: bench-ctl-7
block: "5 ms"
guard:
  site: host
  latency: "0.1 ms"
  link_latency: "1 ms"
"""


@pytest.fixture
def lab_rig(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """An installed distribution that registers the kinds ``bench`` (a lab's rig) and
    ``broken`` (one that does not meet the Rig protocol)."""
    (tmp_path / "lab_rig.py").write_text(LAB_RIG)
    dist = tmp_path / "lab_rig-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\\nName: lab-rig\\nVersion: 0.1\\n")
    (dist / "entry_points.txt").write_text(
        textwrap.dedent(
            """\\
            [micropush.backends]
            bench = lab_rig:Backend
            broken = lab_rig:Broken
            """
        )
    )
    (tmp_path / "bench_lab.yaml").write_text(PROFILE)
    (tmp_path / "broken.yaml").write_text(PROFILE.replace("kind: bench", "kind: broken"))
    monkeypatch.syspath_prepend(str(tmp_path))
    registry.backends.cache_clear()
    yield tmp_path
    registry.backends.cache_clear()


def test_check_profile_reaches_a_labs_rig(
    lab_rig: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check-profile", str(lab_rig / "bench_lab.yaml")]) == 0
    out = capsys.readouterr().out
    assert "  stage: ok: bench stage on bench-ctl-7" in out
    assert "  force: ok: simulated cantilever following the stage" in out
    assert "guard: on the host, 1 ms" in out and out.rstrip().endswith("ok")


def test_push_once_runs_on_a_labs_rig(lab_rig: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = lab_rig / "run"
    status = main(
        [
            "run",
            str(ROOT / "experiments" / "push_once.yaml"),
            "--profile",
            str(lab_rig / "bench_lab.yaml"),
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    line = capsys.readouterr().out
    assert status == 0, line
    assert line.startswith("succeeded: reached the end of the run; within the goal's tolerances")
    assert (out / "summary.json").is_file()


def test_a_backend_that_does_not_meet_the_protocol_is_refused_in_one_line(
    lab_rig: Path,
) -> None:
    profile = load_profile(lab_rig / "broken.yaml")
    experiment = load_experiment(ROOT / "experiments" / "push_once.yaml")
    with pytest.raises(HardwareError) as info:
        registry.make_rig(profile, experiment, seed=0)
    message = str(info.value)
    assert "\\n" not in message
    assert message.startswith(
        "the rig of profile kind 'broken' (lab_rig.NoRig) does not meet the Rig protocol: it lacks "
    )
    for member in ("capabilities", "close", "devices", "force", "guard", "open", "samples"):
        assert member in message
