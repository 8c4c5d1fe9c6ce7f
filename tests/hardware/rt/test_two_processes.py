"""The target emulator in a process of its own (``micropush emulate rt-target``), served
over socketcand on 127.0.0.1, and the host in this one (``micropush run`` and
``micropush check-profile`` through :func:`micropush.cli.main`). Each side has an
interpreter of its own here, so the profile keeps its built-in heartbeat: 5 ms, 15 ms.
"""

from __future__ import annotations

import json
import re
import selectors
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from micropush.cli import main
from micropush.hardware.rt.heartbeat import KICK_TIMEOUT_S
from micropush.record import read_signals, read_summary

from .conftest import ROOT

pytestmark = pytest.mark.timing

PUSH_ONCE = ROOT / "experiments" / "push_once.yaml"
LISTENING = re.compile(r"rt-target emulator listening on 127\.0\.0\.1:(\d+) \(socketcand, .*\)")
#: How long the emulator may take to start: imports, then its fast loop's kernels.
START_S = 30.0


class Emulator:
    """``micropush emulate rt-target --port 0`` as a child process: ``port`` is where it
    listens, once it says so."""

    def __init__(self, process: subprocess.Popen[str]) -> None:
        self.process = process
        out = process.stdout
        assert out is not None
        with selectors.DefaultSelector() as sel:
            sel.register(out, selectors.EVENT_READ)
            if not sel.select(START_S):
                raise AssertionError(f"the emulator printed nothing within {START_S:g} s")
        line = out.readline().strip()
        match = LISTENING.fullmatch(line)
        assert match, f"unexpected first line {line!r}"
        self.port = int(match.group(1))

    def end(self) -> tuple[int, str]:
        """Wait for the process to end (kill it after 10 s); its status and stderr."""
        try:
            _, err = self.process.communicate(timeout=10.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            _, err = self.process.communicate()
        return self.process.returncode, err


@pytest.fixture
def emulator() -> Iterator[Emulator]:
    """An emulator process on a free port; killed after the test if still running."""
    process = subprocess.Popen(
        [sys.executable, "-m", "micropush", "emulate", "rt-target", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        yield Emulator(process)
    finally:
        if process.poll() is None:
            process.kill()
        process.communicate()


def profile_for(tmp_path: Path, port: int) -> Path:
    """A copy of the built-in ``rt_target_can`` profile pointing at ``port``."""
    text = (ROOT / "hardware_profiles" / "rt_target_can.yaml").read_text()
    copy, n = re.subn(r"(?m)^(\s+port:\s*)29536\s*$", rf"\g<1>{port}", text)
    assert n == 1
    path = tmp_path / "rt_target_here.yaml"
    path.write_text(copy)
    return path


def free_port() -> int:
    """A port of 127.0.0.1 nothing listens on (just now)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run(profile: Path, out: Path) -> int:
    return main(
        ["run", str(PUSH_ONCE), "--profile", str(profile), "--no-progress", "--out", str(out)]
    )


def test_a_run_over_socketcand_succeeds(
    emulator: Emulator, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    profile = profile_for(tmp_path, emulator.port)
    out = tmp_path / "run"
    status = run(profile, out)
    captured = capfd.readouterr()
    assert status == 0, captured
    assert captured.out.startswith("succeeded: reached the end of the run")
    assert "Traceback" not in captured.err
    summary = read_summary(out)
    assert summary.status == "succeeded" and summary.profile == "rt_target_can"
    assert summary.stops.guard_site == "device" and summary.stops.count >= 1
    signals = read_signals(out)
    assert summary.samples == len(signals["t"]) > 1000
    # the same target is checked next, by a rig of its own
    assert main(["check-profile", str(profile)]) == 0
    lines = capfd.readouterr().out.splitlines()
    assert f"CAN over socketcand 127.0.0.1:{emulator.port} channel can0" in lines[0]
    assert any(
        re.fullmatch(
            r"  target: ok: realtime target on .* \(state idle\); "
            r"host heartbeat process at (realtime|nice -?\d+|normal) priority",
            x,
        )
        for x in lines
    )
    assert lines[-1] == "ok"
    emulator.process.send_signal(signal.SIGTERM)
    status, err = emulator.end()
    assert status == 0
    assert "Traceback" not in err
    # each host ended its run before it stopped beating: the target never lost it
    assert "no host heartbeat" not in err


def test_a_host_held_up_by_its_own_interpreter_does_not_take_the_target_for_lost(
    emulator: Emulator, tmp_path: Path
) -> None:
    import gc

    from micropush.hardware.rt.rig import RtTargetRig
    from micropush.loader import load_experiment, load_profile

    profile = load_profile(profile_for(tmp_path, emulator.port))
    experiment = load_experiment(PUSH_ONCE)
    timeout = float(profile.heartbeat.timeout)
    # a heap whose full collection holds the GIL for about four heartbeat timeouts, alone:
    # what the suite has made so far is frozen out of the collections, and the heap grows
    # until a collection takes that long on this machine
    gc.freeze()
    junk: list[list[int]] = []
    try:
        while len(junk) < 6_000_000:
            junk.extend([k] for k in range(250_000))
            start = time.monotonic()
            gc.collect()
            if time.monotonic() - start > 4 * timeout:
                break
        with RtTargetRig(profile, experiment, 0) as rig:
            rig.read(200)
            held = []
            for _ in range(3):
                start = time.monotonic()
                gc.collect()  # every thread of this process waits, the frames pile up
                held.append(time.monotonic() - start)
                # a host held for longer than the kick timeout is hung: its heartbeat
                # process stops beating and the target stops, by design
                assert held[-1] < KICK_TIMEOUT_S, held
                rig.read(100)  # raises if the target was taken for lost
            assert min(held) > 2 * timeout, held  # each hold far past the heartbeat timeout
            rig.read(300)
    finally:
        del junk
        gc.unfreeze()


def test_a_refused_connection_is_one_clear_line(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    port = free_port()
    profile = profile_for(tmp_path, port)
    start = time.monotonic()
    status = run(profile, tmp_path / "run")
    took = time.monotonic() - start
    captured = capfd.readouterr()
    assert status != 0
    assert took < 3.0  # python-can's client alone would retry for 10 s
    text = captured.out + captured.err
    assert "Traceback" not in text
    named = [line for line in text.splitlines() if f"127.0.0.1:{port}" in line]
    assert len(named) == 1, text
    assert re.search(rf"socketcand server 127\.0\.0\.1:{port}: Connection refused", named[0])
    assert read_summary(tmp_path / "run").status == "aborted"
    # check-profile says the same of the target, and fails
    start = time.monotonic()
    assert main(["check-profile", str(profile)]) == 1
    assert time.monotonic() - start < 3.0
    lines = capfd.readouterr().out.splitlines()
    failed = [line for line in lines if line.startswith("  target: FAILED: ")]
    assert len(failed) == 1 and f"socketcand server 127.0.0.1:{port}" in failed[0]
    assert lines[-1] == "FAILED"


def test_killing_the_emulator_mid_run_aborts_the_run_with_its_record_intact(
    emulator: Emulator, tmp_path: Path
) -> None:
    profile = profile_for(tmp_path, emulator.port)
    out = tmp_path / "run"
    # the host as a user starts it: its own process, python's own stderr
    command = ["run", str(PUSH_ONCE), "--profile", str(profile), "--no-progress", "--out"]
    host = subprocess.Popen(
        [sys.executable, "-m", "micropush", *command, str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        transitions = out / "transitions.jsonl"
        deadline = time.monotonic() + 60.0
        while host.poll() is None and time.monotonic() < deadline:
            if transitions.exists() and '"to":"push"' in transitions.read_text():
                break  # the part is being pushed
            time.sleep(0.01)
        assert host.poll() is None, f"the run ended before it pushed: {host.communicate()}"
        emulator.process.kill()
        killed = time.monotonic()
        out_text, err_text = host.communicate(timeout=20.0)
        ended = time.monotonic()
    finally:
        if host.poll() is None:
            host.kill()
            host.communicate()
    assert host.returncode == 1, (out_text, err_text)
    assert ended - killed < 5.0
    summary = read_summary(out)
    assert summary.status == "aborted"
    # a lost link, in one line, whichever side of the host found it first
    assert re.fullmatch(
        r"HardwareError: realtime target: (no heartbeat for 15 ms \([^\n]*\)|the bus failed: [^\n]*"
        r"|the host heartbeat process ended)",
        summary.reason,
    ), summary.reason
    assert out_text.startswith(f"aborted: {summary.reason};")
    # no traceback: not in the reason, not from the host, not from its heartbeat's process
    assert "Traceback" not in summary.reason + err_text, err_text
    # the record holds the run up to the kill
    signals = read_signals(out)
    assert summary.samples == len(signals["t"]) > 500
    assert summary.virtual_time_s == pytest.approx(signals["t"][-1])
    states = [json.loads(x)["to"] for x in transitions.read_text().splitlines()]
    assert states[:2] == ["approach", "push"]
    for line in (out / "events.jsonl").read_text().splitlines():
        json.loads(line)
    assert emulator.end()[0] == -signal.SIGKILL
