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
