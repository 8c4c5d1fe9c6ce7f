"""A move's ``max_force``: the zeroed force reaching it ends the move with ``pressed``,
wherever the guard runs; a cap not below the force limit, or a state with no exit for
``pressed``, is refused at load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from micropush import cli
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals
from micropush.runtime import run_experiment
from micropush.signals import DetectorBank, PressDetector

SITES = ["device", "host"]

# The block against a fixed wall 20 um beyond its far edge: pressing it there makes the
# force rise at stiffness x speed once the block has met the wall.
PRESS = """name: press
workpiece:
  shape: {rectangle: {width: "500 um", height: "500 um"}}
scene:
  pusher_start: ["0 um", "-400 um"]
  objects:
    - {kind: wall, point: ["0 um", "270 um"], normal: [0, -1]}
limits:
  force: "20 uN"
run:
  initial: press
  states:
    press:
      action:
        kind: push
        edge: near
        travel: "200 um"
        speed: "20 um/s"
        max_force: "CAP"
      on: {pressed: succeeded, done: failed, distance: failed}
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "press.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("site", SITES)
def test_a_press_ends_at_its_force_and_says_so(tmp_path: Path, site: str) -> None:
    # 8 uN: above the block's break-away peak, so the wall is what makes the force rise
    experiment = load_experiment(_write(tmp_path, PRESS.replace("CAP", "8 uN")))
    base = resolve_profile("simulated")
    profile = base.model_copy(update={"guard": base.guard.model_copy(update={"site": site})})
    out = tmp_path / "run"
    result = run_experiment(experiment, profile, resolve_macro, out_dir=out)
    assert result.summary.status == "succeeded", result.summary.reason
    events = read_events(out)
    [pressed] = [e for e in events if e["type"] == "pressed"]
    moves = [e for e in events if e["type"] == "move"]
    assert moves[-1]["max_force_uN"] == pytest.approx(8.0)
    assert all("max_force_uN" not in m for m in moves[:-1])  # the approach has none
    sig = read_signals(out)
    tared = sig["force"] - sig["zero"]
    start = moves[-1]["sample"]
    # the event is the push's first sample at the cap
    assert start + int(np.argmax(np.abs(tared[start:]) >= 8e-6)) == pressed["sample"]
    assert pressed["value"] == pytest.approx(8e-6, rel=0.02)
    fs = profile.sample_rate
    if site == "device":  # stopped in the fast loop: hardly past the cap
        assert float(np.max(tared)) < 8.5e-6
    else:  # the host sees the block the event fell in, then its stop takes the link
        reach = profile.block_samples + round(profile.guard.link_latency * fs)
        assert pressed["stop_sample"] - pressed["sample"] <= reach + round(0.01 * fs)


def test_the_press_detector_fires_once_per_move_and_never_without_a_cap() -> None:
    bank = DetectorBank([], 10_000.0, force_limit=20e-6, fault_stall=1.0)
    t = np.arange(2000) / 10_000.0
    ramp = np.linspace(0.0, 10e-6, 2000)
    bank.new_move(0.0, 0.0, None)
    rows, _ = bank.scan(t, ramp)
    assert not [r for r in rows if bank.detectors[int(r[1])].event == "pressed"]
    bank.new_move(0.0, 0.0, 4e-6)
    rows, _ = bank.scan(t + 0.2, np.concatenate([ramp[:1000], ramp[:1000]]))
    hits = [r for r in rows if bank.detectors[int(r[1])].event == "pressed"]
    assert len(hits) == 1 and hits[0][2] >= 4e-6
    assert int(hits[0][0]) == int(np.argmax(ramp >= 4e-6))
    bank.new_move(0.0, 0.0, 4e-6)  # each move may press once more
    rows, _ = bank.scan(t + 0.4, ramp)
    assert len([r for r in rows if bank.detectors[int(r[1])].event == "pressed"]) == 1
    with pytest.raises(Exception, match="max_force"):
        PressDetector().press(0.0)


def _validate(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    code = cli.main(["validate", str(path)])
    captured = capsys.readouterr()
    return code, (captured.out + captured.err).strip().splitlines()


def test_a_cap_at_the_force_limit_is_refused_at_load(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, PRESS.replace("CAP", "20 uN"))
    code, lines = _validate(path, capsys)
    assert code == 2
    assert lines == [
        f"{path}:19:20: run.states.press.action.max_force: state 'press' (push): max_force "
        "20 uN is not below the force limit 20 uN; the supervisor would abort the run first"
    ]


def test_a_press_needs_an_exit_for_pressed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = PRESS.replace("CAP", "5 uN").replace("{pressed: succeeded, ", "{")
    code, lines = _validate(_write(tmp_path, text), capsys)
    assert code == 2
    [line] = lines
    assert line.endswith(
        "run.states.press.on: the action's max_force ends it with 'pressed' but the state "
        "has no exit for it"
    )
