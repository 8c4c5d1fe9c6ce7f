"""Benchmarks and reproductions: long measurements behind ``micropush bench`` and
``micropush reproduce``; the test suite runs short versions of them."""

from micropush.bench.pushes import PushStats, force_statistics, push_sequence, reproduce_forces
from micropush.bench.sim import bench_sim

__all__ = ["PushStats", "bench_sim", "force_statistics", "push_sequence", "reproduce_forces"]
