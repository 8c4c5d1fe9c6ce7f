"""Short versions of ``micropush bench interrupt`` and ``micropush bench diskfull``."""

from __future__ import annotations

import pytest

from micropush.bench.faults import bench_disk_full, bench_interrupt

pytestmark = pytest.mark.timing


def test_bench_interrupt_short() -> None:
    figures = bench_interrupt(runs=2, seed=5)
    assert figures["runs"] == 2
    assert figures["passed"] == 2, figures["failures"]
    assert figures["shutdown_s_max"] is not None and figures["shutdown_s_max"] > 0


def test_bench_disk_full_short() -> None:
    figures = bench_disk_full(runs=2, seed=5)
    assert figures["runs"] == 2
    assert figures["crashes"] == 0
    assert figures["passed"] == 2, figures["failures"]
