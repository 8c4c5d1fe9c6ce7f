"""The executor: guarded moves that stop where the guard runs, forward only.

With ``device`` guards the rig's fast loop stops the stage ``latency`` samples after the
event's sample; with ``host`` guards the executor finds the event at the end of the block
it read and the stop reaches the stage after the link latency. Either way the stage then
slows down at its deceleration, and every stop is recorded with its event.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.errors import HardwareError
from micropush.hardware.sim.rig import SimulatedRig
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals, read_summary, read_transitions
from micropush.runtime.executor import Abort, Executor, Outcome
from micropush.runtime.safety import Limits
from micropush.runtime.session import run_experiment
from micropush.spec.actions import TareAction
from micropush.spec.detectors import ThresholdDetectorSpec
from micropush.spec.profile import BaselineSpec

from .zero import expected_zero

ROOT = REPO.root
FIXTURES = ROOT / "tests" / "fixtures"
APPROACH_WAIT = FIXTURES / "approach_wait.yaml"
SITES = ["device", "host"]


class MemoryRecorder:
    """Keeps what the executor records, in memory."""

    def __init__(self) -> None:
        self.blocks: list[dict[str, np.ndarray]] = []
        self.events: list[dict[str, Any]] = []
        self.transitions: list[dict[str, Any]] = []

    def append(self, block: dict[str, np.ndarray], run_time_s: float) -> None:
        self.blocks.append({k: np.array(v, copy=True) for k, v in block.items()})

    def append_frames(self, *args: Any) -> None:
        pass

    def event(self, record: dict[str, Any]) -> None:
        self.events.append(dict(record))

    def transition(self, record: dict[str, Any]) -> None:
        self.transitions.append(dict(record))

    def channel(self, name: str) -> np.ndarray:
        return np.concatenate([b[name] for b in self.blocks])


class Tap:
    """The simulator's truth, for checking what the stage really did."""

    def __init__(self) -> None:
        self.rows: list[dict[str, np.ndarray]] = []

    def declare(self, channels: Any) -> None:
        pass

    def append(self, rows: Any) -> None:
        self.rows.append({k: np.array(v) for k, v in rows.items()})

    def channel(self, name: str) -> np.ndarray:
        return np.concatenate([r[name] for r in self.rows])


def first_at_or_above(values: np.ndarray, level: float, start: int = 0) -> int:
    hits = np.flatnonzero(np.abs(values[start:]) >= level)
    assert len(hits), "never reached"
    return start + int(hits[0])


def with_site(profile: Any, site: str) -> Any:
    return profile.model_copy(update={"guard": profile.guard.model_copy(update={"site": site})})


# --------------------------------------------------------------- through a whole run


@pytest.fixture(scope="module", params=SITES)
def approach_wait(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    experiment = load_experiment(APPROACH_WAIT)
    profile = with_site(resolve_profile("simulated"), request.param)
    run_dir = tmp_path_factory.mktemp(f"approach_wait_{request.param}") / "run"
    result = run_experiment(experiment, profile, resolve_macro, out_dir=run_dir)
    assert result.run_dir == run_dir
    return run_dir, experiment, profile


def test_contact_event_is_the_first_sample_at_the_threshold(approach_wait: Any) -> None:
    run_dir, experiment, profile = approach_wait
    assert read_summary(run_dir).status == "succeeded"
    events = read_events(run_dir)
    contact = next(e for e in events if e["type"] == "contact")
    tare = [e for e in events if e["type"] == "tare" and e["sample"] < contact["sample"]][-1]
    sig = read_signals(run_dir)
    # the zero: the last tare before the contact plus the drift tracked since
    zero = expected_zero(sig["force"], events, profile, 1.0 / float(sig["t"][1] - sig["t"][0]))
    np.testing.assert_allclose(sig["zero"], zero, rtol=0, atol=1e-15)
    assert abs(sig["zero"][tare["sample"] + 1] - tare["value"]) < 1e-3 * profile.baseline.band
    tared = sig["force"] - zero
    threshold = experiment.detectors["contact"].threshold
    k = first_at_or_above(tared, threshold, start=tare["sample"] + 1)
    assert contact["sample"] == k
    assert contact["t"] == pytest.approx(sig["t"][k])
    assert contact["value"] == pytest.approx(abs(tared[k]))
    # A tare averages the samples it spans (20 ms before the tare event).
    n = round(0.02 / float(sig["t"][1] - sig["t"][0]))
    span = sig["force"][tare["sample"] + 1 - n : tare["sample"] + 1]
    assert tare["value"] == pytest.approx(float(np.mean(span)))


def test_the_stop_comes_where_the_guard_runs(approach_wait: Any) -> None:
    run_dir, _, profile = approach_wait
    contact = next(e for e in read_events(run_dir) if e["type"] == "contact")
    k, stop = contact["sample"], contact["stop_sample"]
    fs = profile.sample_rate
    decel = math.ceil(0.2e-3 / profile.stages.y.acceleration * fs)
    if profile.guard.site == "device":
        expected = k + round(profile.guard.latency * fs) + decel - 1
    else:
        block = profile.block_samples
        # the host sees the event at the end of the block it fell in; the advance's
        # blocks start right after the tare at the standoff
        first = [e["sample"] for e in read_events(run_dir) if e["type"] == "tare"][-1] + 1
        end_of_block = first + ((k - first) // block + 1) * block
        expected = end_of_block + round(profile.guard.link_latency * fs) + decel - 1
    assert stop == expected
    assert contact["stop_latency_ms"] == pytest.approx((stop - k) / fs * 1e3)
    stage = read_signals(run_dir)["stage"][:, 1]
    assert stage[k] - stage[k - 10] > 10 * profile.stages.y.resolution  # moving at the event
    # still once the carriage has caught up with the stopped setpoint (the servo's lag)
    settled = stop + round(5 / (2 * math.pi * profile.stages.y.bandwidth) * fs)
    assert np.ptp(stage[settled:]) <= profile.stages.y.resolution
    path = [(r["from"], r["to"]) for r in read_transitions(run_dir)]
    assert ("approach", "hold") in path


@pytest.mark.parametrize("site", SITES)
def test_only_host_stops_depend_on_the_block_size(tmp_path: Path, site: str) -> None:
    experiment = load_experiment(APPROACH_WAIT)
    profile = with_site(resolve_profile("simulated"), site)
    latency = {}
    for block in (0.05, 0.0037):
        p = profile.model_copy(update={"block": block})
        run = run_experiment(experiment, p, resolve_macro, out_dir=tmp_path / f"b{block}")
        contact = next(e for e in read_events(run.run_dir) if e["type"] == "contact")
        latency[block] = contact["stop_sample"] - contact["sample"]
    if site == "device":
        assert latency[0.05] == latency[0.0037] == 2
    else:
        # within the block, then the link: up to 500 + 10 + 1 samples, or 37 + 10 + 1
        assert 11 <= latency[0.0037] <= 48 and 11 <= latency[0.05] <= 511
        assert latency[0.05] != latency[0.0037]


# --------------------------------------------------------------- executor on its own


@pytest.fixture(scope="module")
def setup() -> tuple[Any, Any]:
    """An experiment whose detectors are fixed thresholds, and the simulated profile."""
    return load_experiment(APPROACH_WAIT), resolve_profile("simulated")


def make_executor(
    setup: tuple[Any, Any],
    site: str = "device",
    force_limit: float = 20e-6,
    block: int = 500,
    baseline: BaselineSpec | None = None,
) -> tuple[Executor, SimulatedRig, MemoryRecorder, Tap]:
    experiment, profile = setup
    profile = with_site(profile, site)
    tap = Tap()
    rig = SimulatedRig(profile, experiment, seed=5, truth=tap)
    rig.open()
    recorder = MemoryRecorder()
    ex = Executor(
        rig,
        recorder,
        Limits(force=force_limit, x=(-5e-3, 5e-3), y=(-5e-3, 5e-3)),
        profile.runtime,
        experiment.detectors,
        baseline or profile.baseline,
        experiment.workpiece,
        block,
        resolve_macro,
    )
    return ex, rig, recorder, tap


@pytest.mark.parametrize("site", SITES)
def test_guarded_move_to_contact(setup: tuple[Any, Any], site: str) -> None:
    ex, rig, rec, tap = make_executor(setup, site)
    assert ex.handlers["tare"](TareAction()).event == "done"
    x, y = rig.stage.position()
    out = ex.guarded_move((x, y + 500e-6), 1e-3, {"contact"})
    assert out == Outcome("contact", "contact")
    force = rec.channel("force") - ex.tare_offset
    tare_n = round(TareAction().duration * rig.sample_rate_Hz)
    threshold = setup[0].detectors["contact"].threshold
    k = first_at_or_above(force, threshold, start=tare_n)
    contact = rec.events[-1]
    assert contact["type"] == "contact" and contact["sample"] == k
    assert len(ex.stops) == 1 and ex.stops[0].event_sample == k
    # reading goes on in whole blocks after the tare's 200 samples
    assert len(force) == rig.samples and (rig.samples - tare_n) % 500 == 0
    fs = rig.sample_rate_Hz
    decel = math.ceil(1e-3 / setup[1].stages.y.acceleration * fs)
    if site == "device":
        expected = k + round(setup[1].guard.latency * fs) + decel - 1
    else:
        end_of_block = tare_n + ((k - tare_n) // 500 + 1) * 500
        expected = end_of_block + round(setup[1].guard.link_latency * fs) + decel - 1
    stop = contact["stop_sample"]
    assert stop == expected
    actual = tap.channel("stage_actual")[:, 1]
    assert actual[k + 1] > actual[k]  # the stage does not stop on the event's sample
    lag = 1e-3 / (2 * math.pi * setup[1].stages.y.bandwidth)
    assert actual[-1] - actual[stop] < lag + 0.05e-6  # after the stop, the servo's lag only


def test_guarded_move_without_event_reaches_the_target(setup: tuple[Any, Any]) -> None:
    ex, rig, rec, _ = make_executor(setup)
    ex.handlers["tare"](TareAction())
    x, y = rig.stage.position()
    out = ex.guarded_move((x, y + 50e-6), 1e-3, {"contact"})
    assert out.event == "done"
    rig.read(500)  # the carriage settles
    assert rig.stage.position()[1] == pytest.approx(y + 50e-6, abs=0.02e-6)
    assert [e["type"] for e in rec.events] == ["tare", "move", "move_end"]
    move, end = rec.events[-2:]
    assert end["detail"] == "arrived" and end["value"] == pytest.approx(50e-6, abs=0.05e-6)
    assert move["speed_um_per_s"] == pytest.approx(1e3)
    # the move's record: its force rate (8 N/m x 1 mm/s along y) and what it waited for
    assert move["value"] == pytest.approx(8.0 * 1e-3) and move["detail"] == "contact"
    assert move["sample"] == round(TareAction().duration * rig.sample_rate_Hz)
    assert ex.stops == []


@pytest.mark.parametrize("site", SITES)
def test_force_limit_aborts_once_motion_stopped(setup: tuple[Any, Any], site: str) -> None:
    limit = 2e-6
    ex, rig, rec, tap = make_executor(setup, site, force_limit=limit)
    ex.handlers["tare"](TareAction())
    x, y = rig.stage.position()
    with pytest.raises(Abort) as info:
        ex.guarded_move((x, y + 500e-6), 1e-3, set())  # no contact detector: push on
    assert "force limit" in info.value.reason
    force = rec.channel("force") - ex.tare_offset
    k = first_at_or_above(force, limit, start=round(TareAction().duration * rig.sample_rate_Hz))
    ev = rec.events[-1]
    assert ev["type"] == "force_limit" and ev["sample"] == k
    assert ex.max_force >= abs(force[k])
    # motion had ended before the abort: the stage is still after the stop sample
    assert ev["stop_sample"] < rig.samples
    actual = tap.channel("stage_actual")[:, 1]
    assert np.ptp(actual[ev["stop_sample"] + 200 :]) < 0.02e-6


def test_force_limit_ignores_the_tracked_drift(setup: tuple[Any, Any]) -> None:
    # a tracker that would follow the pushing force itself (wide band, fast, 1 uN limit):
    # the detectors' zero moves, the force limit's does not
    greedy = BaselineSpec(track=True, tau="5 ms", band="100 uN", limit="1 uN")
    limit = 2e-6
    ex, rig, rec, _ = make_executor(setup, force_limit=limit, baseline=greedy)
    ex.handlers["tare"](TareAction())
    x, y = rig.stage.position()
    with pytest.raises(Abort):
        ex.guarded_move((x, y + 500e-6), 20e-6, set())  # 0.16 uN/ms once touching
    force = rec.channel("force") - ex.tare_offset
    k = first_at_or_above(force, limit, start=round(TareAction().duration * rig.sample_rate_Hz))
    assert rec.events[-1]["type"] == "force_limit" and rec.events[-1]["sample"] == k
    drift = rec.channel("zero")[k] - ex.tare_offset
    assert 0.5e-6 < drift <= 1e-6  # the detectors' zero did follow, up to its limit


def test_travel_target_outside_the_box_aborts_before_moving(setup: tuple[Any, Any]) -> None:
    ex, rig, rec, _ = make_executor(setup)
    before = rig.stage.position()
    with pytest.raises(Abort) as info:
        ex.guarded_move((0.0, 6e-3), 1e-3, set())
    assert "travel" in info.value.reason
    assert rig.samples == 0
    assert rig.stage.position() == before
    assert rec.blocks == []


def test_a_threshold_detector_is_built_from_its_spec(setup: tuple[Any, Any]) -> None:
    spec = setup[0].detectors["contact"]
    assert isinstance(spec, ThresholdDetectorSpec)
    ex, _, _, _ = make_executor(setup, "host")
    assert ex.guard.site == "host" and ex.guard.bank is not None
    det = ex.guard.bank.detectors[0]
    assert (det.name, det.event, det.threshold) == ("contact", "contact", spec.threshold)


def test_a_device_that_fails_mid_state_ends_the_machine_aborted(
    setup: tuple[Any, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    ex, rig, rec, _ = make_executor(setup)
    read = rig.read
    calls = {"n": 0}

    def failing_read(n: int) -> Any:
        calls["n"] += 1
        if calls["n"] > 3:
            raise HardwareError("realtime target: no heartbeat for 15 ms")
        return read(n)

    monkeypatch.setattr(rig, "read", failing_read)
    with pytest.raises(HardwareError, match="no heartbeat"):
        ex.run_machine(setup[0].top_machine(resolve_macro), "run")
    last = rec.transitions[-1]
    assert last["to"] == "aborted" and last["event"] == "fault"
    assert last["detail"] == "HardwareError: realtime target: no heartbeat for 15 ms"
    assert last["from"] not in ("aborted", "failed", "succeeded")
