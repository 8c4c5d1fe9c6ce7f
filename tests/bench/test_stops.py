"""A short run of the stops benchmark: device guards stop within the latency, host guards
at the end of the block, and the JSON contract."""

from __future__ import annotations

import json

import pytest

from micropush.bench.stops import bench_stops, public
from micropush.cli import main


@pytest.fixture(scope="module")
def report() -> dict:  # type: ignore[type-arg]
    return bench_stops(seeds=2)


def test_device_guards_stop_within_their_latency(report: dict) -> None:  # type: ignore[type-arg]
    device, host = report["device"], report["host"]
    assert device["runs"] == host["runs"] == 2
    # 1 sample of latency and 1 of deceleration from 0.2 mm/s at 1 m/s**2
    assert device["stop_latency_ms_p95"] == pytest.approx(0.2)
    assert device["reference_displacement_um_max"] <= 0.5
    assert device["over_force_limit"] == 0
    # the host learns of the event at the end of a 50 ms block, then the 1 ms link
    assert 1.1 <= host["stop_latency_ms_p95"] <= 51.2
    assert host["overtravel_um_p95"] > device["overtravel_um_p95"]


def test_json_last_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "stops", "--seeds", "1", "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith("push_until_obstacle, 1 seeds per site")
    last = json.loads(out[-1])
    keys = {
        "runs",
        "stop_latency_ms_p95",
        "overtravel_um_p95",
        "reference_displacement_um_max",
        "max_force_uN",
        "over_force_limit",
    }
    assert set(last) == {"device", "host"}
    assert all(set(r) == keys for r in last.values())
    assert public({"device": {"runs": 1, "_x": 2}}) == {"device": {"runs": 1}}


def test_zero_seeds_is_a_user_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "stops", "--seeds", "0"]) == 2
    assert capsys.readouterr().err.strip() == "command line: --seeds: expected at least 1 seed"
