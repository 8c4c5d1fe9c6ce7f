"""Fixtures shared by the whole suite."""

from __future__ import annotations

import contextlib
import os
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, ClassVar, Literal

import can
import can.interfaces.virtual
import pytest

from micropush.hardware import registry
from micropush.spec.profile import ProfileSpec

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


@pytest.fixture
def no_leaks() -> Iterator[None]:
    """Fail a test that leaves a virtual CAN channel open, a thread running, a socket open
    or a child process alive (threads get up to 2 s to end). Directories whose tests
    start services use it for every test (an autouse fixture of their conftest)."""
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


#: The answer timeout of the GCS test clients, s: long against a local round trip
#: (< 1 ms), short enough that a refused query (which waits it out) stays cheap.
GCS_TIMEOUT_S = 0.3


@pytest.fixture
def emulator() -> Iterator[Any]:
    """An emulated PI controller serving a free port of 127.0.0.1, stopped after the test."""
    from micropush.emulate.pi_gcs import GcsEmulator

    with GcsEmulator(0) as emu:
        yield emu


@pytest.fixture
def client(emulator: Any) -> Iterator[Any]:
    """A GCS client of :func:`emulator` over TCP, closed after the test."""
    from micropush.hardware.pi import GcsClient

    with GcsClient.tcp("127.0.0.1", emulator.port, timeout_s=GCS_TIMEOUT_S) as c:
        yield c


@pytest.fixture
def wait() -> Callable[..., float]:
    """``wait(predicate, timeout_s=2.0)``: poll until true; the time it took, s."""

    def wait(predicate: Callable[[], bool], timeout_s: float = 2.0) -> float:
        start = time.monotonic()
        while not predicate():
            if time.monotonic() - start > timeout_s:
                raise AssertionError(f"not true within {timeout_s} s")
            time.sleep(0.0005)
        return time.monotonic() - start

    return wait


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
            from micropush.emulate.pi_gcs import GcsEmulator

            with GcsEmulator(0) as emu:
                c = profile.controller.model_copy(update={"port": emu.port})  # type: ignore[attr-defined]
                yield profile.model_copy(update={"controller": c})
        elif profile.kind == "rt":
            import can

            from micropush.emulate.rt_target import TargetEmulator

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
