"""``micropush bench rig`` and ``micropush bench profiles``, run short."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from micropush.bench.rig import bench_profiles
from micropush.cli import main
from micropush.errors import MicropushError
from micropush.resources import builtin_file

pytestmark = pytest.mark.timing


def test_bench_rig_json(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["bench", "rig", "--n", "20", "--moves", "1", "--seconds", "0.5", "--json"]
    assert main(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    figures = json.loads(lines[-1])
    assert set(figures) == {"virtual", "tcp"}
    for link in figures.values():
        for key in ("command_latency", "answer_latency"):
            assert link[key]["n"] == 20
            assert 0 < link[key]["median_ms"] <= link[key]["p99_ms"]
        assert link["event_latency"]["n"] >= 1  # the move met the part
        assert link["event_to_stop_samples"]["n"] == 1
        assert 0 <= link["event_to_stop_samples"]["max"] <= 2
        assert link["telemetry"]["samples"] >= 500 and link["telemetry"]["lost"] == 0
    assert any(line.startswith("tcp      command_latency") for line in lines)


def test_bench_profiles_runs_the_experiment_on_each_profile() -> None:
    figures = bench_profiles("push_once", runs=1, first_seed=3)
    assert figures["seeds"] == [3, 3]
    rows = figures["rows"]
    assert [r["profile"] for r in rows] == ["simulated", "pi_p611_e727", "rt_target_can"]
    assert {r["macro"] for r in rows} == {"its own run"}
    for row in rows:
        assert row["runs"] == 1 and len(row["statuses"]) == 1
        assert row["statuses"][0] in ("succeeded", "failed", "aborted")
        assert row["success_rate"] == row["succeeded"] / row["runs"]
        assert (row["reasons"] == {}) == (row["statuses"] == ["succeeded"])


def test_bench_profiles_runs_each_macro_asked_for_on_each_profile() -> None:
    figures = bench_profiles("push_once", runs=1, first_seed=4, macros=("approach_push_retract",))
    assert [(r["profile"], r["macro"]) for r in figures["rows"]] == [
        (p, "approach_push_retract") for p in ("simulated", "pi_p611_e727", "rt_target_can")
    ]
    why = {r["profile"]: r["reasons"] for r in figures["rows"] if r["reasons"]}
    assert all(r["statuses"] == ["succeeded"] for r in figures["rows"]), why
    with pytest.raises(MicropushError, match="no_such_macro"):
        bench_profiles("push_once", runs=1, macros=("no_such_macro",))


def test_the_two_process_target_keeps_its_heartbeat_on_a_busy_machine() -> None:
    # a busy process per core: a world thread of lower priority than the link, preempted
    # while it held the interpreter, held the target's heartbeat up and aborted every run
    figures = bench_profiles("push_once", runs=2, profiles=("rt_target_can",), load=2)
    assert figures["load"] == 2
    (row,) = figures["rows"]
    assert row["profile"] == "rt_target_can"
    assert row["statuses"] == ["succeeded", "succeeded"], row


def test_bench_profiles_refuses_what_it_cannot_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "profiles", "--profile", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "command line: --profile: invalid choice: 'nope' "
        "(choose from 'simulated', 'pi_p611_e727', 'rt_target_can')"
    ]
    assert main(["bench", "profiles", "--load", "-1"]) == 2
    assert "command line: --load: expected at least 0 busy processes" in capsys.readouterr().err
    with pytest.raises(ValueError, match="profiles"):
        bench_profiles("push_once", runs=1, profiles=())


def test_bench_profiles_says_why_a_run_did_not_succeed(tmp_path: Path) -> None:
    text = builtin_file("experiments", "push_once").read_text()  # type: ignore[union-attr]
    goal = 'goal:\n  x: "0 um"\n  y: "300 um"'
    assert goal in text
    path = tmp_path / "far_goal.yaml"
    path.write_text(text.replace(goal, goal.replace("300 um", "900 um")))  # past the push
    figures = bench_profiles(str(path), runs=1, first_seed=2, profiles=("simulated",))
    (row,) = figures["rows"]
    assert row["statuses"] == ["failed"]
    assert list(row["reasons"]) == ["2"] and "goal" in row["reasons"]["2"], row
