"""The ``push`` action: touch an edge at an offset, then push along alpha by a travel or
a dy; an alpha outside the friction cone is refused at load."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from repo_paths import REPO

from micropush import cli
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.mechanics import inside_friction_cone, push_angle
from micropush.record import read_events, read_signals
from micropush.runtime import run_experiment
from micropush.spec import PushAction

ROOT = REPO.root
OBLIQUE = ROOT / "tests" / "fixtures" / "oblique_push.yaml"
OLD_PUSH = """    push:
      action:
        kind: move
        distance: "115.47 um"
        alpha: "30 deg"
        speed: "0.2 mm/s"
        until: [loss_of_object]
      on:
        done: succeeded
        loss_of_object: failed"""


def _experiment(tmp_path: Path, push: str, extra: str = "", name: str = "e.yaml") -> Path:
    """The oblique fixture with the part square to the pusher (theta 0), its approach and
    push made one ``push`` action (YAML lines of its fields), and ``extra`` top-level
    YAML."""
    text = OBLIQUE.read_text().replace('theta: "-30 deg"', 'theta: "0 deg"')
    start = text.index("    approach:\n")
    assert OLD_PUSH in text
    end = text.index(OLD_PUSH) + len(OLD_PUSH)
    state = (
        "    push:\n      action:\n        kind: push\n"
        + "".join(f"        {line}\n" for line in push.strip().splitlines())
        + "      on:\n        done: succeeded\n        distance: failed\n"
        + "        loss_of_object: failed"
    )
    text = text[:start] + state + text[end:]
    text = text.replace("        done: approach\n", "        done: push\n")
    if extra:
        text = text.replace("\nrun:\n", f"\n{extra}\n\nrun:\n", 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def _run(path: Path, out: Path):  # type: ignore[no-untyped-def]
    experiment = load_experiment(path)
    return run_experiment(
        experiment, resolve_profile(experiment.profile), resolve_macro, out_dir=out
    )


def test_a_push_by_dy_moves_dy_along_y_and_dy_tan_alpha_sideways(tmp_path: Path) -> None:
    path = _experiment(
        tmp_path,
        'offset: "200 um"\nalpha: "30 deg"\ndy: "100 um"',
        "settings:\n  tip_friction: 0.8",
    )
    result = _run(path, tmp_path / "run")
    assert result.summary.status == "succeeded", result.summary.reason
    events = read_events(tmp_path / "run")
    touch = next(e for e in events if e["type"] == "contact")
    sig = read_signals(tmp_path / "run")
    moved = sig["stage"][-1] - sig["stage"][touch["sample"]]
    assert moved[1] == pytest.approx(100e-6, abs=1.5e-6)
    assert moved[0] == pytest.approx(100e-6 * math.tan(math.radians(30)), abs=1.5e-6)


def test_a_push_by_travel_and_one_that_finds_no_edge(tmp_path: Path) -> None:
    path = _experiment(tmp_path, 'travel: "40 um"')
    result = _run(path, tmp_path / "a")
    assert result.summary.status == "succeeded", result.summary.reason
    sig = read_signals(tmp_path / "a")
    touch = next(e for e in read_events(tmp_path / "a") if e["type"] == "contact")
    assert np.hypot(*(sig["stage"][-1] - sig["stage"][touch["sample"]])) == pytest.approx(
        40e-6, abs=1.5e-6
    )
    short = _experiment(
        tmp_path, 'travel: "40 um"\nstandoff: "80 um"\nmax_distance: "20 um"', name="s.yaml"
    )
    result = _run(short, tmp_path / "b")
    assert result.summary.status == "failed"
    assert "no contact within max_distance" in result.summary.reason


def test_an_alpha_outside_the_friction_cone_is_refused_at_load(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The default tip friction 0.25 gives a cone of +-14.0 deg; 30 deg is outside it,
    inside it with a tip friction of 0.8, or allowed with ``inside_cone: false``."""
    bad = _experiment(tmp_path, 'alpha: "30 deg"\ndy: "100 um"')
    assert cli.main(["validate", str(bad)]) == 2
    (line,) = capsys.readouterr().out.strip().splitlines()
    row = next(i for i, t in enumerate(bad.read_text().splitlines(), 1) if "alpha:" in t)
    assert line.startswith(f"{bad}:{row}:")
    assert "run.states.push.action.alpha:" in line and "-14.0 to 14.0 deg" in line
    for push, extra, name in (
        ('alpha: "30 deg"\ndy: "100 um"', "settings:\n  tip_friction: 0.8", "a.yaml"),
        ('alpha: "30 deg"\ndy: "100 um"\ninside_cone: false', "", "b.yaml"),
        ('alpha: "-14 deg"\ndy: "100 um"', "", "c.yaml"),
    ):
        assert cli.main(["validate", str(_experiment(tmp_path, push, extra, name))]) == 0


def test_the_cone_follows_the_part_s_nominal_angle() -> None:
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    turned = push_angle(square, [0.0, 0.0, math.radians(20)], 0)
    assert math.degrees(turned) == pytest.approx(-20.0)
    assert inside_friction_cone(math.radians(-30), turned, 0.25)
    assert not inside_friction_cone(math.radians(0), turned, 0.25)
    assert not inside_friction_cone(math.pi + turned, turned, 0.25)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({}, "exactly one of: travel, dy"),
        ({"travel": "10 um", "dy": "10 um"}, "exactly one of: travel, dy"),
        ({"dy": "10 um", "alpha": "90 deg"}, "give the travel instead"),
    ],
)
def test_a_push_needs_one_distance(fields: dict[str, str], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PushAction.model_validate(fields)


COMPUTED = """name: computed_alpha
workpiece:
  shape: {rectangle: {width: "500 um", height: "500 um"}}
scene:
  pusher_start: ["0 um", "-400 um"]
run:
  variables: {angle: "10 deg"}
  initial: turn
  states:
    turn:
      action: {kind: set, values: {angle: "ANGLE"}}
      on: {done: push}
    push:
      action: {kind: push, edge: near, alpha: "$angle", dy: "40 um"}
      on: {done: succeeded, distance: failed}
"""


@pytest.mark.parametrize(("angle", "status"), [("12 * deg", "succeeded"), ("30 * deg", "aborted")])
def test_a_computed_alpha_is_checked_against_the_cone_when_the_push_runs(
    tmp_path: Path, angle: str, status: str
) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(COMPUTED.replace("ANGLE", angle))
    result = _run(path, tmp_path / "run")
    assert result.summary.status == status, result.summary.reason
    if status == "aborted":
        assert result.summary.reason == (
            "run.push: alpha 30.0 deg (from a variable) is outside the friction cone of the "
            "near edge, -14.0 to 14.0 deg (tip friction 0.25); the tip would slide along "
            "the edge"
        )
        moves = [e for e in read_events(tmp_path / "run") if e["type"] == "move"]
        assert not moves  # refused before any motion
