"""Fixtures shared by the whole suite."""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Callable, Iterator
from typing import Any, ClassVar, Literal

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


@pytest.fixture
def serve() -> Callable[..., contextlib.AbstractContextManager[ProfileSpec]]:
    """``with serve(profile, experiment, seed=3) as served:`` ``profile`` pointed at an
    emulator of its rig for as long as the block runs: a PI profile at a GCS2 emulator on
    a free port of 127.0.0.1, a realtime-target profile at a target emulator playing
    ``experiment``'s scene on a virtual CAN channel of its own (one process, so its
    heartbeat timeout is relaxed to 200 ms); a simulated profile as it is."""

    @contextlib.contextmanager
    def served(profile: ProfileSpec, experiment: Any, seed: int = 3) -> Iterator[ProfileSpec]:
        if profile.kind == "pi":
            from micropush.hardware.pi.emulator import GcsEmulator

            with GcsEmulator(0) as emu:
                c = profile.controller.model_copy(update={"port": emu.port})  # type: ignore[attr-defined]
                yield profile.model_copy(update={"controller": c})
        elif profile.kind == "rt":
            import can

            from micropush.hardware.rt.target import TargetEmulator

            channel = f"served-{uuid.uuid4().hex}"
            link = profile.can.model_copy(  # type: ignore[attr-defined]
                update={"interface": "virtual", "channel": channel, "host": None, "port": None}
            )
            beat = profile.heartbeat.model_copy(update={"timeout": 0.2})  # type: ignore[attr-defined]
            local = profile.model_copy(update={"can": link, "heartbeat": beat})
            bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)
            try:
                with TargetEmulator(bus, local, experiment, seed=seed):  # type: ignore[arg-type]
                    yield local
            finally:
                bus.shutdown()
        else:
            yield profile

    return served
