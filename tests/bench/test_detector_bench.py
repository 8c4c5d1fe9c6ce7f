"""A short run of the detector benchmark: the runtime's traces, truth, scoring, the
condition grid and the JSON contract."""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from micropush.bench.detectors import (
    BankSet,
    Score,
    bench_detectors,
    detector_sets,
    false_alarm_upper95,
    margin_bound,
    offset_hidden_losses,
    physical_bounds,
    release_bound,
    score,
    window,
)
from micropush.bench.traces import (
    CONDITIONS,
    DEFAULT,
    condition,
    free_air_experiment,
    free_air_trace,
    run_trace,
)
from micropush.cli import main
from micropush.errors import ConfigError
from micropush.loader import resolve_profile
from micropush.spec.experiment import ExperimentSpec
from micropush.spec.machine import MAX_STATES


@pytest.fixture(scope="module")
def profile():  # type: ignore[no-untyped-def]
    return resolve_profile("simulated")


@pytest.fixture(scope="module")
def runs(profile):  # type: ignore[no-untyped-def]
    return {scene: run_trace(profile, DEFAULT, scene, 3) for scene in ("free", "obstacle")}


def test_traces_are_the_runtimes_moves_labelled_by_truth(runs) -> None:  # type: ignore[no-untyped-def]
    free, blocked = runs["free"], runs["obstacle"]
    for tr in (free, blocked):
        assert {"position", "push"} <= set(tr.windows)
        assert len(tr.truth["contact"]) == 1
        tc = tr.truth["contact"][0]
        lo, hi = tr.window_times("push")
        assert lo < tc < hi
        # before the touch the force the detectors see is sensor noise about the zero
        before = tr.zeroed[(tr.t > lo) & (tr.t < tc - 0.005)]
        assert abs(float(np.mean(before))) < 0.05e-6 and float(np.std(before)) < 0.1e-6
        assert tr.truth["break_away"] and tr.truth["break_away"][0] > tc
        assert any(m.kind == "tare" and m.noise > 0 for m in tr.marks)
        assert any(
            m.kind == "move" and m.rate > 0 and abs(m.speed - DEFAULT.speed) < 1e-9
            for m in tr.marks
        )
    assert free.truth["loss_of_object"] and not free.truth["obstacle"]
    assert blocked.truth["obstacle"] and not blocked.truth["loss_of_object"]
    to = blocked.truth["obstacle"][0]
    k = int(np.searchsorted(blocked.t, to))
    after = blocked.force_true[k + 300 : k + 600]
    assert float(np.mean(after)) > 2 * float(np.mean(blocked.force_true[k - 3000 : k - 300]))


def test_a_run_the_force_limit_ended_is_scored_only_up_to_it(runs) -> None:  # type: ignore[no-untyped-def]
    blocked = runs["obstacle"]
    assert blocked.status == "aborted" and blocked.ended is not None
    span = window(blocked, "obstacle")
    assert span is not None and span[1] == blocked.ended
    assert float(np.max(blocked.zeroed[blocked.t <= blocked.ended])) <= 1.2 * blocked.force_limit


@dataclass
class _Fixed:
    """A detector set that reports given times."""

    times: dict[str, list[float]]
    events: list[str] = field(default_factory=lambda: ["contact", "obstacle"])

    def found(self, trace, event, lo, hi):  # type: ignore[no-untyped-def]
        return [t for t in self.times.get(event, []) if lo <= t <= hi]


def test_scoring_counts_hits_misses_and_false_alarms(runs) -> None:  # type: ignore[no-untyped-def]
    tr = runs["obstacle"]
    tc, to = tr.truth["contact"][0], tr.truth["obstacle"][0]
    lo, _ = tr.window_times("push")
    s = score([tr], _Fixed({"contact": [lo + 0.001, tc + 0.0015]}), "contact")
    assert (s.truths, s.hits, s.false_alarms) == (1, 1, 1)
    assert s.delays_ms == [pytest.approx(1.5)]
    # a detection after the first hit ends nothing more: that move is over
    s = score([tr], _Fixed({"obstacle": [to + 0.002, to + 0.05]}), "obstacle")
    assert (s.truths, s.hits, s.false_alarms) == (1, 1, 0)
    miss = score([tr], _Fixed({"obstacle": [tc + 0.001]}), "obstacle")
    assert (miss.truths, miss.hits, miss.false_alarms) == (1, 0, 1)
    assert miss.figures()["detection_rate"] == 0.0


def test_the_bench_replays_the_profiles_own_detectors(profile, runs) -> None:  # type: ignore[no-untyped-def]
    tr = runs["free"]
    own = detector_sets(profile)["micropush"]
    assert isinstance(own, BankSet)
    assert score([tr], own, "contact").hits == 1
    deaf = profile.model_copy(deep=True)
    deaf.detectors["contact"] = deaf.detectors["contact"].model_copy(update={"floor": 1e-3})
    assert score([tr], detector_sets(deaf)["micropush"], "contact").hits == 0


def test_free_air_has_no_contact_and_bounds_are_finite(profile, runs) -> None:  # type: ignore[no-untyped-def]
    air = free_air_trace(profile, DEFAULT, 0, 4.0)
    assert not air.truth["contact"] and float(np.max(np.abs(air.force_true))) == 0.0
    span = window(air, "contact")
    assert span is not None and span[1] - span[0] > 3.5
    s = score([air], detector_sets(profile)["micropush"], "contact")
    assert s.truths == 0 and s.false_alarms == 0 and s.minutes > 3.5 / 60
    bounds = physical_bounds([runs["free"], runs["obstacle"]])
    assert len(bounds["contact"]) == 2 and len(bounds["obstacle"]) == 1
    # the blocked push rises past its own recent peaks before the force limit ends it
    assert len(bounds["obstacle_local"]) == 1
    assert all(0 <= b < 50 for v in bounds.values() for b in v)


def test_margin_bound_counts_what_no_one_margin_can_tell_apart(runs) -> None:  # type: ignore[no-untyped-def]
    free, blocked = runs["free"], runs["obstacle"]
    mb = margin_bound([free, blocked])
    assert mb["pushes"] == 2 and mb["errors"] == 0 and mb["margin"] >= 1.0
    # a free push whose force climbs far above its own peaks late in the push looks like
    # an obstacle to any margin that finds the real one
    odd = copy.deepcopy(free)
    tc = free.truth["contact"][0]
    hi = free.window_times("push")[1]
    k = int(np.searchsorted(free.t, hi)) - 50
    assert free.travel[k] - free.travel[int(np.searchsorted(free.t, tc))] > 40e-6
    odd.force_true = free.force_true.copy()
    odd.force_true[k - 200 : k] = np.linspace(0.0, 100e-6, 200)
    worse = margin_bound([odd, blocked])
    assert worse["errors"] == 1 and worse["pushes"] == 2


def test_conditions_by_name_or_written_out() -> None:
    assert condition("stiffness_2") is CONDITIONS["stiffness_2"]
    c = condition("noise=3, speed=0.05 mm/s")
    assert (c.noise, c.speed, c.stiffness) == (3.0, pytest.approx(0.05e-3), 8.0)
    for bad, where in (
        ("bogus", "--conditions"),
        ("noise=0", "--conditions noise"),
        ("speed=-1 mm/s", "--conditions speed"),
        ("speed=3", "--conditions speed"),
        ("colour=red", "--conditions"),
    ):
        with pytest.raises(ConfigError) as err:
            condition(bad)
        assert err.value.issues[0].field == where


@pytest.mark.parametrize("name", sorted(CONDITIONS))
def test_every_rows_free_air_run_is_a_valid_experiment(name: str) -> None:
    cond = CONDITIONS[name]
    raw = free_air_experiment(cond, 4000, 600.0)
    spec = ExperimentSpec.model_validate(raw)
    moves = [s.action for n, s in spec.run.states.items() if n.startswith("leg_")]
    travel = sum(m.distance for m in moves)
    assert travel == pytest.approx(cond.speed * 600.0, rel=1e-6)
    assert max(m.distance for m in moves) <= 1e-3 + 1e-12


def test_a_long_free_air_run_takes_longer_legs_within_the_states_bound() -> None:
    raw = free_air_experiment(CONDITIONS["speed_1"], 0, 3000.0)
    spec = ExperimentSpec.model_validate(raw)
    assert len(spec.run.states) <= MAX_STATES
    legs = [s.action.distance for n, s in spec.run.states.items() if n.startswith("leg_")]
    assert sum(legs) == pytest.approx(3.0, rel=1e-6) and max(legs) > 1e-3


def test_bench_report_contract(profile) -> None:  # type: ignore[no-untyped-def]
    report = bench_detectors(
        [CONDITIONS["default"], condition("noise=3")],
        seeds=1,
        first_seed=5,
        free_air_s=2.0,
        profile=profile,
        throughput=False,
    )
    assert set(report["conditions"]) == {"default", "noise=3"}
    assert report["seeds"] == [5, 5]
    for detectors in report["conditions"].values():
        assert report["paper"] in detectors and report["best"] in detectors
        for events in detectors.values():
            for figures in events.values():
                assert set(figures) == {
                    "detection_rate",
                    "false_alarms_per_min",
                    "delay_ms_median",
                    "delay_ms_p95",
                }
        best = detectors[report["best"]]
        assert best["contact"]["detection_rate"] == 1.0
    assert set(report["worst"]) >= {"contact", "obstacle"}
    for w in report["worst"].values():
        assert set(w) == {"detection_rate", "false_alarms_per_min", "delay_ms_p95", "condition"}
        assert w["condition"] in report["conditions"]
    with pytest.raises(ConfigError):
        bench_detectors([], profile=profile)


@pytest.mark.parametrize(
    "argv",
    [
        ["--conditions", "bogus"],
        ["--conditions", ""],
        ["--conditions", "noise=-2"],
        ["--conditions", "default", "--seeds", "0"],
        ["--free-air", "-1"],
        ["--conditions", "speed_1", "--free-air", "1e5"],
    ],
)
def test_cli_bench_detectors_bad_input(argv, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    assert main(["bench", "detectors", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("command line: --")


def test_cli_bench_detectors_json_last_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(
            [
                "bench",
                "detectors",
                "--conditions",
                "default",
                "--json",
                "--seeds",
                "1",
                "--free-air",
                "2",
                "--jobs",
                "1",
            ]
        )
        == 0
    )
    last = capsys.readouterr().out.strip().splitlines()[-1]
    report = json.loads(last)
    assert {"paper", "best", "conditions", "worst", "throughput_samples_per_s"} <= set(report)
    assert report["throughput_samples_per_s"]["array"] > 0


def test_false_alarm_upper_limit() -> None:
    # none seen in 3 min: rate below 3.0/3 per min with 95 % confidence (the "rule of three")
    assert false_alarm_upper95(0, 3.0) == pytest.approx(-math.log(0.05) / 3.0, rel=1e-9)
    assert false_alarm_upper95(4, 10.0) > 0.4
    assert math.isnan(false_alarm_upper95(0, 0.0))


def test_score_of_nothing_is_nan() -> None:
    f = Score().figures()
    assert math.isnan(f["detection_rate"]) and math.isnan(f["false_alarms_per_min"])


def test_runs_are_cached_by_what_can_change_them(profile) -> None:  # type: ignore[no-untyped-def]
    from micropush.bench.traces import _cache_key

    def key(p):  # type: ignore[no-untyped-def]
        return _cache_key(DEFAULT, "free", 1, "None", p)

    other = profile.model_copy(deep=True)
    # an obstacle setting changes no run: its events end no bench move
    other.detectors["obstacle"] = other.detectors["obstacle"].model_copy(update={"margin": 1.5})
    assert key(other) == key(profile)
    # a contact setting does: while a detector holds a contact the drift is not tracked
    other.detectors["obstacle"] = other.detectors["obstacle"].model_copy(update={"k_sigma": 9.0})
    assert key(other) != key(profile)
    slower = profile.model_copy(deep=True)
    slower.baseline.tau = 1.0
    assert key(slower) != key(profile)


def test_offset_hidden_losses_count_misses_read_through_a_drifted_zero(profile, runs) -> None:  # type: ignore[no-untyped-def]
    free = runs["free"]
    own = detector_sets(profile)["micropush"]
    assert free.loss_from
    clean = offset_hidden_losses([free], own, 2.0)
    assert clean == {"missed": 0, "missed_offset": 0, "false": 0, "false_offset": 0, "k_zero": 2.0}
    # the same run read through a zero that drifted 0.5 uN during the contact: the lost
    # part reads as 0.5 uN, more than the loss detector's release level plus twice the
    # stated drift over a few seconds; the loss is missed, and the drift hid it
    drifted = copy.deepcopy(free)
    k0 = int(np.searchsorted(free.t, free.truth["contact"][0]))
    drifted.force = free.force.copy()
    drifted.force[k0:] += np.linspace(0.0, 0.5e-6, len(free.t) - k0)
    t_in = free.loss_from[0] - free.truth["contact"][0]
    assert 2.0 * free.facts.drift_N_per_sqrt_s * math.sqrt(t_in) < 0.2e-6
    got = offset_hidden_losses([drifted], detector_sets(profile)["micropush"], 2.0)
    assert got["missed"] == len(free.loss_from) and got["missed_offset"] == got["missed"]
    # an allowance wide enough for that drift: still missed, but not by the drift
    wide = offset_hidden_losses([drifted], detector_sets(profile)["micropush"], 1e3)
    assert wide["missed"] == got["missed"] and wide["missed_offset"] == 0
    # and a zero drifted down as far: the push reads as no force, a false loss early in
    # the contact, which the drift explains
    down = copy.deepcopy(free)
    down.force = free.force.copy()
    down.force[k0:] -= np.linspace(0.0, 5e-6, len(free.t) - k0)
    early = offset_hidden_losses([down], detector_sets(profile)["micropush"], 2.0)
    assert early["false"] >= 1 and early["false_offset"] == early["false"]


def test_release_bound_counts_what_no_one_release_rule_can_tell_apart(runs) -> None:  # type: ignore[no-untyped-def]
    free, blocked = runs["free"], runs["obstacle"]
    rb = release_bound([free, blocked])
    assert rb["pushes"] == 2 and rb["errors"] == 0
    # a push read through an offset of 0.6 uN from its touch on, so that its lost part
    # reads 0.6 uN, and a push into the reference at a steady 0.3 uN: a rule
    # low enough for the second misses the loss, one high enough for the loss takes the
    # second push for one
    lost = copy.deepcopy(free)
    k = int(np.searchsorted(free.t, free.truth["contact"][0]))
    lost.force = free.force.copy()
    lost.force[k:] += 0.6e-6
    light = copy.deepcopy(blocked)
    k0 = int(np.searchsorted(blocked.t, blocked.truth["contact"][0]))
    light.force, light.force_true = blocked.force.copy(), blocked.force_true.copy()
    light.force[k0:] = blocked.zero[k0:] + 0.3e-6
    light.force_true[k0:] = 0.3e-6
    assert release_bound([lost, blocked])["errors"] == 0
    assert release_bound([free, light])["errors"] == 0
    assert release_bound([lost, light])["errors"] == 1
