"""Replaying a run's record through its profile's detectors gives what the run saw."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals
from micropush.runtime import run_experiment
from micropush.signals.build import guard_bank
from micropush.signals.replay import Mark, marks_from_records, replay

ROOT = REPO.root


@pytest.mark.parametrize("site", ["device", "host"])
def test_replaying_a_run_gives_its_zero_and_its_events(tmp_path: Path, site: str) -> None:
    experiment = load_experiment(ROOT / "experiments" / "push_until_obstacle.yaml")
    profile = resolve_profile("simulated")
    profile = profile.model_copy(update={"guard": profile.guard.model_copy(update={"site": site})})
    run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "r")
    records = read_events(tmp_path / "r")
    sig = read_signals(tmp_path / "r")
    marks = marks_from_records(records)
    # tare, approach (tare, positioning, tare, advance), push, retract
    assert [m.kind for m in marks] == ["tare", "tare", "move", "tare", "move", "move", "move"]
    assert all(m.speed > 0 and m.rate >= 0 for m in marks if m.kind == "move")
    limits = experiment.limits or profile.limits
    bank = guard_bank(
        {**profile.detectors, **experiment.detectors},
        float(profile.sample_rate),
        force_limit=limits.force,
        fault_stall=profile.runtime.fault_stall,
        baseline=profile.baseline,
        sensor=profile.sensor_facts(),
    )
    events, zero = replay(bank, sig["t"], sig["force"], marks)
    np.testing.assert_array_equal(zero, sig["zero"])
    found = {(e.type, e.sample, e.value) for e in events}
    for r in records:
        if r["type"] in ("contact", "obstacle"):
            assert (r["type"], r["sample"], r["value"]) in found


def test_marks_apply_on_their_sample() -> None:
    bank = guard_bank(
        {},
        10_000.0,
        force_limit=1e-6,
        fault_stall=0.01,
        baseline=resolve_profile("simulated").baseline,
    )
    t = np.arange(1, 101) / 1e4
    force = np.full(100, 2e-6)
    events, zero = replay(bank, t, force, [Mark(40, "tare", offset=1.5e-6, noise=5e-8)])
    # from the tare on, its offset (the tracker moves it by a trace until the tared
    # 0.5 uN leaves its band)
    assert np.all(zero[:40] == 0.0) and zero[40] == pytest.approx(1.5e-6, abs=1e-9)
    # the tared force is 2 uN over the 1 uN limit before the tare, 0.5 uN after it
    assert [(e.type, e.sample) for e in events] == [("force_limit", 0)]
