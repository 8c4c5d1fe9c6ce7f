"""The force limit is watched on every sample a rig delivers, between moves as much as
during them: a limit passed at rest stops the stage and aborts the run on every built-in
profile, on the first sample the force reached it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals
from micropush.resources import builtin_names
from micropush.runtime.session import run_experiment

FIXTURES = REPO.fixtures
AT_REST = FIXTURES / "force_limit_at_rest.yaml"


@pytest.mark.parametrize("name", builtin_names("hardware_profiles"))
def test_a_limit_passed_between_moves_stops_the_stage_and_aborts_the_run(
    name: str, serve: Any, tmp_path: Path
) -> None:
    experiment = load_experiment(AT_REST)
    limit = experiment.limits.force
    with serve(resolve_profile(name), experiment) as profile:
        result = run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "run")
    summary = result.summary
    assert summary.status == "aborted", summary.reason
    assert summary.reason.startswith(f"force limit {limit * 1e6:.1f} uN reached"), summary.reason
    events = read_events(result.run_dir)
    fired = [e for e in events if e["type"] == "force_limit"]
    assert len(fired) == 1
    sample = fired[0]["sample"]
    # the first sample since the last tare on which the tared force reached the limit
    tares = [e for e in events if e["type"] == "tare" and e["sample"] < sample]
    signals = read_signals(result.run_dir)
    since = tares[-1]["sample"] + 1
    tared = np.abs(signals["force"][since:] - tares[-1]["value"])
    assert sample == since + int(np.argmax(tared >= limit))
    # no move began after it: the push never started
    assert not [e for e in events if e["type"] == "move" and e["sample"] > sample]
    assert not [e for e in events if e.get("state", "").startswith("run.push")]
    if profile.guard.site == "device":
        # stopped within a sample of the contact, the stage was at rest when the servo's
        # lag pressed the tip past the limit: after the approach's move had ended
        ends = [e for e in events if e["type"] == "move_end" and e["sample"] < sample]
        assert ends and ends[-1]["detail"] == "stopped"
        moves = [e for e in events if e["type"] == "move"]
        assert moves[-1]["sample"] < ends[-1]["sample"] < sample
