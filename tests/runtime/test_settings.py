"""An experiment's ``settings:``: the physics a lab sets per experiment, within what the
profile allows, applied to the run and written to its record."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from repo_paths import REPO

from micropush import cli
from micropush.errors import ConfigError
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_truth
from micropush.runtime import run_experiment
from micropush.spec import PiProfileSpec, RtProfileSpec, SettingsSpec, settings_problems

ROOT = REPO.root
OBLIQUE = ROOT / "tests" / "fixtures" / "oblique_push.yaml"


def _with_settings(tmp_path: Path, settings: str, name: str = "e.yaml") -> Path:
    """The oblique push with ``settings`` (YAML lines) as its ``settings:`` block."""
    text = OBLIQUE.read_text().replace("\nrun:\n", f"\nsettings:\n{settings}\n\nrun:\n", 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def _final_theta(path: Path, out: Path) -> float:
    experiment = load_experiment(path)
    result = run_experiment(
        experiment, resolve_profile(experiment.profile), resolve_macro, out_dir=out
    )
    assert result.summary.status == "succeeded", result.summary.reason
    written = yaml.safe_load((out / "profile.yaml").read_text())
    assert written["pusher"]["tip_friction"] == experiment.settings.tip_friction
    return float(read_truth(out)["pose_workpiece"][-1, 2])


def test_tip_friction_set_by_the_experiment_changes_the_push(tmp_path: Path) -> None:
    """An oblique push 0.2 mm off centre: a slippery tip slides along the edge, a sticky
    one carries the edge with it and turns the part further."""
    slippery = _final_theta(
        _with_settings(tmp_path, "  tip_friction: 0.1", "a.yaml"), tmp_path / "a"
    )
    sticky = _final_theta(_with_settings(tmp_path, "  tip_friction: 1.5", "b.yaml"), tmp_path / "b")
    assert abs(np.degrees(sticky - slippery)) > 0.5


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("3.0", "settings.tip_friction: expected 0.1 to 2.5 (profile 'simulated' allows"),
        ('"0.6 uN"', "settings.tip_friction: expected a number"),
        ("-1", "settings.tip_friction: "),
    ],
)
def test_a_setting_outside_the_profile_is_one_located_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str, expected: str
) -> None:
    path = _with_settings(tmp_path, f"  tip_friction: {value}")
    text = path.read_text()
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.strip().startswith("tip_fr"))
    assert cli.main(["validate", str(path)]) == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith(f"{path}:{line}:") and expected in out[0]
    assert cli.main(["run", str(path), "--no-progress"]) == 2


def test_an_unknown_setting_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _with_settings(tmp_path, "  tip_stiffness: 3")
    assert cli.main(["validate", str(path)]) == 2
    assert "settings.tip_stiffness: unknown field" in capsys.readouterr().out


def test_a_profile_with_no_such_physics_allows_no_setting(tmp_path: Path) -> None:
    experiment = load_experiment(_with_settings(tmp_path, "  tip_friction: 0.5"))
    target = RtProfileSpec(name="lab_rt", kind="rt")  # a target that states no such physics
    (problem,) = settings_problems(experiment, target)
    assert problem[0] == ("settings", "tip_friction")
    assert "does not let an experiment set tip_friction; it allows: none" in problem[1]
    with pytest.raises(ValueError):
        target.with_settings({"tip_friction": 0.5})
    # a PI rig's simulated force source has a tip whose friction the experiment sets
    pi = PiProfileSpec(name="lab_pi", kind="pi")
    assert settings_problems(experiment, pi) == []
    assert pi.with_settings({"tip_friction": 0.5}).tip_friction() == 0.5


def test_the_api_checks_settings_too(tmp_path: Path) -> None:
    """run_experiment refuses what the loader would, for callers that build specs."""
    spec = load_experiment(_with_settings(tmp_path, "  tip_friction: 0.5"))
    experiment = spec.model_copy(update={"settings": SettingsSpec(tip_friction=2.6)})
    with pytest.raises(ConfigError, match=r"expected 0\.1 to 2\.5"):
        run_experiment(experiment, resolve_profile("simulated"), resolve_macro, out_dir=tmp_path)


def test_a_profile_range_must_hold_its_own_tip_friction() -> None:
    base = resolve_profile("simulated").model_dump(mode="json")
    base["pusher"]["tip_friction_range"] = [0.3, 1.0]
    with pytest.raises(Exception, match="outside tip_friction_range"):
        type(resolve_profile("simulated")).model_validate(base)
