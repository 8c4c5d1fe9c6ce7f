"""Benchmarks and reproductions: long measurements behind ``micropush bench`` and
``micropush reproduce`` (their command line: :mod:`micropush.bench.commands`); the test
suite runs short versions of them.

The benchmarks load the simulator when first asked for, so that the command line,
which imports :mod:`micropush.bench.commands`, starts fast.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["PushStats", "bench_sim", "force_statistics", "push_sequence", "reproduce_forces"]

_LAZY = {
    "PushStats": "micropush.bench.pushes",
    "force_statistics": "micropush.bench.pushes",
    "push_sequence": "micropush.bench.pushes",
    "reproduce_forces": "micropush.bench.pushes",
    "bench_sim": "micropush.bench.sim",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'micropush.bench' has no attribute {name!r}")
