"""Mutated shipped YAML files are accepted or refused (exit 0 or 2), never crash, and are
decided within the time limit; ``micropush bench fuzz`` runs the same long."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from micropush.bench.fuzz import TIME_LIMIT_S, decide, mutate, shipped_files, warm_up
from micropush.cli import main

pytestmark = pytest.mark.timing

FILES = shipped_files()


@pytest.fixture(scope="module", autouse=True)
def _kernels_loaded() -> None:
    warm_up(main)  # a fresh install compiles the simulator here, not inside a timed input


def test_every_kind_of_shipped_file_is_fuzzed() -> None:
    names = {p.parent.name for p in FILES}
    assert names == {"experiments", "macros", "hardware_profiles"}


@settings(
    max_examples=120,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(source=st.sampled_from(FILES), rng=st.randoms(use_true_random=False))
def test_a_mutated_file_is_decided_cleanly(
    tmp_path: Path, source: Path, rng: random.Random
) -> None:
    path = tmp_path / source.name
    path.write_bytes(mutate(source, rng))
    verdict = decide(path, main)
    assert verdict.status in (0, 2), verdict.output
    assert not verdict.traceback, verdict.output
    assert verdict.seconds <= TIME_LIMIT_S, verdict.output


def test_an_unchanged_shipped_file_validates(tmp_path: Path) -> None:
    for source in FILES:
        assert decide(source, main).status == 0, source


def test_a_hang_is_a_verdict_not_a_hang() -> None:
    import time

    verdict = decide(FILES[0], lambda _argv: time.sleep(30) or 0, hang_after_s=0.2)
    assert verdict.status == -1 and not verdict.ok
    assert "undecided after 0.2 s" in verdict.output


def test_bench_fuzz_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "fuzz", "--n", "8", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert figures["inputs"] == 8
    assert set(figures) >= {"inputs", "tracebacks", "exit3", "max_s", "max_rss_mb"}
    assert figures["tracebacks"] == figures["exit3"] == 0
