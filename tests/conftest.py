"""Fixtures shared by the whole suite."""

from __future__ import annotations

from collections.abc import Iterator
from typing import ClassVar, Literal

import pytest

from micropush.hardware import registry
from micropush.spec.profile import ProfileSpec


class GhostProfileSpec(ProfileSpec):
    """A kind whose driver is not installed (a lab's package that is missing)."""

    kind: Literal["ghost"]

    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset({"stage", "force", "device_guard"})


@pytest.fixture
def ghost_kind(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """A known profile kind, ``ghost``, whose driver module cannot be found."""
    entry = registry.Backend("ghost", GhostProfileSpec, "micropush_ghost_driver.rig:GhostRig")
    monkeypatch.setitem(registry.BUILTIN, "ghost", entry)
    registry.backends.cache_clear()
    yield "ghost"
    registry.backends.cache_clear()
