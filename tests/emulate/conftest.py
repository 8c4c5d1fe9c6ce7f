"""Tests of the wire-level emulators; each is checked for a thread, socket, bus or child
process left behind."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _leaves_nothing_behind(no_leaks: None) -> None:
    """Every test here is checked for leaks (the suite's ``no_leaks``)."""
