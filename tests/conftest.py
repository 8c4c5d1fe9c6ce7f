"""Fixtures shared by the whole suite, and how it runs the tests that depend on timing.

A test that depends on wall-clock timing or on an idle machine (an emulator paced to
the clock, a heartbeat timeout, a benchmark under load) carries the ``timing`` marker:
a module's ``pytestmark``, or, for a test run on every built-in profile, its run on a
profile whose rig is paced to the wall clock (PI, the realtime target), which is marked
here. The suite runs them last, as a step of their own. A timing test that fails is run
again, up to :data:`TIMING_RERUNS` times (pytest-rerunfailures): the step fails only when
every attempt fails, which a broken behaviour does every time and a machine's passing
stall does not. Every failed attempt is reported with the timing it saw: how long it took
and the machine's load before and after it (``timing seen`` in its report, and a summary
at the end of the run).
"""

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
from repo_paths import REPO, RepoPaths

from micropush.hardware import registry
from micropush.spec.profile import ProfileSpec

#: How often a failed timing test is run again before its failure counts.
TIMING_RERUNS = 2

#: Built-in profiles whose rigs run against the wall clock (their emulators' pace).
WALL_CLOCK_PROFILES = frozenset({"pi_p611_e727", "rt_target_can"})

_TIMING_FAILURES: list[tuple[str, str]] = []


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "timing: depends on wall-clock timing or an idle machine; runs last, a failure "
        "reported with the timing it saw",
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark a test's runs on wall-clock profiles ``timing``, and run every ``timing``
    test after the others (a stable order within each step)."""
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is not None and WALL_CLOCK_PROFILES & {
            v for v in callspec.params.values() if isinstance(v, str)
        }:
            item.add_marker(pytest.mark.timing)
    for item in items:
        if item.get_closest_marker("timing") is not None:
            item.add_marker(pytest.mark.flaky(reruns=TIMING_RERUNS))
    items.sort(key=lambda item: item.get_closest_marker("timing") is not None)


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """A failed ``timing`` test's report says how long it took and how busy the machine
    was before and after it."""
    if call.when == "setup" and item.get_closest_marker("timing") is not None:
        item.stash[_LOAD_BEFORE] = _load()
    outcome = yield
    report = outcome.get_result()
    failed = report.failed or report.outcome == "rerun"
    if failed and call.excinfo is not None and item.get_closest_marker("timing") is not None:
        seen = (
            f"{report.when} took {call.duration:.3f} s; before: "
            f"{item.stash.get(_LOAD_BEFORE, 'unknown')}; after: {_load()}"
        )
        report.sections.append(("timing seen", seen))
        _TIMING_FAILURES.append((item.nodeid, seen))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """After the run: the ``timing`` tests that failed, each with the timing it saw."""
    if not _TIMING_FAILURES:
        return
    terminalreporter.section(
        "timing-dependent tests that failed an attempt, with the timing seen (an attempt "
        "that failed was run again; the run fails only where every attempt failed)"
    )
    for nodeid, seen in _TIMING_FAILURES:
        terminalreporter.write_line(f"{nodeid}: {seen}")


_LOAD_BEFORE = pytest.StashKey[str]()


@pytest.fixture(scope="session")
def repo() -> RepoPaths:
    """The repository's paths (:data:`repo_paths.REPO`)."""
    return REPO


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
