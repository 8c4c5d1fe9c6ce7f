"""Fixtures of the PI GCS tests: an emulator on a free port of 127.0.0.1, a client of it,
and a check that a test leaves no thread or socket behind."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from micropush.hardware.pi import GcsClient
from micropush.hardware.pi.emulator import GcsEmulator

#: The answer timeout of the test clients, s: long against a local round trip (< 1 ms),
#: short enough that a refused query (which waits it out) stays cheap.
TIMEOUT_S = 0.3

_FD_DIR = Path("/proc/self/fd")


def _sockets() -> set[str]:
    found = set()
    for fd in os.listdir(_FD_DIR):
        try:
            target = os.readlink(_FD_DIR / fd)
        except OSError:
            continue
        if target.startswith("socket:"):
            found.add(target)
    return found


@pytest.fixture(autouse=True)
def leaves_nothing_behind() -> Iterator[None]:
    """Fail a test that leaves a thread running or a socket open."""
    threads = set(threading.enumerate())
    sockets = _sockets() if _FD_DIR.is_dir() else set()
    yield
    leaked = [t.name for t in threading.enumerate() if t not in threads and t.is_alive()]
    assert not leaked, f"threads left running: {leaked}"
    if _FD_DIR.is_dir():
        left = _sockets() - sockets
        assert not left, f"sockets left open: {sorted(left)}"


@pytest.fixture
def emulator() -> Iterator[GcsEmulator]:
    """An emulator serving a free port of 127.0.0.1, stopped after the test."""
    with GcsEmulator(0) as emu:
        yield emu


@pytest.fixture
def client(emulator: GcsEmulator) -> Iterator[GcsClient]:
    """A client of :func:`emulator` over TCP, closed after the test."""
    with GcsClient.tcp("127.0.0.1", emulator.port, timeout_s=TIMEOUT_S) as c:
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
