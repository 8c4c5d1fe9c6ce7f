"""A pytest plugin for unit-testing macros and experiments on the simulated world.

Installed with micropush (entry point ``pytest11``), it gives every test the
``micropush_lab`` fixture::

    def test_my_push(micropush_lab):
        run = micropush_lab.run_macro("macros/my_push.yaml", with_={"push_distance": "80 um"})
        assert run.status == "succeeded"
        assert run.events_of("contact")
        assert run.final_pose_true[1] == pytest.approx(80e-6, abs=10e-6)

A macro runs in a scene of its own (``scene=``, ``workpiece=``, the experiment's blocks
as dicts; the 500 um block of ``push_once`` by default) on a profile (``simulated`` by
default), through the same loader and runtime as ``micropush run``: a bad macro fails
the test with the located line the command line would print. Each run's record stays
in the test's ``tmp_path``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from micropush.record import Summary, read_events, read_summary, read_truth
from micropush.resources import DEFAULT_PROFILE

__all__ = ["DEFAULT_SCENE", "DEFAULT_WORKPIECE", "Lab", "LabRun", "micropush_lab"]

#: The part ``run_macro`` pushes unless told otherwise: push_once's 500 um block.
DEFAULT_WORKPIECE: dict[str, Any] = {
    "shape": {"rectangle": {"width": "500 um", "height": "500 um"}},
    "thickness": "200 um",
    "weight": "1.1 uN",
    "nominal_pose": {"x": "0 um", "y": "0 um", "theta": "0 deg"},
}
#: The world ``run_macro`` uses unless told otherwise: the part at its nominal pose, the
#: pusher 600 um before it.
DEFAULT_SCENE: dict[str, Any] = {
    "pose": {"x": "0 um", "y": "0 um", "theta": "0 deg"},
    "pusher_start": ["0 um", "-600 um"],
}


@dataclass
class LabRun:
    """One recorded run: its directory and what tests ask of it (SI units)."""

    path: Path
    summary: Summary
    events: list[dict[str, Any]]
    transitions: list[dict[str, Any]]
    poses: np.ndarray

    @property
    def status(self) -> str:
        return self.summary.status

    @property
    def reason(self) -> str:
        return self.summary.reason

    @property
    def final_pose_true(self) -> tuple[float, float, float]:
        """The part's true final pose (m, m, rad)."""
        x, y, theta = (float(v) for v in self.poses[-1])
        return x, y, theta

    @property
    def max_force(self) -> float:
        """The largest measured contact force (N)."""
        return self.summary.max_force_uN * 1e-6

    def events_of(self, kind: str) -> list[dict[str, Any]]:
        """The recorded events of one type, in order."""
        return [e for e in self.events if e["type"] == kind]

    def states(self) -> list[str]:
        """Every state entered, as ``machine.state``, in order."""
        return [f"{r['machine']}.{r['to']}" for r in self.transitions]


class Lab:
    """Runs macros and experiments for a test, each in a new directory under ``root``."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._count = 0

    def _new_dir(self, stem: str) -> Path:
        self._count += 1
        return self.root / f"{self._count:02d}-{stem}"

    def run_experiment(
        self, path: str | Path, *, seed: int | None = None, profile: str | None = None
    ) -> LabRun:
        """Run an experiment file (on its own profile, or ``profile``) and read it back."""
        from micropush.loader import load_run, resolve_macro
        from micropush.runtime import run_experiment

        experiment, spec = load_run(path, profile)
        base = Path(path).resolve().parent
        out = self._new_dir(experiment.name)
        run_experiment(
            experiment,
            spec,
            lambda name: resolve_macro(name, base_dir=base),
            seed=seed,
            out_dir=out,
        )
        return _read(out)

    def run_macro(
        self,
        macro: str | Path,
        *,
        with_: Mapping[str, object] | None = None,
        scene: Mapping[str, Any] | None = None,
        workpiece: Mapping[str, Any] | None = None,
        settings: Mapping[str, Any] | None = None,
        seed: int = 0,
        profile: str = DEFAULT_PROFILE,
    ) -> LabRun:
        """Run ``macro`` (a built-in name or a path) with parameter values ``with_`` in a
        scene of its own, and read the run back."""
        from micropush.loader import load_run, resolve_macro
        from micropush.runtime import run_experiment

        name = Path(str(macro)).stem
        target = Path(macro).resolve() if Path(macro).is_file() else str(macro)
        experiment: dict[str, Any] = {
            "name": f"test_{name}",
            "profile": profile,
            "seed": seed,
            "workpiece": dict(workpiece or DEFAULT_WORKPIECE),
            "scene": dict(scene or DEFAULT_SCENE),
            "run": {"use": str(target), "with": dict(with_ or {})},
        }
        if settings:
            experiment["settings"] = dict(settings)
        out = self._new_dir(name)
        out.mkdir(parents=True)
        path = out.with_suffix(".yaml")
        path.write_text(yaml.safe_dump(experiment, sort_keys=False))
        experiment_spec, spec = load_run(path, None)
        run_experiment(experiment_spec, spec, resolve_macro, seed=seed, out_dir=out)
        return _read(out)


def _read(out: Path) -> LabRun:
    rows = (out / "transitions.jsonl").read_text().splitlines()
    truth = read_truth(out)
    poses = np.asarray(truth.get("pose_workpiece", np.zeros((0, 3))))
    return LabRun(
        out, read_summary(out), read_events(out), [json.loads(r) for r in rows if r], poses
    )


@pytest.fixture
def micropush_lab(tmp_path: Path) -> Lab:
    """Runs macros and experiments on the simulated world; records stay in tmp_path."""
    return Lab(tmp_path / "runs")
