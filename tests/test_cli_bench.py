"""Tests of ``micropush bench sim``: it runs and ends with a JSON line of figures; bench
and reproduce arguments out of range are one located line."""

from __future__ import annotations

import json

import pytest

from micropush.cli import main


def test_bench_sim_json(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["bench", "sim", "--json", "--runs", "1", "--duration", "0.5"])
    out, err = capsys.readouterr()
    assert status == 0, err
    lines = [line for line in out.splitlines() if line.strip()]
    figures = json.loads(lines[-1])
    assert isinstance(figures, dict)
    factor = figures["realtime_factor"]
    assert isinstance(factor, float) and factor > 0
    assert figures["virtual_s"] == pytest.approx(0.5)
    assert figures["runs"] == 1
    # The human-readable lines above say the same.
    assert any(line.startswith("realtime_factor:") for line in lines[:-1])


def test_bench_sim_without_json_prints_no_json(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["bench", "sim", "--runs", "1", "--duration", "0.2"])
    out, _ = capsys.readouterr()
    assert status == 0
    last = out.strip().splitlines()[-1]
    with pytest.raises(json.JSONDecodeError):
        json.loads(last)


def test_bench_unknown_target_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "nosuch"]) == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["bench", "sim", "--runs", "0"], "command line: --runs: expected at least 1 run"),
        (
            ["bench", "sim", "--duration", "nan"],
            "command line: --duration: expected a finite number of seconds > 0",
        ),
        (
            ["bench", "sim", "--duration", "-1"],
            "command line: --duration: expected a finite number of seconds > 0",
        ),
        (
            ["reproduce", "forces", "--seeds", "0"],
            "command line: --seeds: expected at least 1 seed",
        ),
        (
            ["bench", "detectors", "--seeds", "-3"],
            "command line: --seeds: expected at least 1 seed",
        ),
        (
            ["bench", "stops", "--first-seed", "-1"],
            "command line: --first-seed: expected a seed >= 0",
        ),
        (
            ["bench", "detectors", "--first-seed", "-1"],
            "command line: --first-seed: expected a seed >= 0",
        ),
        (["bench", "interrupt", "--runs", "0"], "command line: --runs: expected at least 1 run"),
        (["bench", "fuzz", "--n", "0"], "command line: --n: expected at least 1 input"),
        (["detect", "x.csv", "--tare", "-1 ms"], "command line: --tare: expected a duration > 0"),
        (
            ["detect", "x.csv", "--speed", "-1 mm/s"],
            "command line: --speed: expected a speed >= 0",
        ),
    ],
)
def test_bench_arguments_out_of_range_are_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], args: list[str], line: str
) -> None:
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    assert (out + err).strip().splitlines() == [line]


@pytest.mark.parametrize(
    ("args", "takes"),
    [
        (
            ["bench", "sim", "--moves", "3", "--macro", "x", "--free-air", "5", "--load", "4"],
            "bench sim takes --runs, --duration, --json",
        ),
        (["bench", "stops", "--runs", "3"], "bench stops takes --seeds, --first-seed, --json"),
        (["bench", "stream", "--n", "3"], "bench stream takes --profile, --first-seed, --json"),
        (["reproduce", "forces", "--jobs", "2"], "reproduce forces takes --seeds, --json"),
    ],
)
def test_an_option_a_benchmark_does_not_take_is_refused_in_one_line(
    capsys: pytest.CaptureFixture[str], args: list[str], takes: str
) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unrecognized arguments" in err[0] and err[0].endswith(f"({takes})")


def test_each_benchmark_has_a_sub_command_with_its_own_help(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from micropush.bench.commands import BENCHMARKS, REPRODUCTIONS

    for command, table in (("bench", BENCHMARKS), ("reproduce", REPRODUCTIONS)):
        for name in table:
            assert main([command, name, "--help"]) == 0
            out = capsys.readouterr().out
            assert out.startswith(f"usage: micropush {command} {name}")
