"""Fixtures of the realtime-target tests: a target emulator with a host profile on a fresh
virtual CAN channel (one process); every test is checked for a bus, thread, socket or
child process left behind."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import can
import can.interfaces.virtual
import pytest
from repo_paths import REPO

from micropush.emulate.rt_target import TargetEmulator
from micropush.loader import load_experiment, resolve_profile
from micropush.spec.profile import HeartbeatSpec, RtProfileSpec

#: The repository (its experiments and profiles).
ROOT = REPO.root


@pytest.fixture(autouse=True)
def _leaves_nothing_behind(no_leaks: None) -> None:
    """Every test here is checked for leaks (the suite's ``no_leaks``)."""


@pytest.fixture(scope="session")
def push_once() -> Any:
    """The ``push_once`` experiment (its scene is the emulated target's world)."""
    return load_experiment(ROOT / "experiments" / "push_once.yaml")


def virtual_profile(channel: str, heartbeat: HeartbeatSpec | None = None) -> RtProfileSpec:
    """The built-in ``rt_target_can`` profile on the virtual CAN ``channel`` (no socketcand
    server), with ``heartbeat`` in place of its own if given."""
    p = resolve_profile("rt_target_can")
    assert isinstance(p, RtProfileSpec)
    link = p.can.model_copy(
        update={"interface": "virtual", "channel": channel, "host": None, "port": None}
    )
    update: dict[str, Any] = {"can": link}
    if heartbeat is not None:
        update["heartbeat"] = heartbeat
    return p.model_copy(update=update)


#: Heartbeats of the one-process tests. Emulator and host share one interpreter on the
#: virtual bus, so a thread of either side can wait for the GIL for longer than the
#: built-in 15 ms while the other side's threads run: 15 ms would stop healthy runs now
#: and then. The two-process tests (and the heartbeat test) keep the built-in timeout.
ONE_PROCESS_HEARTBEAT = HeartbeatSpec.model_validate({"period": "5 ms", "timeout": "200 ms"})


@pytest.fixture
def rt_profile(channel: str) -> RtProfileSpec:
    """``rt_target_can`` on a fresh virtual channel with the one-process heartbeat timeout
    (:data:`ONE_PROCESS_HEARTBEAT`: 200 ms, see there why)."""
    return virtual_profile(channel, ONE_PROCESS_HEARTBEAT)


@pytest.fixture
def emulate() -> Iterator[Callable[..., TargetEmulator]]:
    """``emulate(profile, experiment, seed=0)``: a running target emulator on the virtual
    channel of ``profile`` (on a bus of its own); stopped and its bus shut down after the
    test."""
    started: list[tuple[TargetEmulator, can.BusABC]] = []

    def start(profile: RtProfileSpec, experiment: Any, *, seed: int = 0) -> TargetEmulator:
        bus = can.Bus(interface="virtual", channel=profile.can.channel, ignore_config=True)
        emulator = TargetEmulator(bus, profile, experiment, seed=seed)
        started.append((emulator, bus))
        return emulator.start()

    yield start
    for emulator, bus in reversed(started):
        try:
            emulator.stop()
        finally:
            bus.shutdown()


@pytest.fixture
def rt_profile_15ms(channel: str) -> RtProfileSpec:
    """``rt_target_can`` on a fresh virtual channel with its own heartbeats (5 ms, 15 ms)."""
    return virtual_profile(channel)
