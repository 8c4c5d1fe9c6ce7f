"""Fixtures of the realtime-target tests: a fresh virtual CAN channel, a check that a test
leaves no bus, thread, socket or child process behind, and a target emulator with a host
profile on that channel (one process)."""

from __future__ import annotations

import os
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import can
import can.interfaces.virtual
import pytest

from micropush.hardware.rt.target import TargetEmulator
from micropush.loader import load_experiment, resolve_profile
from micropush.spec.profile import HeartbeatSpec, RtProfileSpec

#: The repository (its experiments and profiles).
ROOT = Path(__file__).resolve().parents[3]

PROC_SELF = Path("/proc/self")


def _socket_fds() -> set[str]:
    """Open file descriptors of this process that are sockets (Linux)."""
    found = set()
    for fd in (PROC_SELF / "fd").iterdir():
        try:
            if os.readlink(fd).startswith("socket:"):
                found.add(fd.name)
        except OSError:
            continue
    return found


def _children() -> set[int]:
    """Child process ids of this process (Linux)."""
    pids: set[int] = set()
    for task in (PROC_SELF / "task").iterdir():
        try:
            pids.update(int(p) for p in (task / "children").read_text().split())
        except OSError:
            continue
    return pids


@pytest.fixture(autouse=True)
def no_leaks() -> Iterator[None]:
    """Fail a test that leaves a virtual CAN channel open, a thread running, a socket open
    or a child process alive (threads get up to 2 s to end)."""
    linux = (PROC_SELF / "fd").is_dir()
    channels = set(can.interfaces.virtual.channels)
    threads = set(threading.enumerate())
    sockets = _socket_fds() if linux else set()
    children = _children() if linux else set()
    yield
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline and set(threading.enumerate()) - threads:
        time.sleep(0.01)
    left_threads = sorted(t.name for t in set(threading.enumerate()) - threads)
    left_channels = sorted(map(str, set(can.interfaces.virtual.channels) - channels))
    left_sockets = sorted(_socket_fds() - sockets) if linux else []
    left_children = sorted(_children() - children) if linux else []
    assert not left_channels, f"virtual CAN channels left open: {left_channels}"
    assert not left_threads, f"threads left running: {left_threads}"
    assert not left_sockets, f"sockets left open (fds): {left_sockets}"
    assert not left_children, f"child processes left: {left_children}"


@pytest.fixture
def channel() -> str:
    """A virtual CAN channel name no other test uses."""
    return f"micropush-test-{uuid.uuid4().hex}"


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
