"""The built-in approach_push_retract macro, tested with micropush's own pytest plugin
(the ``micropush_lab`` fixture, as a user tests a macro)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
from repo_paths import REPO

ROOT = REPO.root


def test_it_pushes_the_part_by_its_distance(micropush_lab) -> None:  # type: ignore[no-untyped-def]
    run = micropush_lab.run_macro("approach_push_retract", with_={"push_distance": "80 um"})
    assert run.status == "succeeded", run.reason
    assert len(run.events_of("contact")) == 1
    _, y, theta = run.final_pose_true
    assert y == pytest.approx(80e-6, abs=10e-6)
    assert abs(math.degrees(theta)) < 5
    assert run.states() == ["run.push", "run.retract", "run.succeeded"]
    assert run.max_force < 20e-6


def test_it_fails_where_no_part_is(micropush_lab) -> None:  # type: ignore[no-untyped-def]
    far = {
        "pose": {"x": "2 mm", "y": "0 um", "theta": "0 deg"},
        "pusher_start": ["0 um", "-600 um"],
    }
    run = micropush_lab.run_macro("approach_push_retract", scene=far)
    assert run.status == "failed"
    assert "no contact within max_distance" in run.reason


def test_a_bad_parameter_fails_with_the_located_line(micropush_lab) -> None:  # type: ignore[no-untyped-def]
    from micropush.errors import ConfigError

    with pytest.raises(ConfigError, match=r"with\.push_distance.*expected a length"):
        micropush_lab.run_macro("approach_push_retract", with_={"push_distance": "80 uN"})


def test_the_plugin_is_installed_for_users(tmp_path: Path) -> None:
    """A user's test file, in a pytest of its own, finds the fixture through the
    entry point alone."""
    import subprocess

    user = tmp_path / "test_user_macro.py"
    user.write_text(
        "def test_push(micropush_lab):\n"
        "    run = micropush_lab.run_macro('approach_push_retract',"
        " with_={'push_distance': '40 um'})\n"
        "    assert run.status == 'succeeded'\n"
        "    assert abs(run.final_pose_true[1] - 40e-6) < 10e-6\n"
    )
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(user)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "1 passed" in done.stdout
