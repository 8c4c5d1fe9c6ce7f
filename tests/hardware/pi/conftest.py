"""The PI GCS tests start an emulated controller on 127.0.0.1 (the ``emulator`` and
``client`` fixtures of the suite's conftest) and must leave no thread or socket behind."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _leaves_nothing_behind(no_leaks: None) -> None:
    """Every test here is checked for leaks (the suite's ``no_leaks``)."""
