"""``micropush detect``: a profile's detectors over a run's signals.h5 or a CSV trace."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.cli import main
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events
from micropush.runtime.session import run_experiment

ROOT = REPO.root
PUSH = ROOT / "experiments" / "push_until_obstacle.yaml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("detect") / "run"
    assert main(["run", str(PUSH), "--out", str(out), "--no-progress"]) in (0, 1)
    return out


def _events(capsys: pytest.CaptureFixture[str], *argv: str) -> list[dict[str, object]]:
    assert main(["detect", *argv, "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    return json.loads(out[-1])["events"]


def test_a_run_replays_to_the_events_it_had_live(run_dir: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    events = _events(capsys, str(run_dir / "signals.h5"))
    assert all(set(e) == {"type", "t", "detector", "value"} for e in events)
    live = [r for r in read_events(run_dir) if r["type"] in ("contact", "obstacle")]
    assert live, "the run stopped on detector events"
    replayed = [(e["type"], e["t"]) for e in events]
    for r in live:
        assert (r["type"], pytest.approx(r["t"], abs=1e-9)) in replayed


def test_other_settings_give_other_events(run_dir: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    profile = tmp_path / "deaf.yaml"
    text = (ROOT / "hardware_profiles" / "simulated.yaml").read_text()
    profile.write_text(text + '\ndetectors:\n  contact:\n    kind: level\n    floor: "1 mN"\n')
    events = _events(capsys, str(run_dir), "--profile", str(profile))
    assert not [e for e in events if e["type"] == "contact"]


def _csv(path: Path, t: np.ndarray, f: np.ndarray, header: str = "t [ms], force [uN]") -> Path:
    rows = [header] + [f"{a:.6f},{b:.6f}" for a, b in zip(t, f, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return path


def _ramp(rate_Hz: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """0.3 s of 0.05 uN noise, then a 1.6 uN/ms ramp to 10 uN: contact."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 0.5, 1 / rate_Hz)
    f = 0.05 * rng.standard_normal(len(t)) + np.clip((t - 0.3) * 1.6e3, 0, 10)
    return t * 1e3, f


@pytest.mark.parametrize("rate", [10_000.0, 250.0])
def test_a_csv_trace_at_any_even_rate(rate: float, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    t, f = _ramp(rate)
    path = _csv(tmp_path / "trace.csv", t, f)
    events = _events(capsys, str(path), "--speed", "0.2 mm/s", "--tare", "0.2 s")
    contact = [e for e in events if e["type"] == "contact"]
    assert len(contact) == 1
    assert 0.3 < float(contact[0]["t"]) < 0.32  # type: ignore[arg-type]
    assert not [e for e in events if float(e["t"]) < 0.3]  # type: ignore[arg-type]


def test_csv_units_from_options(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    t, f = _ramp(10_000.0)
    path = _csv(tmp_path / "bare.csv", t, f, header="time,force")
    assert main(["detect", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bare.csv:1:1: column 1 unit" in err[0]
    events = _events(capsys, str(path), "--time-unit", "ms", "--force-unit", "uN")
    assert [e["type"] for e in events] == ["contact"]


def _bad_line(capsys, *argv: str) -> str:  # type: ignore[no-untyped-def]
    assert main(["detect", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_bad_traces_get_one_located_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    t, f = _ramp(10_000.0)
    uneven = t.copy()
    uneven[100:] += 0.5
    line = _bad_line(capsys, str(_csv(tmp_path / "uneven.csv", uneven, f)))
    assert "uneven.csv:1:1: time: expected evenly spaced samples" in line
    bad = _csv(tmp_path / "text.csv", t, f)
    rows = bad.read_text().splitlines()
    rows[4] = "0.3,lots"
    bad.write_text("\n".join(rows))
    assert "text.csv:5:2: force: expected a number" in _bad_line(capsys, str(bad))
    wrong = _csv(tmp_path / "wrong.csv", t, f, header="t [s], force [m]")
    assert "wrong.csv:1:2: column 2 unit" in _bad_line(capsys, str(wrong))
    assert "no such file" in _bad_line(capsys, str(tmp_path / "missing.csv"))


def test_signal_events_before_the_first_tare_are_left_out(run_dir: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    first_tare = min(r["t"] for r in read_events(run_dir) if r["type"] == "tare")
    events = _events(capsys, str(run_dir))
    assert events and all(float(e["t"]) > first_tare for e in events)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["pi_p611_e727", "rt_target_can"])
def test_a_run_recorded_on_a_rig_replays_with_its_own_profile(
    name: str, serve: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    experiment = load_experiment(ROOT / "experiments" / "push_once.yaml")
    with serve(resolve_profile(name), experiment) as profile:
        result = run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "run")
    assert result.summary.status == "succeeded", result.summary.reason
    capsys.readouterr()
    # the run's own profile.yaml, of kind pi or rt, gives the detectors
    events = _events(capsys, str(result.run_dir))
    live = [r for r in read_events(result.run_dir) if r["type"] == "contact"]
    assert live, "the run stopped on its contact"
    replayed = [(e["type"], e["t"]) for e in events]
    for r in live:
        assert (r["type"], pytest.approx(r["t"], abs=1e-9)) in replayed
    # and the profile named on the command line, by its built-in name
    assert _events(capsys, str(result.run_dir), "--profile", name) == events
