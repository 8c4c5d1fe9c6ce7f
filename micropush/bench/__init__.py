"""Benchmarks and reproductions: long measurements behind ``micropush bench`` and
``micropush reproduce``; the test suite runs short versions of them."""
