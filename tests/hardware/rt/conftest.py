"""Fixtures of the realtime-target tests: a fresh virtual CAN channel, and a check that a
test leaves no bus, thread, socket or child process behind."""

from __future__ import annotations

import os
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import can
import can.interfaces.virtual
import pytest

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
